# A colour camera (docs/hw_sim.md, "Colour cameras"): 1024x768 BayerRG8 as in the
# seed's experiments, a neutral marker under a warm light, the lens's chromatic
# aberration (R focused behind G, B in front; R magnified, B shrunk about the
# principal point) and the camera's white balance. Frames on both sides of the
# green plane of best focus (defocus_sign), with and without motion.
name: colour
seed: 20261224
camera: {width: 1024, height: 768, fx: 1250.0, fy: 1250.0, cx: 511.5, cy: 383.5,
         distortion: [0, 0, 0, 0, 0], pixel_format: BayerRG8}
marker: {size_m: 0.10, id: 7, ink_albedo: 0.05, paper_albedo: 0.85, background_albedo: 0.30}
illumination: {paper_electrons: 6000, reference_exposure_us: 8000, colour: [1.15, 1.0, 0.7]}
noise: {enabled: true, full_well_e: 10000, read_noise_e: 5.0}
timing: {start_ns: 1700000000000000000, frame_period_us: 66667}
effects:
  chromatic_aberration: {axial_px: [0.6, -0.4], lateral: [0.0004, -0.0003]}
  white_balance: {gains: [0.87, 1.43]}
frames:
  - {r_px: 0.0, l_px: 0.0, theta_rad: 0.0,    rvec: [3.1416, 0, 0],    tvec: [0.00, 0.00, 0.60], exposure_us: 8000}
  - {r_px: 1.0, l_px: 0.0, theta_rad: 0.0,    rvec: [3.1416, 0, 0.2],  tvec: [0.05, 0.02, 0.60], exposure_us: 8000, defocus_sign: 1}
  - {r_px: 1.0, l_px: 0.0, theta_rad: 0.0,    rvec: [3.0, -0.2, 0.0],  tvec: [-0.04, 0.03, 0.62], exposure_us: 8000, defocus_sign: -1}
  - {r_px: 2.0, l_px: 1.5, theta_rad: 0.3927, rvec: [3.0, -0.25, 0.1], tvec: [0.06, -0.03, 0.60], exposure_us: 8000, defocus_sign: 1}
  - {r_px: 2.0, l_px: 1.5, theta_rad: 1.2,    rvec: [3.1, 0.2, 0.5],   tvec: [-0.06, -0.03, 0.64], exposure_us: 8000, defocus_sign: -1}
  - {r_px: 0.5, l_px: 3.0, theta_rad: 2.3562, rvec: [2.9, 0.1, 0.0],   tvec: [0.10, 0.06, 0.66], exposure_us: 12000, defocus_sign: 1}

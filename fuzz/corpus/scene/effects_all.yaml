# Every effect hw_sim renders, one or more per frame, for diagnosis tests.
name: effects_all
camera: {width: 640, height: 480, fx: 800.0, distortion: [-0.05, 0.0, 0.0, 0.0, 0.0]}
marker: {size_m: 0.10, id: 7}
frames:
  - {r_px: 1.5, l_px: 1.0, theta_rad: 0.4, rvec: [3.1416, 0, 0], tvec: [0, 0, 0.6],
     effects: {response_curve: {gamma: 2.2}}}
  - {r_px: 1.5, l_px: 1.0, theta_rad: 0.4, rvec: [3.1416, 0, 0], tvec: [0.05, 0.04, 0.6],
     effects: {vignetting: {k1: -0.3, k2: 0.05}}}
  - {r_px: 2.0, l_px: 0.0, rvec: [2.5, 0, 0], tvec: [0, 0, 0.6],
     effects: {defocus_gradient: {focus_m: 0.9}}}
  - {r_px: 1.0, l_px: 1.0, theta_rad: 1.0, rvec: [3.1416, 0, 0], tvec: [0, 0, 0.6],
     effects: {gaussian_blur: {sigma_px: 0.8}}}
  - {r_px: 1.0, l_px: 0.5, rvec: [3.1416, 0, 0.3], tvec: [0.08, 0.05, 0.6],
     effects: {lens_distortion: {coeffs: [0.08, -0.02, 0.0, 0.0, 0.0]}}}
  - {r_px: 1.0, l_px: 2.0, theta_rad: 0.0, rvec: [3.1416, 0, 0], tvec: [0, 0, 0.6], exposure_us: 8000,
     effects: {exposure_offset: {offset_us: 2000}}}
  - {r_px: 1.0, l_px: 1.0, theta_rad: 0.8, rvec: [3.1416, 0, 0], tvec: [0, 0, 0.6],
     effects: {sensor_crosstalk: {fraction: 0.08}}}

# docs/tutorial-model-loop.md, step 7: a clean scene (no effect of its own), to be
# rendered as a modelled camera sees it: `simulate --scene my_scene.yaml --model camera.yaml`.
# The frames of hidden.yaml; the camera section is replaced by the model's.
name: model_loop
seed: 4242
camera: {width: 640, height: 480, fx: 800.0, fy: 800.0, cx: 319.5, cy: 239.5, distortion: [0, 0, 0, 0, 0], bit_depth: 8}
marker: {size_m: 0.10, id: 7, ink_albedo: 0.05, paper_albedo: 0.85, background_albedo: 0.30}
illumination: {paper_electrons: 6000, reference_exposure_us: 8000}
noise: {enabled: true, full_well_e: 10000, read_noise_e: 5.0}
effects: {}
frames:
  - {r_px: 1.0, l_px: 0.0, theta_rad: 0.0, rvec: [3.1416, 0, 0.1], tvec: [-0.07, -0.05, 0.65], exposure_us: 8000}
  - {r_px: 2.0, l_px: 1.0, theta_rad: 0.6, rvec: [3.0, 0.2, 0.3], tvec: [0.07, -0.05, 0.65], exposure_us: 8000}
  - {r_px: 1.5, l_px: 2.0, theta_rad: 1.2, rvec: [3.1, -0.2, 0.0], tvec: [0.07, 0.05, 0.66], exposure_us: 8000}
  - {r_px: 2.5, l_px: 0.5, theta_rad: 2.0, rvec: [3.0, 0.1, 0.6], tvec: [-0.07, 0.05, 0.64], exposure_us: 8000}

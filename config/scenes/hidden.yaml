# docs/tutorial-model-loop.md, step 1: a camera that hides two effects, a response
# curve (gamma 2.0) and a vignetting of k1 -0.4 centred at (460, 330), 150 px from the
# principal point; session.json says nothing of either. 4 frames of 640x480 Mono8, the
# marker towards the corners (the first four frames of tests/integration/test_model_loop.cpp's scene).
name: model_loop
seed: 4242
camera: {width: 640, height: 480, fx: 800.0, fy: 800.0, cx: 319.5, cy: 239.5, distortion: [0, 0, 0, 0, 0], bit_depth: 8}
marker: {size_m: 0.10, id: 7, ink_albedo: 0.05, paper_albedo: 0.85, background_albedo: 0.30}
illumination: {paper_electrons: 6000, reference_exposure_us: 8000}
noise: {enabled: true, full_well_e: 10000, read_noise_e: 5.0}
effects: {response_curve: {gamma: 2.0}, vignetting: {k1: -0.4, k2: 0.0, cx: 460, cy: 330}}
frames:
  - {r_px: 1.0, l_px: 0.0, theta_rad: 0.0, rvec: [3.1416, 0, 0.1], tvec: [-0.07, -0.05, 0.65], exposure_us: 8000}
  - {r_px: 2.0, l_px: 1.0, theta_rad: 0.6, rvec: [3.0, 0.2, 0.3], tvec: [0.07, -0.05, 0.65], exposure_us: 8000}
  - {r_px: 1.5, l_px: 2.0, theta_rad: 1.2, rvec: [3.1, -0.2, 0.0], tvec: [0.07, 0.05, 0.66], exposure_us: 8000}
  - {r_px: 2.5, l_px: 0.5, theta_rad: 2.0, rvec: [3.0, 0.1, 0.6], tvec: [-0.07, 0.05, 0.64], exposure_us: 8000}

# docs/tutorial-add-an-effect.md: hw_sim's sensor_crosstalk (outside the vocabulary), a
# fraction 0.3 of each pixel's charge leaking into its right-hand neighbour. 3 frames of
# 640x480 Mono8 (the scene of tests/integration/test_plugin_out_of_tree.cpp).
name: crosstalk
seed: 4100
camera: {width: 640, height: 480, fx: 800.0, fy: 800.0, cx: 319.5, cy: 239.5, bit_depth: 8}
marker: {size_m: 0.10, id: 7}
illumination: {paper_electrons: 6000, reference_exposure_us: 8000}
noise: {enabled: true, full_well_e: 10000, read_noise_e: 5.0}
effects: {sensor_crosstalk: {fraction: 0.3}}
frames:
  - {r_px: 1.5, l_px: 1.0, theta_rad: 0.6, rvec: [3.0, 0.2, 0.3], tvec: [0.07, -0.05, 0.65], exposure_us: 8000}
  - {r_px: 2.0, l_px: 2.0, theta_rad: 1.2, rvec: [3.1, -0.2, 0.0], tvec: [-0.05, 0.04, 0.62], exposure_us: 8000}
  - {r_px: 2.5, l_px: 0.5, theta_rad: 2.0, rvec: [3.0, 0.1, 0.6], tvec: [0.0, 0.0, 0.66], exposure_us: 8000}

# A 12-bit camera stored in 16-bit PNGs (values 0..4095, unscaled), with a gamma response.
name: sixteen_bit
camera: {width: 640, height: 480, fx: 900.0, cx: 319.5, cy: 239.5, bit_depth: 12}
marker: {size_m: 0.08, id: 200}
illumination: {paper_electrons: 12000}
noise: {full_well_e: 20000, read_noise_e: 3.0}
effects: {response_curve: {gamma: 1.8}}
frames:
  - {r_px: 1.0, l_px: 0.0, rvec: [3.1416, 0, 0], tvec: [0, 0, 0.6], exposure_us: 5000}
  - {r_px: 2.0, l_px: 3.0, theta_rad: 0.6, rvec: [3.0, 0.2, 0.1], tvec: [0.02, 0.01, 0.6], exposure_us: 5000}
  - {r_px: 0.5, l_px: 1.0, theta_rad: 2.4, rvec: [2.9, -0.2, 0.5], tvec: [-0.02, 0.0, 0.55], exposure_us: 5000}

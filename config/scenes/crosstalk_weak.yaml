# A weak effect outside the vocabulary: hw_sim's sensor_crosstalk at 0.08 over six frames of
# the default scene (640x480). Its chi2/dof (1.035 over 57,000 pixels) is above what the
# noise explains for that many pixels (docs/diagnose.md, "Candidates and the verdict") and no
# candidate names it: `blurmatch diagnose` says "unexplained", not "none"
# (tests/integration/test_diagnose_cli.cpp). The same frames without it: chi2/dof 1.003.
name: crosstalk_weak
seed: 20240611
camera: {width: 640, height: 480, fx: 800.0, fy: 800.0, cx: 319.5, cy: 239.5,
         distortion: [0, 0, 0, 0, 0], bit_depth: 8}
marker: {size_m: 0.10, id: 7, ink_albedo: 0.05, paper_albedo: 0.85, background_albedo: 0.30}
illumination: {paper_electrons: 6000, reference_exposure_us: 8000}
noise: {enabled: true, full_well_e: 10000, read_noise_e: 5.0}
timing: {start_ns: 1700000000000000000, frame_period_us: 33333}
effects: {sensor_crosstalk: {fraction: 0.08}}
frames:
  - {r_px: 1.5, l_px: 0.0, theta_rad: 0.0,    rvec: [3.0, -0.2, 0.0], tvec: [0.02, 0.01, 0.65], exposure_us: 8000}
  - {r_px: 3.0, l_px: 0.0, theta_rad: 0.0,    rvec: [3.1, 0, 0.5],      tvec: [-0.03, 0.0, 0.70], exposure_us: 8000}
  - {r_px: 0.0, l_px: 3.0, theta_rad: 0.7854, rvec: [3.1416, 0.1, 0],      tvec: [0.02, -0.02, 0.62], exposure_us: 8000}
  - {r_px: 1.0, l_px: 2.0, theta_rad: 1.5708, rvec: [2.9, 0.1, 0.0],  tvec: [0.00, 0.00, 0.60], exposure_us: 8000}
  - {r_px: 2.0, l_px: 4.0, theta_rad: 2.3562, rvec: [2.8, 0.3, 0.3], tvec: [-0.02, 0.01, 0.66], exposure_us: 12000}
  - {r_px: 4.0, l_px: 2.0, theta_rad: 2.8,    rvec: [3.1, 0.5, 0],      tvec: [0.00, 0.00, 0.70], exposure_us: 8000}

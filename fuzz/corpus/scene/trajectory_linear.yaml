# A marker sliding right and turning slowly; defocus from a thin lens (16 mm f/2.8 focused at 0.8 m,
# 5 um pixels: f = 3200 px would match; fx is the calibrated value). Blur follows the motion.
name: trajectory_linear
camera: {width: 640, height: 480, fx: 800.0}
marker: {size_m: 0.10, id: 21}
illumination: {paper_electrons: 6000, reference_exposure_us: 10000}
timing: {frame_period_us: 40000}
effects: {defocus_gradient: {}}   # focus_m comes from the lens
trajectory:
  kind: linear
  frame_count: 8
  exposure_us: [2000, 4000, 6000, 8000, 10000, 12000, 14000, 16000]
  tvec0: [-0.06, 0.0, 0.65]
  velocity_mps: [0.4, 0.05, 0.0]
  rvec0: [2.9, 0.3, 0.0]
  angular_velocity_radps: [0.0, 0.0, 0.5]
  lens: {focal_length_mm: 16, f_number: 2.8, focus_distance_m: 0.8, pixel_pitch_um: 5.0}

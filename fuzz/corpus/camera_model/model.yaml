# What `blurmatch diagnose` learned about the camera (docs/camera-model.md).
format: blurmatch.camera_model/1
created_by: "blurmatch diagnose"
session: "small"
camera:
  width: 320
  height: 240
  bit_depth: 8
  fx: 400
  fy: 400
  cx: 159.5
  cy: 119.5
  distortion: [0, 0, 0, 0, 0]  # k1, k2, p1, p2, k3
  distortion_sigma: [0, 0, 0, 0, 0]
model: [defocus, motion, pixel_aperture, photometry, response_curve]
effects:
  response_curve: {gamma: 1.0030593477735141, gamma_sigma: 0.0017085300453129778}
noise: {read_dn: 0.29788209900896362, shot_dn2_per_dn: 0.025319622165528907}  # output signal
noise_linear: {read_dn: 0.29205517729719166, shot_dn2_per_dn: 0.025459230967292731}
fit: {chi2_dof: 1.0203175598705527, frames: 2, pixels: 7111}

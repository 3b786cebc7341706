%YAML:1.0
---
image_width: 1024
image_height: 768
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1100., 0., 511.5, 0., 1100., 383.5, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -0.25, 0.05, 0., 0., 0. ]

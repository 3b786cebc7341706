image_width: 1024
image_height: 768
camera_name: cam
camera_matrix: {rows: 3, cols: 3, data: [1100, 0, 511.5, 0, 1100, 383.5, 0, 0, 1]}
distortion_model: plumb_bob
distortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}

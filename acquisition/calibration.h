// A camera's intrinsics from a calibration file, for session.json:
//   - OpenCV's calibration YAML (cv::FileStorage, calibrateCamera samples):
//       camera_matrix: !!opencv-matrix {rows: 3, cols: 3, dt: d, data: [...]}
//       distortion_coefficients: !!opencv-matrix {rows: 1, cols: 5, data: [...]}
//     (also image_width / image_height when present)
//   - ROS camera_info YAML (camera_calibration_parsers):
//       image_width, image_height, camera_matrix: {rows, cols, data},
//       distortion_model: plumb_bob, distortion_coefficients: {rows, cols, data}
//   - a ROS CameraInfo message dump: K: [9 values], D: [values], width, height.
#pragma once

#include <filesystem>

#include "config/status.h"
#include "session/session.h"

namespace blurmatch::acquisition {

// Reads intrinsics. NotFound if the file is missing; InvalidArgument naming the
// file and key if it is neither format, the matrix is not 3x3, or fewer than 4
// distortion coefficients (k1 k2 p1 p2 [k3]); more than 5 (rational model) is
// Unsupported. If expectWidth/expectHeight are > 0 and the file states an image
// size, a different size is InvalidArgument (the calibration is of another ROI).
Expected<session::Intrinsics> loadIntrinsics(const std::filesystem::path& path, int expectWidth = 0,
                                             int expectHeight = 0);

}  // namespace blurmatch::acquisition

# Marker detection, edge profiles, PSF fit, corners and pose (issue 4).
# Depends on OpenCV and Ceres; never on acquisition/, render/, hw_sim/ or session/.
blurmatch_add_library(estimation
  SOURCES detect.cpp edge_samples.cpp marker_geometry.cpp psf_fit.cpp corners.cpp estimator.cpp
  PUBLIC_DEPS blurmatch::config blurmatch::marker opencv_core opencv_imgproc opencv_calib3d
  PRIVATE_DEPS Ceres::ceres Eigen3::Eigen)
# OpenCV 4.6's headers mix enum types, which C++20 warns about.
target_compile_options(blurmatch_estimation PRIVATE -Wno-deprecated-enum-enum-conversion)

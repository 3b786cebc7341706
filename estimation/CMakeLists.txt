# Marker detection, edge profiles, PSF fit, corners and pose.
# Depends on OpenCV and Ceres; never on acquisition/, render/, hw_sim/ or session/.
blurmatch_add_library(estimation
  SOURCES detect.cpp edge_samples.cpp lens.cpp marker_geometry.cpp mtf.cpp psf_fit.cpp corners.cpp estimator.cpp esf_table.cpp planar_pose.cpp
          third_party_logging.cpp colour/bayer_estimate.cpp
  PUBLIC_DEPS blurmatch::config blurmatch::marker opencv_core opencv_imgproc opencv_calib3d
  PRIVATE_DEPS Ceres::ceres Eigen3::Eigen)
# OpenCV 4.6's headers mix enum types, which C++20 warns about.
target_compile_options(blurmatch_estimation PRIVATE -Wno-deprecated-enum-enum-conversion)

# The image-formation model as named effects. Every effect registers
# itself from its own file, so the library is linked whole (no unreferenced
# member dropped): adding a built-in effect is one file here plus its one
# registration line.
set(EFFECT_SOURCES
  model/effects/defocus.cpp model/effects/motion.cpp model/effects/pixel_aperture.cpp
  model/effects/photometry.cpp model/effects/response_curve.cpp model/effects/vignetting.cpp
  model/effects/defocus_gradient.cpp model/effects/gaussian_blur.cpp model/effects/lens_distortion.cpp
  model/effects/exposure_offset.cpp)
blurmatch_add_library(estimation_effects
  SOURCES model/effect_registry.cpp model/plugin.cpp ${EFFECT_SOURCES}
  PUBLIC_DEPS blurmatch::config Ceres::ceres Eigen3::Eigen ${CMAKE_DL_LIBS})
target_link_libraries(blurmatch_estimation PUBLIC "$<LINK_LIBRARY:WHOLE_ARCHIVE,blurmatch_estimation_effects>")

# The forward model, the session fit and the diagnosis.
target_sources(blurmatch_estimation PRIVATE
  model/forward_model.cpp model/pixel_selection.cpp model/noise_model.cpp model/applied_model.cpp model/model_uncertainty.cpp
  diagnose/session_fit.cpp diagnose/analysis.cpp diagnose/diagnose.cpp)
target_link_libraries(blurmatch_estimation PUBLIC Ceres::ceres)

# hw_sim: the simulated rig's renderer, by brute force (never estimation/ code).
blurmatch_embed_text(HWSIM_DEFAULT_SCENE_CPP kHwSimDefaultSceneYaml ${PROJECT_SOURCE_DIR}/config/scenes/default.yaml)
blurmatch_add_library(hw_sim
  SOURCES camera_model.cpp psf_kernel.cpp marker_painter.cpp renderer.cpp sensor.cpp
          key_tree.cpp effects.cpp scene.cpp trajectory.cpp simulate.cpp peer_markers.cpp ${HWSIM_DEFAULT_SCENE_CPP}
  PUBLIC_DEPS blurmatch::config blurmatch::marker blurmatch::session nlohmann_json::nlohmann_json
              opencv_core opencv_calib3d
  PRIVATE_DEPS yaml-cpp)


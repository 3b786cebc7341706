# hw_sim: the simulated rig's renderer, by brute force (never estimation/ code).
blurmatch_embed_text(HWSIM_DEFAULT_SCENE_CPP kHwSimDefaultSceneYaml ${PROJECT_SOURCE_DIR}/config/scenes/default.yaml)

# The simulator's effects, one file each (effects/sim_effect.h). Every effect
# registers itself from its own file, so the library is linked whole (no
# unreferenced member dropped): adding a built-in effect is one file here plus
# its one registration line.
set(HWSIM_EFFECT_SOURCES
  effects/lens_distortion.cpp effects/defocus_gradient.cpp effects/gaussian_blur.cpp effects/vignetting.cpp
  effects/exposure_offset.cpp effects/response_curve.cpp effects/chromatic_aberration.cpp
  effects/white_balance.cpp effects/sensor_crosstalk.cpp)
blurmatch_add_library(hw_sim_effects
  SOURCES effects/registry.cpp effects/plugin.cpp ${HWSIM_EFFECT_SOURCES}
  PUBLIC_DEPS blurmatch::config ${CMAKE_DL_LIBS})

blurmatch_add_library(hw_sim
  SOURCES camera_model.cpp psf_kernel.cpp marker_painter.cpp renderer.cpp sensor.cpp
          key_tree.cpp effects.cpp colour.cpp scene.cpp trajectory.cpp simulate.cpp peer_markers.cpp ${HWSIM_DEFAULT_SCENE_CPP}
  PUBLIC_DEPS blurmatch::config blurmatch::marker blurmatch::session nlohmann_json::nlohmann_json
              opencv_core opencv_calib3d
  PRIVATE_DEPS yaml-cpp)
target_link_libraries(blurmatch_hw_sim PUBLIC "$<LINK_LIBRARY:WHOLE_ARCHIVE,blurmatch_hw_sim_effects>")

# cmake --install: the header a user's plugin includes for its simulator side
# (BLURMATCH_PLUGIN_SIM_EFFECT; docs/tutorial-add-an-effect.md).
install(FILES effects/sim_effect.h DESTINATION include/blurmatch/hw_sim/effects)

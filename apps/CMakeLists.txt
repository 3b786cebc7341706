# The `blurmatch` executable: one file per verb (verb_*.cpp), registered with
# BLURMATCH_REGISTER_VERB; linked directly (not through a library) so that the
# registrations are never dropped by the linker.
file(GLOB BLURMATCH_VERB_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/verb_*.cpp)
# Shared by several verbs.
set(BLURMATCH_APP_SOURCES camera_model_use.cpp capture_job.cpp rig_capture.cpp sim_rig.cpp frame_composite.cpp live_view.cpp stop_signal.cpp)
add_executable(blurmatch main.cpp ${BLURMATCH_APP_SOURCES} ${BLURMATCH_VERB_SOURCES})
target_compile_options(blurmatch PRIVATE -Wall -Wextra)
target_link_libraries(blurmatch PRIVATE
  blurmatch::config blurmatch::marker blurmatch::session blurmatch::estimation
  blurmatch::hw_sim blurmatch::acquisition blurmatch::render blurmatch::report blurmatch::batch CLI11::CLI11)
if(TARGET blurmatch::sim_camera)
  target_link_libraries(blurmatch PRIVATE blurmatch::sim_camera)
endif()
# The verbs share their heavy headers (CLI11, nlohmann/json, OpenCV, the
# libraries' APIs): compiled a few to a translation unit they cost about a third
# of the CPU time (names in the verbs' anonymous namespaces must be unique).
set_target_properties(blurmatch PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 5)
# CLI11 is header-only and costs about 6 s in every verb: parse it once.
if(BLURMATCH_PCH)
  target_precompile_headers(blurmatch PRIVATE <CLI/CLI.hpp> <nlohmann/json.hpp> <opencv2/core.hpp>)
endif()

# A user's effect plugin (estimation/model/plugin.h) is loaded into this
# executable and resolves blurmatch's symbols from it: export them.
set_target_properties(blurmatch PROPERTIES ENABLE_EXPORTS ON)

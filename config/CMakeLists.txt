# The lowest layer: Status/Expected, logging, file and PNG I/O, and the YAML
# configuration (camera, rig, model) with its defaults compiled in.
blurmatch_embed_text(BLURMATCH_DEFAULT_CAMERA_CPP blurmatchDefaultCameraYaml ${CMAKE_CURRENT_SOURCE_DIR}/defaults/camera.yaml)
blurmatch_embed_text(BLURMATCH_DEFAULT_RIG_CPP blurmatchDefaultRigYaml ${CMAKE_CURRENT_SOURCE_DIR}/defaults/rig.yaml)
blurmatch_embed_text(BLURMATCH_DEFAULT_MODEL_CPP blurmatchDefaultModelYaml ${CMAKE_CURRENT_SOURCE_DIR}/defaults/model.yaml)

blurmatch_add_library(config
  SOURCES status.cpp failpoint.cpp log.cpp files.cpp output_guard.cpp memory.cpp strict_parse.cpp
          config_text.cpp config_reader.cpp config_names.cpp config_load.cpp config_write.cpp config_validate.cpp validators.cpp effect_vocabulary.cpp effect_gain.cpp
          ${BLURMATCH_DEFAULT_CAMERA_CPP} ${BLURMATCH_DEFAULT_RIG_CPP} ${BLURMATCH_DEFAULT_MODEL_CPP}
  PUBLIC_DEPS Threads::Threads opencv_core nlohmann_json::nlohmann_json
  PRIVATE_DEPS PNG::PNG yaml-cpp)
# config/version.h (BLURMATCH_VERSION), generated from project(VERSION).
configure_file(${CMAKE_CURRENT_SOURCE_DIR}/version.h.in ${PROJECT_BINARY_DIR}/generated/config/version.h @ONLY)
target_include_directories(blurmatch_config PUBLIC ${PROJECT_BINARY_DIR}/generated)

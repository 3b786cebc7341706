blurmatch_add_library(session
  SOURCES session.cpp session_json_util.cpp session_reader.cpp session_writer.cpp session_summary.cpp camera_model_file.cpp
    rig_index.cpp
  PUBLIC_DEPS blurmatch::config nlohmann_json::nlohmann_json opencv_core
  PRIVATE_DEPS yaml-cpp)

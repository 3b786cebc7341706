blurmatch_add_library(session
  SOURCES session.cpp
  PUBLIC_DEPS blurmatch::config nlohmann_json::nlohmann_json opencv_core)

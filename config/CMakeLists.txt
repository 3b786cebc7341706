blurmatch_add_library(config
  SOURCES status.cpp log.cpp files.cpp
  PUBLIC_DEPS Threads::Threads opencv_core
  PRIVATE_DEPS PNG::PNG)

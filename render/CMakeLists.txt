# render: the only code that includes GL or GLFW. Draws, never fits.
blurmatch_add_library(render
  SOURCES gl_probe.cpp
  PUBLIC_DEPS blurmatch::config
  PRIVATE_DEPS glfw PkgConfig::EPOXY)

# render: the only code that includes GL or GLFW. Draws, never fits: it may use
# marker/ (geometry) and OpenCV, never estimation/ or hw_sim/.
blurmatch_add_library(render
  SOURCES gl_probe.cpp projection.cpp objects.cpp blur_kernel.cpp prepared_object.cpp cpu_compositor.cpp
          frame_levels.cpp gl_compositor.cpp compositor.cpp glfw_library.cpp gl_shader.cpp live_window.cpp
  PUBLIC_DEPS blurmatch::config blurmatch::marker opencv_core opencv_imgproc opencv_calib3d
  PRIVATE_DEPS glfw PkgConfig::EPOXY)
# OpenCV 4.6's headers mix enum types, which C++20 warns about.
target_compile_options(blurmatch_render PRIVATE -Wno-deprecated-enum-enum-conversion)
# GL comes from libepoxy only (included first where GL is used): GLFW must not
# pull in the system's GL/gl.h (it would also break the unity batches).
target_compile_definitions(blurmatch_render PRIVATE GLFW_INCLUDE_NONE)

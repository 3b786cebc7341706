// Whether OpenGL 3.3 core can be had here (an X display, a GL driver), found at
// run time: rendering falls back to the CPU path where it cannot.
#pragma once

#include <string>

#include "config/status.h"

namespace blurmatch::render {

struct GlInfo {
  std::string glfwVersion;  // e.g. "3.3.8 X11 GLX EGL OSMesa ..."
  std::string vendor;       // GL_VENDOR, e.g. "Mesa"
  std::string renderer;     // GL_RENDERER, e.g. "llvmpipe (LLVM 15.0.6, 256 bits)"
  std::string version;      // GL_VERSION
};

// Opens a hidden 1x1 GLFW window with an OpenGL 3.3 core context and reads the
// driver's strings. Unavailable (with the reason: "no X display: DISPLAY is not
// set; run under xvfb-run -a") when GLFW cannot start or no such context exists.
Expected<GlInfo> probeOpenGl();

}  // namespace blurmatch::render

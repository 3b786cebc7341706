// GLFW is one global library: glfwInit and glfwTerminate are not counted, and
// glfwTerminate destroys every window. Every part of render that opens a GLFW
// window (the probe, the compositor's hidden window, the live window) holds a
// GlfwLibrary while it has one. GLFW is initialised by the first holder and
// terminated at exit, never in between (see glfw_library.cpp).
// Internal to render/. Main thread only, as GLFW itself.
#pragma once

#include <string>

#include "config/status.h"

namespace blurmatch::render::detail {

class GlfwLibrary {
 public:
  // Initialises GLFW on the first hold. Unavailable (naming the display and
  // GLFW's own reason) without an X display or when GLFW cannot start.
  static Expected<GlfwLibrary> acquire();
  GlfwLibrary(GlfwLibrary&& other) noexcept : held_(other.held_) { other.held_ = false; }
  GlfwLibrary& operator=(GlfwLibrary&& other) noexcept;
  GlfwLibrary(const GlfwLibrary&) = delete;
  GlfwLibrary& operator=(const GlfwLibrary&) = delete;
  ~GlfwLibrary() { release(); }

  // GLFW's last error ("code: description"), for messages.
  static std::string lastError();
  // The X display GLFW uses, for messages.
  static std::string display();

 private:
  GlfwLibrary() : held_(true) {}
  void release();
  bool held_ = false;
};

}  // namespace blurmatch::render::detail

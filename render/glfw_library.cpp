#include "render/glfw_library.h"

#include <GLFW/glfw3.h>

#include <cstdlib>

namespace blurmatch::render::detail {
namespace {
int g_holders = 0;
bool g_initialised = false;
std::string g_lastError;
void onGlfwError(int code, const char* description) {
  g_lastError = std::to_string(code) + ": " + (description ? description : "");
}
}  // namespace

Expected<GlfwLibrary> GlfwLibrary::acquire() {
  if (g_holders == 0) {
    const char* d = std::getenv("DISPLAY");
    if (!d || !*d)
      return unavailable("no X display: DISPLAY is not set (run under `xvfb-run -a` on a machine without one)");
    glfwSetErrorCallback(onGlfwError);
    if (!g_initialised) {
      if (!glfwInit()) return unavailable("GLFW cannot start on display " + display() + ": " + g_lastError);
      g_initialised = true;
      std::atexit([] { glfwTerminate(); });
    }
  }
  ++g_holders;
  return GlfwLibrary();
}

GlfwLibrary& GlfwLibrary::operator=(GlfwLibrary&& other) noexcept {
  if (this != &other) {
    release();
    held_ = other.held_;
    other.held_ = false;
  }
  return *this;
}

void GlfwLibrary::release() {
  if (!held_) return;
  held_ = false;
  --g_holders;
  // GLFW stays initialised (one X connection) until the process exits: closing
  // the last connection makes a server such as Xvfb reset, and a glfwInit
  // right after that can fail to open the display (seen as a flaky skip of
  // the GL tests: probe, terminate, then create).
}

std::string GlfwLibrary::lastError() { return g_lastError; }

std::string GlfwLibrary::display() {
  const char* d = std::getenv("DISPLAY");
  return d ? d : "";
}

}  // namespace blurmatch::render::detail

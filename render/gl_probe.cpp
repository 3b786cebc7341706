#include "render/gl_probe.h"

#include <epoxy/gl.h>
#include <GLFW/glfw3.h>

#include <cstdlib>
#include <string>

namespace blurmatch::render {
namespace {
std::string g_lastGlfwError;
void onGlfwError(int code, const char* description) {
  g_lastGlfwError = std::to_string(code) + ": " + (description ? description : "");
}
std::string glString(GLenum name) {
  const GLubyte* s = glGetString(name);
  return s ? reinterpret_cast<const char*>(s) : "";
}
}  // namespace

Expected<GlInfo> probeOpenGl() {
  GlInfo info;
  info.glfwVersion = glfwGetVersionString();
  const char* display = std::getenv("DISPLAY");
  if (!display || !*display)
    return unavailable("no X display: DISPLAY is not set (run under `xvfb-run -a` on a machine without one)");
  glfwSetErrorCallback(onGlfwError);
  if (!glfwInit()) return unavailable("GLFW cannot start on display " + std::string(display) + ": " + g_lastGlfwError);
  glfwWindowHint(GLFW_VISIBLE, GLFW_FALSE);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
  glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
  GLFWwindow* window = glfwCreateWindow(1, 1, "blurmatch probe", nullptr, nullptr);
  if (!window) {
    std::string why = g_lastGlfwError;
    glfwTerminate();
    return unavailable("no OpenGL 3.3 core context on display " + std::string(display) + ": " + why);
  }
  glfwMakeContextCurrent(window);
  info.vendor = glString(GL_VENDOR);
  info.renderer = glString(GL_RENDERER);
  info.version = glString(GL_VERSION);
  glfwDestroyWindow(window);
  glfwTerminate();
  return info;
}

}  // namespace blurmatch::render

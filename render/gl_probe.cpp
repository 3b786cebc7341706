#include "render/gl_probe.h"

#include <epoxy/gl.h>
#include <GLFW/glfw3.h>

#include <string>

#include "render/glfw_library.h"

namespace blurmatch::render {
namespace {
std::string glString(GLenum name) {
  const GLubyte* s = glGetString(name);
  return s ? reinterpret_cast<const char*>(s) : "";
}
}  // namespace

Expected<GlInfo> probeOpenGl() {
  GlInfo info;
  info.glfwVersion = glfwGetVersionString();
  BM_ASSIGN_OR_RETURN(detail::GlfwLibrary glfw, detail::GlfwLibrary::acquire());
  glfwWindowHint(GLFW_VISIBLE, GLFW_FALSE);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
  glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
  GLFWwindow* window = glfwCreateWindow(1, 1, "blurmatch probe", nullptr, nullptr);
  if (!window)
    return unavailable("no OpenGL 3.3 core context on display " + detail::GlfwLibrary::display() + ": " +
                       detail::GlfwLibrary::lastError());
  GLFWwindow* previous = glfwGetCurrentContext();
  glfwMakeContextCurrent(window);
  info.vendor = glString(GL_VENDOR);
  info.renderer = glString(GL_RENDERER);
  info.version = glString(GL_VERSION);
  glfwDestroyWindow(window);
  glfwMakeContextCurrent(previous);
  return info;
}

}  // namespace blurmatch::render

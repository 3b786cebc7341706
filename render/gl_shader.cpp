#include "render/gl_shader.h"

#include <string>

namespace blurmatch::render::detail {

Expected<GLuint> compileShader(GLenum type, const char* source, const char* what) {
  GLuint s = glCreateShader(type);
  glShaderSource(s, 1, &source, nullptr);
  glCompileShader(s);
  GLint ok = 0;
  glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char log[4096] = {};
    glGetShaderInfoLog(s, sizeof log, nullptr, log);
    glDeleteShader(s);
    return internalError(std::string("GL: the ") + what + " shader does not compile: " + log);
  }
  return s;
}

Expected<GLuint> linkProgram(const char* vs, const char* fs, const char* what) {
  BM_ASSIGN_OR_RETURN(GLuint v, compileShader(GL_VERTEX_SHADER, vs, what));
  auto f = compileShader(GL_FRAGMENT_SHADER, fs, what);
  if (!f) {
    glDeleteShader(v);
    return f.status();
  }
  GLuint p = glCreateProgram();
  glAttachShader(p, v);
  glAttachShader(p, *f);
  glLinkProgram(p);
  glDeleteShader(v);
  glDeleteShader(*f);
  GLint ok = 0;
  glGetProgramiv(p, GL_LINK_STATUS, &ok);
  if (!ok) {
    char log[4096] = {};
    glGetProgramInfoLog(p, sizeof log, nullptr, log);
    glDeleteProgram(p);
    return internalError(std::string("GL: the ") + what + " program does not link: " + log);
  }
  return p;
}

}  // namespace blurmatch::render::detail

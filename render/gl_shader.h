// GLSL programs for render's GL code (internal): compile and link with the
// driver's log in the error. Needs a current OpenGL 3.3 context.
#pragma once

#include <epoxy/gl.h>

#include "config/status.h"

namespace blurmatch::render::detail {

// Internal (with the driver's log, naming `what`) when a stage does not
// compile or the program does not link.
Expected<GLuint> compileShader(GLenum type, const char* source, const char* what);
Expected<GLuint> linkProgram(const char* vs, const char* fs, const char* what);

}  // namespace blurmatch::render::detail

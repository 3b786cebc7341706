#include "render/live_window.h"

#include <epoxy/gl.h>
#include <GLFW/glfw3.h>

#include <algorithm>
#include <string>

#include <opencv2/imgproc.hpp>

#include "config/config.h"

#include "render/gl_shader.h"
#include "render/glfw_library.h"

namespace blurmatch::render {

Expected<cv::Mat> displayBgr(const cv::Mat& frame, std::string_view pixelFormat, double fullScale) {
  const auto format = pixelFormatFromName(pixelFormat);
  const bool rgb = format == PixelFormat::kRGB8;
  const BayerPattern pattern = format ? pixelFormatBayerPattern(*format) : BayerPattern::kNone;
  if (frame.empty()) return invalidArgument("an empty frame has no picture");
  if (rgb != (frame.channels() == 3) || (frame.channels() != 1 && frame.channels() != 3))
    return invalidArgument("a " + std::to_string(frame.channels()) + "-channel image is not a " +
                           std::string(pixelFormat) + " frame");
  const double scale = 255.0 / std::max(1.0, fullScale);
  cv::Mat bgr;
  if (pattern == BayerPattern::kNone) {
    cv::Mat eight;
    frame.convertTo(eight, CV_8U, scale);
    if (eight.channels() == 1) cv::cvtColor(eight, bgr, cv::COLOR_GRAY2BGR);
    else bgr = eight;
    return bgr;
  }
  // OpenCV names a Bayer pattern by the second row's first two samples, PFNC
  // by the first row's: PFNC RG (R at (0, 0)) is OpenCV's BG.
  int code = cv::COLOR_BayerBG2BGR;
  switch (pattern) {
    case BayerPattern::kRG: code = cv::COLOR_BayerBG2BGR; break;
    case BayerPattern::kGR: code = cv::COLOR_BayerGB2BGR; break;
    case BayerPattern::kGB: code = cv::COLOR_BayerGR2BGR; break;
    case BayerPattern::kBG: code = cv::COLOR_BayerRG2BGR; break;
    case BayerPattern::kNone: break;
  }
  if (frame.cols < 2 || frame.rows < 2) return invalidArgument("a Bayer mosaic of less than 2 x 2 pixels");
  cv::Mat demosaiced;
  cv::demosaicing(frame, demosaiced, code);
  demosaiced.convertTo(bgr, CV_8U, scale);
  return bgr;
}

namespace {

// One triangle over the viewport; the image's row 0 at the top.
constexpr const char* kVs = R"(#version 330 core
out vec2 vUv;
void main() {
  vec2 p = vec2((gl_VertexID == 1) ? 3.0 : -1.0, (gl_VertexID == 2) ? 3.0 : -1.0);
  vUv = vec2(0.5 * (p.x + 1.0), 1.0 - 0.5 * (p.y + 1.0));
  gl_Position = vec4(p, 0.0, 1.0);
}
)";
constexpr const char* kFs = R"(#version 330 core
in vec2 vUv;
out vec4 outColor;
uniform sampler2D uImage;
void main() { outColor = vec4(texture(uImage, vUv).bgr, 1.0); }
)";

void onKey(GLFWwindow* w, int key, int, int action, int) {
  if (action == GLFW_PRESS && (key == GLFW_KEY_ESCAPE || key == GLFW_KEY_Q)) glfwSetWindowShouldClose(w, GLFW_TRUE);
}

}  // namespace

struct LiveWindow::Gl {
  explicit Gl(detail::GlfwLibrary g) : glfw(std::move(g)) {}
  detail::GlfwLibrary glfw;  // first: released last
  GLFWwindow* window = nullptr;
  GLuint program = 0, vao = 0, texture = 0;
  int texW = 0, texH = 0;
  ~Gl() {
    if (!window) return;
    glfwMakeContextCurrent(window);
    if (texture) glDeleteTextures(1, &texture);
    if (vao) glDeleteVertexArrays(1, &vao);
    if (program) glDeleteProgram(program);
    glfwDestroyWindow(window);
  }
};

Expected<std::unique_ptr<LiveWindow>> LiveWindow::open(const std::string& title, int width, int height) {
  BM_ASSIGN_OR_RETURN(detail::GlfwLibrary glfw, detail::GlfwLibrary::acquire());
  std::unique_ptr<LiveWindow> w(new LiveWindow());
  w->gl_ = std::make_unique<Gl>(std::move(glfw));
  if (const GLFWvidmode* mode = glfwGetVideoMode(glfwGetPrimaryMonitor())) {
    const double s = std::min({1.0, 0.9 * mode->width / std::max(1, width), 0.9 * mode->height / std::max(1, height)});
    width = std::max(64, static_cast<int>(width * s));
    height = std::max(48, static_cast<int>(height * s));
  }
  glfwDefaultWindowHints();
  glfwWindowHint(GLFW_VISIBLE, GLFW_TRUE);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
  glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
  glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
  Gl& g = *w->gl_;
  g.window = glfwCreateWindow(width, height, title.c_str(), nullptr, nullptr);
  if (!g.window)
    return unavailable("no window with OpenGL 3.3 core on display " + detail::GlfwLibrary::display() + ": " +
                       detail::GlfwLibrary::lastError());
  glfwMakeContextCurrent(g.window);
  glfwSwapInterval(0);  // never wait for the screen: the live loop paces itself
  glfwSetKeyCallback(g.window, onKey);
  BM_ASSIGN_OR_RETURN(g.program, detail::linkProgram(kVs, kFs, "live view"));
  glGenVertexArrays(1, &g.vao);
  glGenTextures(1, &g.texture);
  glBindTexture(GL_TEXTURE_2D, g.texture);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  if (GLenum e = glGetError(); e != GL_NO_ERROR)
    return internalError("GL: setting up the live window failed (error " + std::to_string(e) + ")");
  return w;
}

LiveWindow::~LiveWindow() = default;

Status LiveWindow::show(const cv::Mat& image) {
  if (image.empty() || image.depth() != CV_8U || (image.channels() != 3 && image.channels() != 1))
    return invalidArgument("live window: an 8-bit BGR or grey image is needed");
  cv::Mat bgr = image;
  if (image.channels() == 1) cv::merge(std::vector<cv::Mat>{image, image, image}, bgr);
  if (!bgr.isContinuous()) bgr = bgr.clone();
  Gl& g = *gl_;
  glfwMakeContextCurrent(g.window);
  glBindTexture(GL_TEXTURE_2D, g.texture);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  if (bgr.cols != g.texW || bgr.rows != g.texH) {
    glTexImage2D(GL_TEXTURE_2D, 0, GL_RGB8, bgr.cols, bgr.rows, 0, GL_RGB, GL_UNSIGNED_BYTE, bgr.data);
    g.texW = bgr.cols;
    g.texH = bgr.rows;
  } else {
    glTexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, bgr.cols, bgr.rows, GL_RGB, GL_UNSIGNED_BYTE, bgr.data);
  }
  int fbW = 0, fbH = 0;
  glfwGetFramebufferSize(g.window, &fbW, &fbH);
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  glViewport(0, 0, fbW, fbH);
  glClearColor(0.08f, 0.08f, 0.08f, 1.0f);
  glClear(GL_COLOR_BUFFER_BIT);
  // Letterbox: the largest rectangle of the image's aspect inside the window.
  const double s = std::min(static_cast<double>(fbW) / bgr.cols, static_cast<double>(fbH) / bgr.rows);
  const int vw = static_cast<int>(bgr.cols * s), vh = static_cast<int>(bgr.rows * s);
  glViewport((fbW - vw) / 2, (fbH - vh) / 2, vw, vh);
  glUseProgram(g.program);
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_2D, g.texture);
  glUniform1i(glGetUniformLocation(g.program, "uImage"), 0);
  glBindVertexArray(g.vao);
  glDrawArrays(GL_TRIANGLES, 0, 3);
  glfwSwapBuffers(g.window);
  glfwPollEvents();
  if (GLenum e = glGetError(); e != GL_NO_ERROR)
    return internalError("GL: drawing the live window failed (error " + std::to_string(e) + ")");
  return Status::ok();
}

bool LiveWindow::closeRequested() {
  glfwPollEvents();
  return glfwWindowShouldClose(gl_->window) == GLFW_TRUE;
}

void LiveWindow::setTitle(const std::string& title) { glfwSetWindowTitle(gl_->window, title.c_str()); }

}  // namespace blurmatch::render

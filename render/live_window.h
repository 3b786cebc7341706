// The live view's window (`blurmatch run`): a visible GLFW window, OpenGL 3.3
// core, that shows 8-bit BGR images scaled to fit (aspect kept, letterboxed).
// The user closes it with the window's close button, Esc or q.
//
//   auto w = LiveWindow::open("blurmatch run", 1024, 768);   // Unavailable without a display
//   while (!(*w)->closeRequested()) (*w)->show(image);
//
// Main thread only (GLFW's rule), like GlCompositor; the two may live together.
#pragma once

#include <memory>
#include <string>

#include <opencv2/core.hpp>

#include "config/status.h"

namespace blurmatch::render {

class LiveWindow {
 public:
  // A window of about width x height screen pixels (shrunk to fit the screen).
  // Unavailable, with the reason, without an X display or OpenGL 3.3 core.
  static Expected<std::unique_ptr<LiveWindow>> open(const std::string& title, int width, int height);
  ~LiveWindow();
  LiveWindow(const LiveWindow&) = delete;
  LiveWindow& operator=(const LiveWindow&) = delete;

  // Draws `bgr` (CV_8UC3, or CV_8UC1 shown grey) and presents it; handles the
  // window's events. InvalidArgument for another type; Internal on a GL error.
  Status show(const cv::Mat& bgr);
  // Handles pending events; true once the user asked to close the window.
  bool closeRequested();
  void setTitle(const std::string& title);

 private:
  LiveWindow() = default;
  struct Gl;
  std::unique_ptr<Gl> gl_;
};

}  // namespace blurmatch::render

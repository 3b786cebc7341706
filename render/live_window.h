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
#include <string_view>

#include <opencv2/core.hpp>

#include "config/status.h"

namespace blurmatch::render {

// A frame as people see it: an 8-bit BGR picture of `frame` (as a session
// stores it: grey, a Bayer mosaic, or RGB8 in OpenCV's BGR order) of the
// camera format `pixelFormat` (its PFNC name), values scaled by 255 / fullScale.
// A Bayer mosaic is demosaiced here, for display only (OpenCV's bilinear
// cv::demosaicing; the frame itself is never changed); grey and any unknown
// name are shown grey. InvalidArgument for an image that does not fit the
// format (RGB8 not three channels, a mosaic not one).
Expected<cv::Mat> displayBgr(const cv::Mat& frame, std::string_view pixelFormat, double fullScale);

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

// Where the simulated camera's pixels come from (the seam through which the
// hw_sim renderer plugs in, as libcamera's virtual camera's generateFrame):
//   SceneFrameSource    a hw_sim scene rendered by hw_sim's renderer; exposure
//                       changes the motion blur and the signal
//   PatternFrameSource  a cheap moving test pattern of any size (throughput
//                       benchmarks at 1024x768 and beyond)
// FrameCache renders each (frame, exposure) once and serves it from memory:
// the renderer is far slower than a camera.
#pragma once

#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "config/status.h"
#include "hw_sim/scene.h"

namespace blurmatch::hwsim {

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  virtual int width() const = 0;
  virtual int height() const = 0;
  virtual int bitDepth() const = 0;    // 8 or 16 (the image type: CV_8UC1 / CV_16UC1)
  virtual int frameCount() const = 0;  // served in a loop
  virtual double nativeExposureUs() const = 0;  // the exposure the camera starts with
  // Frame `index`'s own exposure (a sequencer camera runs each frame at its own).
  virtual double frameExposureUs(int index) const {
    (void)index;
    return nativeExposureUs();
  }
  virtual std::string describe() const = 0;
  // The full-sensor image of frame `index` (0..frameCount-1) exposed for
  // `exposureUs`. InvalidArgument if the exposure cannot be rendered.
  virtual Expected<cv::Mat> render(int index, double exposureUs) = 0;
};

// A scene's frames through hw_sim's renderer. For an exposure E other than a
// frame's own, the frame's motion half-length l is scaled by E / its exposure
// (exact for motion at constant velocity during the exposure) and the signal
// follows E (scenes without reference_exposure_us).
class SceneFrameSource final : public FrameSource {
 public:
  // InvalidArgument if the scene has no frames.
  static Expected<std::unique_ptr<FrameSource>> create(Scene scene, bool noise = true);
  int width() const override { return scene_.camera.width; }
  int height() const override { return scene_.camera.height; }
  int bitDepth() const override { return scene_.sensor.bitDepth > 8 ? 16 : 8; }
  int frameCount() const override { return static_cast<int>(scene_.frames.size()); }
  double nativeExposureUs() const override { return scene_.frames.front().exposureUs; }
  double frameExposureUs(int index) const override { return scene_.frames.at(static_cast<size_t>(index)).exposureUs; }
  std::string describe() const override { return "hw_sim scene \"" + scene_.name + "\""; }
  Expected<cv::Mat> render(int index, double exposureUs) override;

 private:
  explicit SceneFrameSource(Scene scene, bool noise) : scene_(std::move(scene)), noise_(noise) {}
  Scene scene_;
  bool noise_;
};

// A dark background with a bright bar moving across it, 64 positions; the bar
// is box-blurred along its motion over a length proportional to the exposure
// (1 px per 1000 us), so exposure changes are visible. Not a physical model:
// for throughput and plumbing tests.
class PatternFrameSource final : public FrameSource {
 public:
  PatternFrameSource(int width, int height, int bitDepth = 8) : width_(width), height_(height), bitDepth_(bitDepth) {}
  int width() const override { return width_; }
  int height() const override { return height_; }
  int bitDepth() const override { return bitDepth_; }
  int frameCount() const override { return 64; }
  double nativeExposureUs() const override { return 2000; }
  std::string describe() const override;
  Expected<cv::Mat> render(int index, double exposureUs) override;

 private:
  int width_, height_, bitDepth_;
};

// Renders on first demand, then serves from memory. Thread-safe.
class FrameCache {
 public:
  explicit FrameCache(std::unique_ptr<FrameSource> source) : source_(std::move(source)) {}
  FrameSource& source() { return *source_; }
  // The frame at `exposureUs` rounded to 1 us; renders it if it is not cached.
  Expected<cv::Mat> get(int index, double exposureUs);
  // Renders every frame at each exposure now (so that serving never waits).
  Status prerender(const std::vector<double>& exposuresUs);
  int64_t renders() const;

 private:
  std::unique_ptr<FrameSource> source_;
  mutable std::mutex mutex_;
  std::map<std::pair<long long, int>, cv::Mat> frames_;
  int64_t renders_ = 0;
};

}  // namespace blurmatch::hwsim

#include "hw_sim/camera/frame_source.h"

#include <algorithm>
#include <cmath>

#include <opencv2/core.hpp>

#include "config/log.h"
#include "hw_sim/simulate.h"

namespace blurmatch::hwsim {

Expected<std::unique_ptr<FrameSource>> SceneFrameSource::create(Scene scene, bool noise) {
  if (scene.frames.empty()) return invalidArgument("scene \"" + scene.name + "\" has no frames");
  return std::unique_ptr<FrameSource>(new SceneFrameSource(std::move(scene), noise));
}

Expected<cv::Mat> SceneFrameSource::render(int index, double exposureUs) {
  if (index < 0 || index >= frameCount()) return invalidArgument("frame " + std::to_string(index) + " is not in the scene");
  if (!(exposureUs > 0)) return invalidArgument("exposure " + std::to_string(exposureUs) + " us is not positive");
  FrameSpec frame = scene_.frames[static_cast<size_t>(index)];
  frame.lPx *= exposureUs / frame.exposureUs;
  frame.exposureUs = exposureUs;
  // Runs on the camera engine's thread: an exception there would end the process.
  return statusFromExceptions("rendering frame " + std::to_string(frame.index),
                              [&] { return renderFrameImage(scene_, frame, noise_); });
}

std::string PatternFrameSource::describe() const {
  return "test pattern " + std::to_string(width_) + "x" + std::to_string(height_) + " (" + std::to_string(bitDepth_) +
         "-bit)";
}

Expected<cv::Mat> PatternFrameSource::render(int index, double exposureUs) {
  if (!(exposureUs > 0)) return invalidArgument("exposure " + std::to_string(exposureUs) + " us is not positive");
  const int type = bitDepth_ > 8 ? CV_16UC1 : CV_8UC1;
  const double hi = bitDepth_ > 8 ? 60000 : 230, lo = bitDepth_ > 8 ? 5000 : 20;
  cv::Mat img(height_, width_, type, cv::Scalar(lo));
  const double barW = std::max(4, width_ / 32);
  const double x0 = (width_ - barW) * (index % frameCount()) / (frameCount() - 1.0);
  const double blurPx = exposureUs / 1000.0;  // motion during the exposure
  cv::Mat row(1, width_, CV_64FC1);
  for (int x = 0; x < width_; ++x) {
    // Coverage of pixel x by the bar smeared over [x0, x0 + blurPx].
    double a = 0;
    const int n = 8;
    for (int s = 0; s < n; ++s) {
      double shift = blurPx * (s + 0.5) / n;
      double l = std::max<double>(x, x0 + shift), r = std::min<double>(x + 1, x0 + shift + barW);
      a += std::max(0.0, r - l);
    }
    row.at<double>(0, x) = std::round(lo + (hi - lo) * a / n);
  }
  cv::Mat typed;
  row.convertTo(typed, type);
  cv::repeat(typed, height_, 1, img);
  // A row ramp so that rows differ (catches row-order bugs in transport).
  for (int y = 0; y < height_; y += 16) img.row(y).setTo(cv::Scalar(lo + (hi - lo) * y / std::max(1, height_)));
  return img;
}

Expected<cv::Mat> FrameCache::get(int index, double exposureUs) {
  const auto key = std::make_pair(std::llround(exposureUs), index);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = frames_.find(key);
    if (it != frames_.end()) return it->second;
  }
  auto img = source_->render(index, static_cast<double>(key.first));
  if (!img) return img.status();
  std::lock_guard<std::mutex> lock(mutex_);
  ++renders_;
  BM_LOG(Sim, Debug) << "rendered frame " << index << " at " << key.first << " us";
  frames_[key] = *img;
  return *img;
}

Status FrameCache::prerender(const std::vector<double>& exposuresUs) {
  for (double e : exposuresUs)
    for (int i = 0; i < source_->frameCount(); ++i) {
      auto img = get(i, e);
      if (!img) return img.status();
    }
  return Status::ok();
}

int64_t FrameCache::renders() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return renders_;
}

}  // namespace blurmatch::hwsim

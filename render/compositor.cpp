#include "render/compositor.h"

#include <algorithm>
#include <cmath>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "render/blur_kernel.h"
#include "render/cpu_compositor.h"
#include "render/prepared_object.h"

namespace blurmatch::render {

double VignettingField::gain(double u, double v, int width, int height) const {
  const double half2 = 0.25 * (double(width) * width + double(height) * height);
  const double rho2 = ((u - cx) * (u - cx) + (v - cy) * (v - cy)) / half2;
  return 1.0 + k1 * rho2 + k2 * rho2 * rho2;
}

namespace {

// The camera's output -> linear signal (and back) over `roi` of a CV_32FC1 image.
void applyGamma(cv::Mat roi, double fullScale, double exponent) {
  for (int y = 0; y < roi.rows; ++y) {
    float* p = roi.ptr<float>(y);
    for (int x = 0; x < roi.cols; ++x)
      p[x] = static_cast<float>(fullScale * std::pow(std::max(0.0, static_cast<double>(p[x])) / fullScale, exponent));
  }
}

// Multiplies (or divides) `roi`, whose top-left pixel is `origin` in the frame, by the gain.
void applyVignetting(cv::Mat roi, cv::Point origin, const VignettingField& v, int width, int height, bool divide) {
  for (int y = 0; y < roi.rows; ++y) {
    float* p = roi.ptr<float>(y);
    for (int x = 0; x < roi.cols; ++x) {
      const double g = std::max(1e-3, v.gain(origin.x + x, origin.y + y, width, height));
      p[x] = static_cast<float>(divide ? p[x] / g : p[x] * g);
    }
  }
}

}  // namespace

Expected<CompositeResult> compositeFrame(const cv::Mat& frame, double fullScale, const VirtualObject& object,
                                         const CompositeRequest& request, const CompositeOptions& options,
                                         GlCompositor* gl) {
  if (frame.empty() || (frame.type() != CV_8UC1 && frame.type() != CV_16UC1))
    return invalidArgument("compositeFrame: expected a CV_8UC1 or CV_16UC1 frame");
  if (frame.cols != request.camera.width || frame.rows != request.camera.height)
    return invalidArgument("compositeFrame: the frame is " + std::to_string(frame.cols) + "x" +
                           std::to_string(frame.rows) + ", the camera " + std::to_string(request.camera.width) + "x" +
                           std::to_string(request.camera.height));
  cv::Mat kernel = (cv::Mat_<float>(1, 1) << 1.0f);
  if (options.blur) {
    BM_ASSIGN_OR_RETURN(kernel, buildBlurKernel(request.blur));
  }
  // The object's levels in the signal it is composited in (see CompositeOptions).
  Photometry levels = request.levels.levels;
  auto toLinear = [&](double dn) {
    return options.responseGamma ? fullScale * std::pow(std::max(0.0, dn) / fullScale, *options.responseGamma) : dn;
  };
  levels.inkLevel = toLinear(levels.inkLevel);
  levels.paperLevel = toLinear(levels.paperLevel);
  if (options.vignetting) {
    std::vector<cv::Point3d> centre{{0, 0, 0}};
    std::vector<cv::Point2d> at;
    const cv::Matx33d k(request.camera.fx, 0, request.camera.cx, 0, request.camera.fy, request.camera.cy, 0, 0, 1);
    const cv::Mat dist(1, 5, CV_64F, const_cast<double*>(request.camera.distortion.data()));
    cv::projectPoints(centre, request.pose.rvec, request.pose.tvec, k, dist, at);
    const double g = options.vignetting->gain(at[0].x, at[0].y, frame.cols, frame.rows);
    if (!(g > 1e-3)) return invalidArgument("compositeFrame: the vignetting gain at the marker is not positive");
    levels.inkLevel /= g;
    levels.paperLevel /= g;
  }
  BM_ASSIGN_OR_RETURN(PreparedObject prepared,
                      prepareObject(object, request.camera, request.pose, levels, kernel.rows / 2));
  cv::Mat work;
  frame.convertTo(work, CV_32F);
  // Only the pixels the object may touch go to the linear signal and back.
  const cv::Rect roi = prepared.layerBox & cv::Rect(0, 0, frame.cols, frame.rows);
  const bool linearise = (options.responseGamma || options.vignetting) && !roi.empty();
  if (linearise) {
    if (options.responseGamma) applyGamma(work(roi), fullScale, *options.responseGamma);
    if (options.vignetting) applyVignetting(work(roi), roi.tl(), *options.vignetting, frame.cols, frame.rows, true);
  }
  CompositeResult result;
  result.layerBox = prepared.layerBox;
  cv::Mat layer;
  if (gl) {
    BM_ASSIGN_OR_RETURN(layer, gl->composite(prepared, request.camera, options.samplesPerPx, kernel, work));
    result.usedGl = true;
  } else {
    layer = blurLayerCpu(rasteriseLayerCpu(prepared, request.camera, options.samplesPerPx), kernel);
    if (!layer.empty()) compositeLayerCpu(layer, prepared.layerBox, work);
  }
  if (linearise) {
    if (options.vignetting) applyVignetting(work(roi), roi.tl(), *options.vignetting, frame.cols, frame.rows, false);
    if (options.responseGamma) applyGamma(work(roi), fullScale, 1.0 / *options.responseGamma);
  }
  if (options.matchNoise && !layer.empty()) {
    // The plateaus' sigmas, interpolated by where the layer's level lies between
    // the object's two levels (in the signal the layer was drawn in).
    MarkerLevels noise = request.levels;
    noise.levels = levels;
    addMatchedNoise(layer, prepared.layerBox, noise, options.noiseSeed, work);
  }
  cv::Mat clamped = cv::max(cv::min(work, fullScale), 0.0);
  clamped.convertTo(result.image, frame.type());  // rounds to nearest
  return result;
}

cv::Mat contactSheet(const std::vector<cv::Mat>& images, double fullScale, int columns, int thumbWidth) {
  if (images.empty()) return cv::Mat(16, 16, CV_8UC1, cv::Scalar(32));
  const int cols = std::max(1, std::min(columns, static_cast<int>(images.size())));
  const int rows = (static_cast<int>(images.size()) + cols - 1) / cols;
  const double aspect = static_cast<double>(images[0].rows) / std::max(1, images[0].cols);
  const int thumbH = std::max(1, static_cast<int>(std::lround(thumbWidth * aspect)));
  const int gap = 4;
  cv::Mat sheet(rows * (thumbH + gap) + gap, cols * (thumbWidth + gap) + gap, CV_8UC1, cv::Scalar(32));
  for (size_t i = 0; i < images.size(); ++i) {
    cv::Mat eight;
    images[i].convertTo(eight, CV_8U, images[i].depth() == CV_8U ? 1.0 : 255.0 / fullScale);
    cv::Mat thumb;
    cv::resize(eight, thumb, cv::Size(thumbWidth, thumbH), 0, 0, cv::INTER_AREA);
    const int r = static_cast<int>(i) / cols, c = static_cast<int>(i) % cols;
    thumb.copyTo(sheet(cv::Rect(gap + c * (thumbWidth + gap), gap + r * (thumbH + gap), thumbWidth, thumbH)));
  }
  return sheet;
}

}  // namespace blurmatch::render

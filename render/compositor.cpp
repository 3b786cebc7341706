#include "render/compositor.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "render/blur_kernel.h"
#include "render/cpu_compositor.h"
#include "render/prepared_object.h"

namespace blurmatch::render {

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
  BM_ASSIGN_OR_RETURN(PreparedObject prepared, prepareObject(object, request.camera, request.pose,
                                                             request.levels.levels, kernel.rows / 2));
  cv::Mat work;
  frame.convertTo(work, CV_32F);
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
  if (options.matchNoise && !layer.empty()) addMatchedNoise(layer, prepared.layerBox, request.levels, options.noiseSeed, work);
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

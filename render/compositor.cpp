#include "render/compositor.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "render/blur_kernel.h"
#include "render/cpu_compositor.h"
#include "render/prepared_object.h"

namespace blurmatch::render {

namespace {

// The camera's output -> linear signal (and back) over `roi` of a CV_32FC1 image.
void applyTransfer(cv::Mat roi, const std::function<double(double)>& map) {
  for (int y = 0; y < roi.rows; ++y) {
    float* p = roi.ptr<float>(y);
    for (int x = 0; x < roi.cols; ++x) p[x] = static_cast<float>(map(std::max(0.0, static_cast<double>(p[x]))));
  }
}

// The camera model's neighbour mix (or its inverse) over `roi` of a CV_32FC1 image, in double.
void applyMix(cv::Mat roi, const std::function<void(cv::Mat&)>& mix) {
  cv::Mat d;
  roi.convertTo(d, CV_64F);
  mix(d);
  d.convertTo(roi, CV_32F);
}

// Multiplies (or divides) `roi`, whose top-left pixel is `origin` in the frame, by the gain.
void applyGain(cv::Mat roi, cv::Point origin, const std::function<double(double, double)>& gain, bool divide) {
  for (int y = 0; y < roi.rows; ++y) {
    float* p = roi.ptr<float>(y);
    for (int x = 0; x < roi.cols; ++x) {
      const double g = std::max(1e-3, gain(origin.x + x, origin.y + y));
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
  const PixelTransfer& transfer = options.transfer;
  auto toLinear = [&](double dn) { return transfer.hasResponse() ? transfer.toLinear(std::max(0.0, dn)) : dn; };
  levels.inkLevel = toLinear(levels.inkLevel);
  levels.paperLevel = toLinear(levels.paperLevel);
  if (transfer.hasGain()) {
    std::vector<cv::Point3d> centre{{0, 0, 0}};
    std::vector<cv::Point2d> at;
    const cv::Matx33d k(request.camera.fx, 0, request.camera.cx, 0, request.camera.fy, request.camera.cy, 0, 0, 1);
    const cv::Mat dist(1, 5, CV_64F, const_cast<double*>(request.camera.distortion.data()));
    cv::projectPoints(centre, request.pose.rvec, request.pose.tvec, k, dist, at);
    const double g = transfer.gain(at[0].x, at[0].y);
    if (!(g > 1e-3)) return invalidArgument("compositeFrame: the camera model's gain at the marker is not positive");
    levels.inkLevel /= g;
    levels.paperLevel /= g;
  }
  if (transfer.hasMix()) {
    // A plateau's level is the mix's sum times the light's.
    if (!(transfer.mixSum > 0)) return invalidArgument("compositeFrame: the camera model's neighbour mix is not positive");
    levels.inkLevel /= transfer.mixSum;
    levels.paperLevel /= transfer.mixSum;
  }
  BM_ASSIGN_OR_RETURN(PreparedObject prepared,
                      prepareObject(object, request.camera, request.pose, levels, kernel.rows / 2));
  if (!gl && !options.force) {
    const CpuRasterCost cost = estimateRasteriseCpu(prepared, options.samplesPerPx);
    if (cost.seconds > kMaxCpuCompositeSeconds) {
      std::ostringstream o;
      o << "drawing the object on the CPU would take about " << std::llround(cost.seconds) << " s of CPU ("
        << cost.primitives << " primitives x " << options.samplesPerPx << "x" << options.samplesPerPx
        << " samples a pixel x " << std::llround(cost.coveredPixels / std::max(1, cost.primitives))
        << " px each, on average), beyond the bound of " << kMaxCpuCompositeSeconds
        << " s a frame: fewer triangles or --samples, or --force";
      return invalidArgument(o.str());
    }
  }
  cv::Mat work;
  frame.convertTo(work, CV_32F);
  // Only the pixels the object may touch go to the linear signal and back;
  // with a neighbour mix, those it reaches from them too, and a margin over
  // which the inverse mix forgets the box's border (its error falls by the
  // mix's contraction a pixel: kMixMarginReaches reaches).
  constexpr int kMixMarginReaches = 16;
  const int margin = transfer.hasMix() ? (1 + kMixMarginReaches) * std::max(1, transfer.mixReachPx) : 0;
  const cv::Rect roi = (prepared.layerBox + cv::Size(2 * margin, 2 * margin) - cv::Point(margin, margin)) &
                       cv::Rect(0, 0, frame.cols, frame.rows);
  const bool linearise = transfer.any() && !roi.empty();
  if (linearise) {
    // The inverse of image formation: response, then the mix, then the gain.
    if (transfer.hasResponse()) applyTransfer(work(roi), transfer.toLinear);
    if (transfer.hasMix()) applyMix(work(roi), transfer.unmix);
    if (transfer.hasGain()) applyGain(work(roi), roi.tl(), transfer.gain, true);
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
    if (transfer.hasGain()) applyGain(work(roi), roi.tl(), transfer.gain, false);
    if (transfer.hasMix()) applyMix(work(roi), transfer.mix);
    if (transfer.hasResponse()) applyTransfer(work(roi), transfer.toOutput);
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

namespace {

// The level's gain at the marker's centre (the real marker's levels hold it).
Expected<double> gainAtMarker(const PixelTransfer& transfer, const RenderCamera& camera, const MarkerPose& pose) {
  std::vector<cv::Point3d> centre{{0, 0, 0}};
  std::vector<cv::Point2d> at;
  const cv::Matx33d k(camera.fx, 0, camera.cx, 0, camera.fy, camera.cy, 0, 0, 1);
  const cv::Mat dist(1, 5, CV_64F, const_cast<double*>(camera.distortion.data()));
  cv::projectPoints(centre, pose.rvec, pose.tvec, k, dist, at);
  const double g = transfer.gain(at[0].x, at[0].y);
  if (!(g > 1e-3)) return invalidArgument("compositeBayerFrame: the camera model's gain at the marker is not positive");
  return g;
}

// out = premultiplied + (1 - alpha) * frame at the sites of one channel.
void compositeLayerOnSites(const cv::Mat& layer, const cv::Rect& layerBox, const SiteMask& sites, cv::Mat& frame) {
  const cv::Rect visible = layerBox & cv::Rect(0, 0, frame.cols, frame.rows);
  for (int y = visible.y; y < visible.y + visible.height; ++y) {
    const cv::Vec2f* src = layer.ptr<cv::Vec2f>(y - layerBox.y);
    float* dst = frame.ptr<float>(y);
    for (int x = visible.x; x < visible.x + visible.width; ++x) {
      if (!onSite(sites, x, y)) continue;
      const cv::Vec2f s = src[x - layerBox.x];
      dst[x] = s[0] + (1.0f - s[1]) * dst[x];
    }
  }
}

}  // namespace

Expected<CompositeResult> compositeBayerFrame(const cv::Mat& mosaic, double fullScale, const VirtualObject& object,
                                              const BayerRequest& request, const CompositeOptions& options,
                                              GlCompositor* gl) {
  if (mosaic.empty() || (mosaic.type() != CV_8UC1 && mosaic.type() != CV_16UC1))
    return invalidArgument("compositeBayerFrame: expected a CV_8UC1 or CV_16UC1 mosaic");
  if (mosaic.cols != request.camera.width || mosaic.rows != request.camera.height)
    return invalidArgument("compositeBayerFrame: the mosaic is " + std::to_string(mosaic.cols) + "x" +
                           std::to_string(mosaic.rows) + ", the camera " + std::to_string(request.camera.width) + "x" +
                           std::to_string(request.camera.height));
  if (request.pattern == BayerPattern::kNone) return invalidArgument("compositeBayerFrame: no Bayer pattern");
  const PixelTransfer& transfer = options.transfer;
  if (transfer.hasMix())
    return invalidArgument("compositeBayerFrame: a camera model's neighbour mix is not drawn on a colour camera's "
                           "mosaic (it mixes sites of different channels)");
  struct Channel {
    cv::Mat kernel;
    RenderCamera camera;
    PreparedObject prepared;
    Photometry levels;  // in the signal composited in
    SiteMask sites{};
    cv::Mat layer;
  };
  std::array<Channel, 3> ch;
  cv::Rect roi;
  double seconds = 0;
  CpuRasterCost cost;
  for (int c = 0; c < 3; ++c) {
    Channel& k = ch[static_cast<size_t>(c)];
    const ChannelRequest& in = request.channels[static_cast<size_t>(c)];
    k.kernel = (cv::Mat_<float>(1, 1) << 1.0f);
    if (options.blur) {
      BM_ASSIGN_OR_RETURN(k.kernel, buildBlurKernel(in.blur));
    }
    if (!std::isfinite(in.lateral) || std::abs(in.lateral) > 0.5)
      return invalidArgument("compositeBayerFrame: channel " + std::to_string(c) + "'s lateral magnification " +
                             std::to_string(in.lateral) + " is not a lens's (|m| <= 0.5)");
    k.camera = request.camera;
    k.camera.fx *= 1.0 + in.lateral;
    k.camera.fy *= 1.0 + in.lateral;
    k.levels = in.levels.levels;
    if (transfer.hasResponse()) {
      k.levels.inkLevel = transfer.toLinear(std::max(0.0, k.levels.inkLevel));
      k.levels.paperLevel = transfer.toLinear(std::max(0.0, k.levels.paperLevel));
    }
    if (transfer.hasGain()) {
      BM_ASSIGN_OR_RETURN(const double g, gainAtMarker(transfer, request.camera, request.pose));
      k.levels.inkLevel /= g;
      k.levels.paperLevel /= g;
    }
    k.sites = bayerSites(request.pattern, c);
    BM_ASSIGN_OR_RETURN(k.prepared, prepareObject(object, k.camera, request.pose, k.levels, k.kernel.rows / 2, c));
    roi |= k.prepared.layerBox;
    const CpuRasterCost one = estimateRasteriseCpu(k.prepared, options.samplesPerPx);
    seconds += one.seconds;
    cost.primitives += one.primitives;
    cost.coveredPixels += one.coveredPixels;
  }
  if (!gl && !options.force && seconds > kMaxCpuCompositeSeconds) {
    std::ostringstream o;
    o << "drawing the object's three channels on the CPU would take about " << std::llround(seconds) << " s of CPU ("
      << cost.primitives << " primitives x " << options.samplesPerPx << "x" << options.samplesPerPx
      << " samples a pixel x " << std::llround(cost.coveredPixels / std::max(1, cost.primitives))
      << " px each, on average), beyond the bound of " << kMaxCpuCompositeSeconds
      << " s a frame: fewer triangles or --samples, or --force";
    return invalidArgument(o.str());
  }
  cv::Mat work;
  mosaic.convertTo(work, CV_32F);
  roi &= cv::Rect(0, 0, mosaic.cols, mosaic.rows);
  const bool linearise = transfer.any() && !roi.empty();
  if (linearise) {
    if (transfer.hasResponse()) applyTransfer(work(roi), transfer.toLinear);
    if (transfer.hasGain()) applyGain(work(roi), roi.tl(), transfer.gain, true);
  }
  CompositeResult result;
  result.layerBox = roi;
  for (Channel& k : ch) {
    if (gl) {
      BM_ASSIGN_OR_RETURN(k.layer, gl->renderLayer(k.prepared, k.camera, options.samplesPerPx, k.kernel));
      result.usedGl = true;
    } else {
      k.layer = blurLayerCpu(rasteriseLayerCpu(k.prepared, k.camera, options.samplesPerPx), k.kernel);
    }
    if (!k.layer.empty()) compositeLayerOnSites(k.layer, k.prepared.layerBox, k.sites, work);
  }
  if (linearise) {
    if (transfer.hasGain()) applyGain(work(roi), roi.tl(), transfer.gain, false);
    if (transfer.hasResponse()) applyTransfer(work(roi), transfer.toOutput);
  }
  if (options.matchNoise) {
    for (size_t c = 0; c < 3; ++c) {
      if (ch[c].layer.empty()) continue;
      MarkerLevels noise = request.channels[c].levels;
      noise.levels = ch[c].levels;
      addMatchedNoise(ch[c].layer, ch[c].prepared.layerBox, noise, options.noiseSeed + 0x632BE59BD9B4E019ull * (c + 1),
                      work, ch[c].sites);
    }
  }
  cv::Mat clamped = cv::max(cv::min(work, fullScale), 0.0);
  clamped.convertTo(result.image, mosaic.type());
  return result;
}

cv::Size contactThumbnailSize(cv::Size image, int box) {
  box = std::max(1, box);
  const double w = std::max(1, image.width), h = std::max(1, image.height);
  const double scale = std::min(box / w, box / h);
  return {std::clamp(static_cast<int>(std::lround(w * scale)), 1, box),
          std::clamp(static_cast<int>(std::lround(h * scale)), 1, box)};
}

cv::Mat contactThumbnail(const cv::Mat& image, double fullScale, int box) {
  if (image.empty()) return cv::Mat(1, 1, CV_8UC1, cv::Scalar(32));
  // Shrunk first (area average in the frame's own depth), then to 8 bits: the
  // frame is never converted whole.
  cv::Mat small;
  cv::resize(image, small, contactThumbnailSize(image.size(), box), 0, 0, cv::INTER_AREA);
  cv::Mat eight;
  small.convertTo(eight, CV_8U, small.depth() == CV_8U ? 1.0 : 255.0 / fullScale);
  return eight;
}

bool onContactSheet(size_t i, size_t n, size_t maxFrames) {
  if (i >= n) return false;
  if (n <= maxFrames) return true;
  // Frame i is the first of its share of the session: maxFrames shares, spread evenly.
  return i == 0 || (i * maxFrames) / n != ((i - 1) * maxFrames) / n;
}

cv::Mat contactSheet(const std::vector<cv::Mat>& images, double fullScale, int columns, int thumbWidth) {
  if (images.empty()) return cv::Mat(16, 16, CV_8UC1, cv::Scalar(32));
  const size_t count = std::min(images.size(), kContactSheetMaxFrames);
  const int cols = std::max(1, std::min(columns, static_cast<int>(count)));
  const int rows = (static_cast<int>(count) + cols - 1) / cols;
  // Each thumbnail within thumbWidth x thumbWidth, its aspect kept: a sheet of
  // bounded size whatever the frames' shape (4 x 32768 gives 1 x 320 thumbnails).
  const cv::Size cell = contactThumbnailSize(images[0].size(), thumbWidth);
  const int gap = 4;
  bool colour = false;
  for (size_t i = 0; i < count; ++i) colour = colour || images[i].channels() == 3;
  cv::Mat sheet(rows * (cell.height + gap) + gap, cols * (cell.width + gap) + gap, colour ? CV_8UC3 : CV_8UC1,
                cv::Scalar::all(32));
  for (size_t i = 0; i < count; ++i) {
    const cv::Mat& image = images[i];
    const bool ready = image.depth() == CV_8U && image.cols <= cell.width && image.rows <= cell.height &&
                       (image.cols == cell.width || image.rows == cell.height);
    cv::Mat thumb = ready ? image : contactThumbnail(image, fullScale, thumbWidth);
    if (thumb.cols > cell.width || thumb.rows > cell.height) {
      cv::Mat fitted;
      cv::resize(thumb, fitted, contactThumbnailSize(thumb.size(), std::min(cell.width, cell.height)), 0, 0,
                 cv::INTER_AREA);
      thumb = fitted;
    }
    if (colour && thumb.channels() == 1) {
      cv::Mat bgr;
      cv::cvtColor(thumb, bgr, cv::COLOR_GRAY2BGR);
      thumb = bgr;
    }
    const int r = static_cast<int>(i) / cols, c = static_cast<int>(i) % cols;
    thumb.copyTo(sheet(cv::Rect(gap + c * (cell.width + gap), gap + r * (cell.height + gap), thumb.cols, thumb.rows)));
  }
  return sheet;
}

}  // namespace blurmatch::render

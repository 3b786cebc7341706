#include "render/cpu_compositor.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "config/lens_distortion.h"

namespace blurmatch::render {
namespace {

// The ray-plane solve of one primitive: for the ray d = (nx, ny, 1),
// lambda = n.o / n.d and (s, t) = ((lambda d - o) . a1, (lambda d - o) . a2).
struct RaySetup {
  cv::Vec3d o, n, a1, a2;
  double nDotO = 0;
  double v0 = 0, v1 = 0, u0 = 0, u1 = 0;  // projected bounding box, pixels
};

}  // namespace

cv::Mat rasteriseLayerCpu(const PreparedObject& object, const RenderCamera& camera, int samplesPerPx) {
  const cv::Rect box = object.layerBox;
  if (box.empty()) return {};
  const int S = std::max(1, samplesPerPx);
  std::vector<RaySetup> setups;
  for (size_t k = 0; k < object.camera.size(); ++k) {
    const CameraPrimitive& c = object.camera[k];
    RaySetup r;
    r.o = c.originM;
    r.n = c.edgeSM.cross(c.edgeTM);
    const cv::Vec3d b1 = c.edgeTM.cross(r.n), b2 = r.n.cross(c.edgeSM);
    r.a1 = b1 / c.edgeSM.dot(b1);
    r.a2 = b2 / c.edgeTM.dot(b2);
    r.nDotO = r.n.dot(r.o);
    // Its box on the sensor (through the lens, if any).
    const cv::Vec4d& b = object.sensorBounds[k];
    r.u0 = b[0], r.v0 = b[1], r.u1 = b[2], r.v1 = b[3];
    setups.push_back(r);
  }
  const int sw = box.width * S;
  std::vector<double> depth(static_cast<size_t>(sw) * S), level(static_cast<size_t>(sw) * S);
  // Through a lens, each sample's ray comes from its undistorted position (the
  // row's samples solved once, each from its neighbour's answer); NaN where the
  // lens model folds.
  const bool distorted = camera.hasDistortion();
  std::vector<double> rayX, rayY;
  if (distorted) rayX.resize(static_cast<size_t>(sw) * S), rayY.resize(static_cast<size_t>(sw) * S);
  cv::Mat layer(box.height, box.width, CV_32FC2, cv::Scalar(0, 0));
  const double inv = 1.0 / S;
  const double ink = object.levels.inkLevel, paper = object.levels.paperLevel;
  for (int py = 0; py < box.height; ++py) {
    std::fill(depth.begin(), depth.end(), std::numeric_limits<double>::infinity());
    const double rowV0 = box.y + py - 0.5, rowV1 = rowV0 + 1.0;
    if (distorted) {
      for (int j = 0; j < S; ++j) {
        const double ny = (rowV0 + (j + 0.5) * inv - camera.cy) / camera.fy;
        lens::Point x{0, 0};
        bool chained = false;
        for (int i = 0; i < sw; ++i) {
          const lens::Point d{(box.x - 0.5 + (i + 0.5) * inv - camera.cx) / camera.fx, ny};
          if (!chained) x = d;
          chained = lens::undistort(camera.distortion, d, x);
          const size_t at = static_cast<size_t>(j) * sw + i;
          rayX[at] = chained ? x.x : std::numeric_limits<double>::quiet_NaN();
          rayY[at] = chained ? x.y : 0.0;
        }
      }
    }
    for (size_t k = 0; k < setups.size(); ++k) {
      const RaySetup& r = setups[k];
      if (r.v1 < rowV0 - inv || r.v0 > rowV1 + inv) continue;
      // Sample columns inside the primitive's projected u range (one sample of margin).
      const int i0 = std::max(0, static_cast<int>(std::floor((r.u0 - box.x + 0.5) * S - 0.5)) - 1);
      const int i1 = std::min(sw - 1, static_cast<int>(std::ceil((r.u1 - box.x + 0.5) * S - 0.5)) + 1);
      if (i0 > i1) continue;
      const Primitive& prim = object.primitives[k];
      for (int j = 0; j < S; ++j) {
        const double v = rowV0 + (j + 0.5) * inv;
        const double ny = (v - camera.cy) / camera.fy;
        for (int i = i0; i <= i1; ++i) {
          const size_t at = static_cast<size_t>(j) * sw + i;
          const double u = box.x - 0.5 + (i + 0.5) * inv;
          cv::Vec3d d((u - camera.cx) / camera.fx, ny, 1.0);
          if (distorted) {
            if (!std::isfinite(rayX[at])) continue;
            d = cv::Vec3d(rayX[at], rayY[at], 1.0);
          }
          const double nd = r.n.dot(d);
          if (nd == 0.0) continue;
          const double lambda = r.nDotO / nd;
          if (!(lambda > 0.0) || lambda >= depth[at]) continue;
          const cv::Vec3d w = lambda * d - r.o;
          double value = 0;
          if (!shadeSample(prim, object.twinId, ink, paper, w.dot(r.a1), w.dot(r.a2), value, &object.textures,
                           object.channel)) continue;
          depth[at] = lambda;
          level[at] = value;
        }
      }
    }
    cv::Vec2f* out = layer.ptr<cv::Vec2f>(py);
    const double norm = 1.0 / (S * S);
    for (int px = 0; px < box.width; ++px) {
      double sum = 0, covered = 0;
      for (int j = 0; j < S; ++j)
        for (int i = px * S; i < (px + 1) * S; ++i) {
          const size_t at = static_cast<size_t>(j) * sw + i;
          if (depth[at] < std::numeric_limits<double>::infinity()) {
            sum += level[at];
            covered += 1;
          }
        }
      out[px] = cv::Vec2f(static_cast<float>(sum * norm), static_cast<float>(covered * norm));
    }
  }
  return layer;
}

CpuRasterCost estimateRasteriseCpu(const PreparedObject& object, int samplesPerPx) {
  // Measured: about 20 ns a ray-primitive test, its shading included (one core
  // of a 2-core AMD EPYC VM, release build; 1 to 16 frame-filling triangles at 4
  // and 16 samples took 19 to 32 ns a test).
  constexpr double kSecondsPerSample = 20e-9;
  CpuRasterCost c;
  const cv::Rect box = object.layerBox;
  if (box.empty()) return c;
  const double S = std::max(1, samplesPerPx);
  for (const cv::Vec4d& b : object.sensorBounds) {
    // The rows and the sample columns the rasteriser visits for it (a sample of margin each way).
    const double u0 = std::max<double>(box.x, b[0] - 1), u1 = std::min<double>(box.x + box.width, b[2] + 1);
    const double v0 = std::max<double>(box.y, b[1] - 1), v1 = std::min<double>(box.y + box.height, b[3] + 1);
    ++c.primitives;
    if (!(u1 > u0) || !(v1 > v0)) continue;
    c.coveredPixels += (u1 - u0) * (v1 - v0);
  }
  c.samples = c.coveredPixels * S * S;
  c.seconds = c.samples * kSecondsPerSample;
  return c;
}

cv::Mat blurLayerCpu(const cv::Mat& layer, const cv::Mat& kernel) {
  if (layer.empty() || (kernel.rows == 1 && kernel.cols == 1 && kernel.at<float>(0, 0) == 1.0f)) return layer.clone();
  cv::Mat flipped, out;
  cv::flip(kernel, flipped, -1);  // filter2D correlates; the flip makes it a convolution
  cv::filter2D(layer, out, CV_32F, flipped, cv::Point(-1, -1), 0.0, cv::BORDER_CONSTANT);
  return out;
}

void compositeLayerCpu(const cv::Mat& layer, const cv::Rect& layerBox, cv::Mat& frame) {
  const cv::Rect visible = layerBox & cv::Rect(0, 0, frame.cols, frame.rows);
  for (int y = visible.y; y < visible.y + visible.height; ++y) {
    const cv::Vec2f* src = layer.ptr<cv::Vec2f>(y - layerBox.y);
    float* dst = frame.ptr<float>(y);
    for (int x = visible.x; x < visible.x + visible.width; ++x) {
      const cv::Vec2f s = src[x - layerBox.x];
      dst[x] = s[0] + (1.0f - s[1]) * dst[x];
    }
  }
}

}  // namespace blurmatch::render

#include "render/blur_kernel.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/imgproc.hpp>

namespace blurmatch::render {

int blurKernelRadius(const BlurSpec& blur) {
  const double extent = blur.rPx + blur.lPx + kGaussianReach * std::max(0.0, blur.gaussianSigmaPx);
  if (extent <= 0.0) return 0;
  return static_cast<int>(std::ceil(extent + 1.0 / std::sqrt(2.0)));
}

Expected<cv::Mat> buildBlurKernel(const BlurSpec& blur) {
  if (!std::isfinite(blur.rPx) || !std::isfinite(blur.lPx) || !std::isfinite(blur.thetaRad) || blur.rPx < 0 ||
      blur.lPx < 0)
    return invalidArgument("blur: r_px and l_px must be finite and >= 0, theta finite (got r " +
                           std::to_string(blur.rPx) + ", l " + std::to_string(blur.lPx) + ")");
  if (!std::isfinite(blur.gaussianSigmaPx) || blur.gaussianSigmaPx < 0 || blur.gaussianSigmaPx > kMaxBlurPx / 4)
    return invalidArgument("blur: the Gaussian's sigma must be 0.." + std::to_string(kMaxBlurPx / 4) + " px (got " +
                           std::to_string(blur.gaussianSigmaPx) + ")");
  if (blur.rPx + blur.lPx > kMaxBlurPx)
    return invalidArgument("blur: r + l = " + std::to_string(blur.rPx + blur.lPx) + " px is beyond the " +
                           std::to_string(kMaxBlurPx) + " px the compositor draws");
  const int R = blurKernelRadius(blur);
  cv::Mat kernel = cv::Mat::zeros(2 * R + 1, 2 * R + 1, CV_32FC1);
  if (R == 0) {
    kernel.at<float>(0, 0) = 1.0f;
    return kernel;
  }
  const int F = kFineCellsPerPx;
  const int n = (2 * R + 1) * F;           // fine cells across
  const double cell = 1.0 / F;             // px
  const double origin = -R - 0.5 + 0.5 * cell;  // centre of fine cell 0, px
  const double c = std::cos(blur.thetaRad), s = std::sin(blur.thetaRad);
  std::vector<double> fine(static_cast<size_t>(n) * n, 0.0);
  if (blur.kind == PsfKind::kExact) {
    const double r = std::max(blur.rPx, 0.75 * cell);
    const double r2 = r * r;
    const int positions = blur.lPx > 0 ? static_cast<int>(std::ceil(2.0 * blur.lPx * F)) + 1 : 1;
    std::vector<size_t> hits;
    for (int k = 0; k < positions; ++k) {
      const double a = positions == 1 ? 0.0 : -blur.lPx + 2.0 * blur.lPx * k / (positions - 1);
      const double px = a * c, py = a * s;
      // Only the fine cells within r of this disk centre.
      const int i0 = std::max(0, static_cast<int>(std::floor((px - r - origin) / cell)));
      const int i1 = std::min(n - 1, static_cast<int>(std::ceil((px + r - origin) / cell)));
      const int j0 = std::max(0, static_cast<int>(std::floor((py - r - origin) / cell)));
      const int j1 = std::min(n - 1, static_cast<int>(std::ceil((py + r - origin) / cell)));
      // Each position carries the same mass, spread over the fine cells its disk
      // covers (so that a disk smaller than a few cells does not alias).
      hits.clear();
      for (int j = j0; j <= j1; ++j) {
        const double y = origin + j * cell - py;
        for (int i = i0; i <= i1; ++i) {
          const double x = origin + i * cell - px;
          if (x * x + y * y <= r2) hits.push_back(static_cast<size_t>(j) * n + i);
        }
      }
      if (hits.empty()) {
        const int i = std::clamp(static_cast<int>(std::lround((px - origin) / cell)), 0, n - 1);
        const int j = std::clamp(static_cast<int>(std::lround((py - origin) / cell)), 0, n - 1);
        hits.push_back(static_cast<size_t>(j) * n + i);
      }
      for (size_t h : hits) fine[h] += 1.0 / static_cast<double>(hits.size());
    }
  } else {
    const double a = std::max(blur.rPx + blur.lPx, 0.75 * cell), b = std::max(blur.rPx, 0.75 * cell);
    for (int j = 0; j < n; ++j) {
      const double y = origin + j * cell;
      for (int i = 0; i < n; ++i) {
        const double x = origin + i * cell;
        const double u = (x * c + y * s) / a, v = (-x * s + y * c) / b;
        if (u * u + v * v <= 1.0) fine[static_cast<size_t>(j) * n + i] = 1.0;
      }
    }
  }
  if (blur.gaussianSigmaPx > 0) {
    // The extra Gaussian, on the same fine grid (separable, zero beyond the
    // kernel, which reaches kGaussianReach sigma past the PSF).
    const double sigmaCells = blur.gaussianSigmaPx * F;
    const int half = static_cast<int>(std::ceil(kGaussianReach * sigmaCells));
    cv::Mat g(1, 2 * half + 1, CV_64F);
    for (int i = -half; i <= half; ++i) g.at<double>(0, i + half) = std::exp(-0.5 * (i * i) / (sigmaCells * sigmaCells));
    g /= cv::sum(g)[0];
    cv::Mat f(n, n, CV_64F, fine.data());
    cv::Mat blurred;
    cv::sepFilter2D(f, blurred, CV_64F, g, g, cv::Point(-1, -1), 0.0, cv::BORDER_CONSTANT);
    blurred.copyTo(f);  // back into `fine`
  }
  double total = 0;
  for (double v : fine) total += v;
  if (total <= 0) {  // cannot happen: the centre cell is always inside
    kernel.at<float>(R, R) = 1.0f;
    return kernel;
  }
  std::vector<double> pixel(static_cast<size_t>(2 * R + 1) * (2 * R + 1), 0.0);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) pixel[static_cast<size_t>(j / F) * (2 * R + 1) + i / F] += fine[static_cast<size_t>(j) * n + i];
  for (int y = 0; y < 2 * R + 1; ++y)
    for (int x = 0; x < 2 * R + 1; ++x)
      kernel.at<float>(y, x) = static_cast<float>(pixel[static_cast<size_t>(y) * (2 * R + 1) + x] / total);
  return kernel;
}

}  // namespace blurmatch::render

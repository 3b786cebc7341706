// The blur kernel: normalised, centred, with the moments of its PSF family.
#include <cmath>
#include <numbers>

#include <gtest/gtest.h>

#include "render/blur_kernel.h"

namespace blurmatch::render {
namespace {

struct Moments {
  double sum = 0, mx = 0, my = 0, xx = 0, yy = 0, xy = 0;
};

Moments moments(const cv::Mat& k) {
  Moments m;
  const int R = k.rows / 2;
  for (int y = 0; y < k.rows; ++y)
    for (int x = 0; x < k.cols; ++x) {
      const double w = k.at<float>(y, x), dx = x - R, dy = y - R;
      m.sum += w;
      m.mx += w * dx;
      m.my += w * dy;
      m.xx += w * dx * dx;
      m.yy += w * dy * dy;
      m.xy += w * dx * dy;
    }
  return m;
}

// Binning into whole-pixel cells adds about 1/12 px^2 of variance per axis.
constexpr double kBin = 1.0 / 12.0;

TEST(RenderKernel, NoBlurIsOnePixel) {
  auto k = buildBlurKernel({PsfKind::kExact, 0, 0, 0});
  ASSERT_TRUE(k.hasValue());
  ASSERT_EQ(k->rows, 1);
  EXPECT_EQ(k->at<float>(0, 0), 1.0f);
}

TEST(RenderKernel, ExactDiskHasTheDiskVariance) {
  auto k = buildBlurKernel({PsfKind::kExact, 3.0, 0, 0});
  ASSERT_TRUE(k.hasValue());
  EXPECT_EQ(k->rows, 2 * 4 + 1);
  const Moments m = moments(*k);
  EXPECT_NEAR(m.sum, 1.0, 1e-5);
  EXPECT_NEAR(m.mx, 0.0, 1e-5);
  EXPECT_NEAR(m.my, 0.0, 1e-5);
  EXPECT_NEAR(m.xx, 9.0 / 4 + kBin, 0.03);
  EXPECT_NEAR(m.yy, 9.0 / 4 + kBin, 0.03);
}

// A camera model's extra Gaussian: the variances add (disk r^2/4 + sigma^2),
// the kernel reaches 4 sigma further, and a bad sigma is refused.
TEST(RenderKernel, AnExtraGaussianAddsItsVariance) {
  BlurSpec b{PsfKind::kExact, 2.0, 0, 0};
  b.gaussianSigmaPx = 1.2;
  auto k = buildBlurKernel(b);
  ASSERT_TRUE(k.hasValue()) << k.status().message();
  EXPECT_EQ(k->rows, 2 * static_cast<int>(std::ceil(2.0 + 4 * 1.2 + 1 / std::sqrt(2.0))) + 1);
  const Moments m = moments(*k);
  EXPECT_NEAR(m.sum, 1.0, 1e-5);
  EXPECT_NEAR(m.mx, 0.0, 1e-5);
  EXPECT_NEAR(m.xx, 4.0 / 4 + 1.44 + kBin, 0.03);
  EXPECT_NEAR(m.yy, 4.0 / 4 + 1.44 + kBin, 0.03);
  b.gaussianSigmaPx = -1;
  EXPECT_FALSE(buildBlurKernel(b).hasValue());
  b.gaussianSigmaPx = std::nan("");
  EXPECT_FALSE(buildBlurKernel(b).hasValue());
}

TEST(RenderKernel, ExactMotionRunsAlongThetaWithYDown) {
  // theta = +60 deg: from +x towards +y (down the image): x and y grow together.
  const double theta = std::numbers::pi / 3, l = 4.0;
  auto k = buildBlurKernel({PsfKind::kExact, 0.0, l, theta});
  ASSERT_TRUE(k.hasValue());
  const Moments m = moments(*k);
  // The reference: the segment's points binned into whole pixels, by brute force.
  const double c = std::cos(theta), s = std::sin(theta);
  Moments ref;
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    const double a = -l + 2 * l * (i + 0.5) / n;
    const double x = std::round(a * c), y = std::round(a * s), w = 1.0 / n;
    ref.xx += w * x * x;
    ref.yy += w * y * y;
    ref.xy += w * x * y;
  }
  EXPECT_NEAR(m.sum, 1.0, 1e-5);
  EXPECT_NEAR(m.xx, ref.xx, 0.03);
  EXPECT_NEAR(m.yy, ref.yy, 0.05);
  EXPECT_NEAR(m.xy, ref.xy, 0.03);
  EXPECT_GT(m.xy, 2.0);
}

TEST(RenderKernel, ExactIsDiskConvolvedWithSegment) {
  // Variances add under convolution: r^2/4 + l^2/3 along theta = 0.
  auto k = buildBlurKernel({PsfKind::kExact, 2.0, 3.0, 0.0});
  ASSERT_TRUE(k.hasValue());
  const Moments m = moments(*k);
  EXPECT_NEAR(m.xx, 1.0 + 3.0 + kBin, 0.08);
  EXPECT_NEAR(m.yy, 1.0 + kBin, 0.05);
}

TEST(RenderKernel, PaperIsTheUniformEllipse) {
  // Semi-axes a = r + l along theta, b = r: variances a^2/4 and b^2/4.
  auto k = buildBlurKernel({PsfKind::kPaper, 2.0, 3.0, std::numbers::pi / 2});
  ASSERT_TRUE(k.hasValue());
  const Moments m = moments(*k);
  EXPECT_NEAR(m.sum, 1.0, 1e-5);
  EXPECT_NEAR(m.yy, 25.0 / 4 + kBin, 0.1);  // theta = 90 deg: along image y
  EXPECT_NEAR(m.xx, 4.0 / 4 + kBin, 0.05);
}

TEST(RenderKernel, IsPointSymmetric) {
  auto k = buildBlurKernel({PsfKind::kExact, 1.3, 2.7, 0.4});
  ASSERT_TRUE(k.hasValue());
  const int n = k->rows;
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) EXPECT_NEAR(k->at<float>(y, x), k->at<float>(n - 1 - y, n - 1 - x), 1e-6);
}

TEST(RenderKernel, RefusesBadParameters) {
  EXPECT_FALSE(buildBlurKernel({PsfKind::kExact, -1, 0, 0}).hasValue());
  EXPECT_FALSE(buildBlurKernel({PsfKind::kExact, 0, std::nan(""), 0}).hasValue());
  EXPECT_FALSE(buildBlurKernel({PsfKind::kPaper, 50, 30, 0}).hasValue());
}

}  // namespace
}  // namespace blurmatch::render

// hw_sim's PSF kernels against closed forms: unit mass, the disk's and the
// segment's second moments (r^2/4 per axis, l^2/3 along theta), the exact
// disk-rectangle area, the identity kernel.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "hw_sim/psf_kernel.h"

namespace blurmatch::hwsim {
namespace {

TEST(HwSimPsf, DiskRectAreaMatchesMonteCarloFreeGridCount) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  for (int trial = 0; trial < 40; ++trial) {
    const double r = 0.2 + std::abs(u(rng));
    double x1 = u(rng), x2 = u(rng), y1 = u(rng), y2 = u(rng);
    if (x1 > x2) std::swap(x1, x2);
    if (y1 > y2) std::swap(y1, y2);
    // Midpoint count on a 1000 x 1000 grid over the rectangle.
    const int n = 1000;
    double inside = 0;
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const double x = x1 + (i + 0.5) * (x2 - x1) / n, y = y1 + (j + 0.5) * (y2 - y1) / n;
        inside += x * x + y * y <= r * r;
      }
    const double grid = inside / (double(n) * n) * (x2 - x1) * (y2 - y1);
    EXPECT_NEAR(diskRectArea(r, x1, x2, y1, y2), grid, 2e-3 * (x2 - x1 + y2 - y1) * r + 1e-9)
        << "r " << r << " [" << x1 << ", " << x2 << "] x [" << y1 << ", " << y2 << "]";
  }
  EXPECT_NEAR(diskRectArea(1.0, -2, 2, -2, 2), std::numbers::pi, 1e-12);
  EXPECT_NEAR(diskRectArea(1.0, 0, 2, 0, 2), std::numbers::pi / 4, 1e-12);
  EXPECT_NEAR(diskRectArea(1.0, -2, 2, 0, 2), std::numbers::pi / 2, 1e-12);
}

struct Moments {
  double sum = 0, mx = 0, my = 0, cxx = 0, cyy = 0, cxy = 0;
};

Moments momentsOf(const FinePsf& p) {
  Moments m;
  const double S = p.samplesPerPx;
  for (int dy = -p.half; dy <= p.half; ++dy)
    for (int dx = -p.half; dx <= p.half; ++dx) {
      const double w = p.at(dx, dy), x = dx / S, y = dy / S;
      m.sum += w, m.mx += w * x, m.my += w * y, m.cxx += w * x * x, m.cyy += w * y * y, m.cxy += w * x * y;
    }
  return m;
}

struct PsfCase {
  double r, l, theta, sigma;
};
class PsfMoments : public ::testing::TestWithParam<PsfCase> {};

TEST_P(PsfMoments, UnitMassAndSecondMomentsOfDiskPlusSegment) {
  const PsfCase c = GetParam();
  const int S = 8;
  auto psf = buildFinePsf({c.r, c.l, c.theta, c.sigma}, S);
  ASSERT_TRUE(psf.hasValue()) << psf.status().toString();
  const Moments m = momentsOf(*psf);
  EXPECT_NEAR(m.sum, 1.0, 1e-12);
  EXPECT_NEAR(m.mx, 0.0, 1e-9);
  EXPECT_NEAR(m.my, 0.0, 1e-9);
  // Continuous covariance: disk r^2/4 I + segment l^2/3 u u^T + Gaussian sigma^2 I.
  const double ux = std::cos(c.theta), uy = std::sin(c.theta);
  const double iso = c.r * c.r / 4 + c.sigma * c.sigma, seg = c.l * c.l / 3;
  // Cell masses sit at cell centres, not at their centroids: the discrete
  // second moment differs by the within-cell spread, about 1/(12 S^2) per axis.
  const double tol = 1.0 / (6.0 * S * S) + 2e-3 * (iso + seg);
  EXPECT_NEAR(m.cxx, iso + seg * ux * ux, tol);
  EXPECT_NEAR(m.cyy, iso + seg * uy * uy, tol);
  EXPECT_NEAR(m.cxy, seg * ux * uy, tol);
  // With the pixel aperture the kernel still sums to 1.
  const ApertureKernel k = makeApertureKernel(*psf);
  double s = 0;
  for (int dy = -k.radius; dy <= k.radius; ++dy)
    for (int dx = -k.radius; dx <= k.radius; ++dx) s += k.pixelAt(dx, dy);
  EXPECT_NEAR(s, 1.0, 1e-9);
}

INSTANTIATE_TEST_SUITE_P(Cases, PsfMoments,
                         ::testing::Values(PsfCase{0, 0, 0, 0}, PsfCase{0.5, 0, 0, 0}, PsfCase{3, 0, 0, 0},
                                           PsfCase{0, 2, 0.3, 0}, PsfCase{0, 3, 2.0, 0}, PsfCase{1, 2, 0.7, 0},
                                           PsfCase{2.5, 2.5, 2.0, 0}, PsfCase{0.5, 1.5, 1.2, 0.8},
                                           PsfCase{0.05, 4, 2.9, 0}));

TEST(HwSimPsf, ZeroBlurIsTheIdentity) {
  auto psf = buildFinePsf({0, 0, 0, 0}, 8);
  ASSERT_TRUE(psf.hasValue());
  EXPECT_EQ(psf->at(0, 0), 1.0);
  const ApertureKernel k = makeApertureKernel(*psf);
  EXPECT_NEAR(k.pixelAt(0, 0), 1.0, 1e-12);
}

TEST(HwSimPsf, NegativeRadiusIsRejected) {
  auto psf = buildFinePsf({-1, 0, 0, 0}, 8);
  ASSERT_FALSE(psf.hasValue());
  EXPECT_NE(psf.status().message().find("r_px"), std::string::npos);
}

}  // namespace
}  // namespace blurmatch::hwsim

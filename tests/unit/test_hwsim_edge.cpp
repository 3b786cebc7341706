// A rendered straight edge against the closed forms: the disk's edge spread
// function (seed Eq. 9) convolved with the motion segment's projection and the
// pixel's trapezoid, integrated numerically here, independently of hw_sim.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numbers>
#include <vector>

#include <opencv2/calib3d.hpp>

#include "hw_sim/renderer.h"

namespace blurmatch::hwsim {
namespace {

constexpr double kPi = std::numbers::pi;

// Fraction of a unit-mass disk of radius r lying at signed position <= t along any axis.
double diskEsf(double t, double r) {
  if (r <= 0.0) return t > 0 ? 1.0 : (t < 0 ? 0.0 : 0.5);
  const double u = std::clamp(t / r, -1.0, 1.0);
  return 0.5 + (u * std::sqrt(1.0 - u * u) + std::asin(u)) / kPi;
}

// A 1-D density on a grid of step h centred at 0: the uniform density of `width` (a delta if tiny).
std::vector<double> boxDensity(double width, double h) {
  const int n = std::max(1, static_cast<int>(std::lround(width / h)));
  return std::vector<double>(static_cast<size_t>(n), 1.0 / n);
}

std::vector<double> convolve(const std::vector<double>& a, const std::vector<double>& b) {
  std::vector<double> c(a.size() + b.size() - 1, 0.0);
  for (size_t i = 0; i < a.size(); ++i)
    for (size_t j = 0; j < b.size(); ++j) c[i + j] += a[i] * b[j];
  return c;
}

// The CDF at d of (disk projection + segment projection + pixel trapezoid) along the normal at psi.
struct EdgeModel {
  double r, h = 1e-3;
  std::vector<double> w;  // weights of segment * trapezoid, centred
  EdgeModel(double rPx, double lPx, double thetaRad, double psi) : r(rPx) {
    const double L = lPx * std::abs(std::cos(psi - thetaRad));
    w = convolve(convolve(boxDensity(2.0 * L, h), boxDensity(std::abs(std::cos(psi)), h)),
                 boxDensity(std::abs(std::sin(psi)), h));
  }
  double cdf(double d) const {
    const double c = 0.5 * (static_cast<double>(w.size()) - 1.0);
    double s = 0.0;
    for (size_t i = 0; i < w.size(); ++i) s += w[i] * diskEsf(d - (static_cast<double>(i) - c) * h, r);
    return s;
  }
};

struct EdgeCase {
  double r, l, theta, psi;
};

class StraightEdge : public ::testing::TestWithParam<EdgeCase> {};

TEST_P(StraightEdge, ProfileMatchesClosedFormWithinTwoTenthsOfAPercent) {
  const EdgeCase c = GetParam();
  PinholeCamera cam;
  cam.width = 64, cam.height = 48, cam.fx = cam.fy = 400.0, cam.cx = 31.5, cam.cy = 23.5;
  MarkerLook look;
  look.id = 0;
  look.sizeM = 0.2;  // body 80 px at 1 m
  look.inkAlbedo = 0.05, look.paperAlbedo = 0.85, look.backgroundAlbedo = 0.85;
  // Facing the camera (Rx(pi)), turned by psi about the optical axis.
  cv::Mat Rx = (cv::Mat_<double>(3, 3) << 1, 0, 0, 0, -1, 0, 0, 0, -1);
  cv::Mat Rz = (cv::Mat_<double>(3, 3) << std::cos(c.psi), -std::sin(c.psi), 0, std::sin(c.psi), std::cos(c.psi), 0, 0, 0, 1);
  cv::Mat R = Rz * Rx, rv;
  cv::Rodrigues(R, rv);
  OpticalFrame f;
  f.rvec = {rv.at<double>(0), rv.at<double>(1), rv.at<double>(2)};
  // The right side's point (0.5 s, -0.2 s) lands on the optical axis: id 0 has
  // no dot near that part of the side, the corner is 24 px away.
  const double nx = std::cos(c.psi), ny = std::sin(c.psi);
  const double X = 0.5 * look.sizeM, Y = 0.2 * look.sizeM;  // image of (X, -Y) before the turn
  f.tvec = {-(nx * X - ny * Y), -(ny * X + nx * Y), 1.0};
  f.psf = {c.r, c.l, c.theta, 0.0};
  auto img = renderOptical(cam, look, f);
  ASSERT_TRUE(img.hasValue()) << img.status().toString();
  const EdgeModel model(c.r, c.l, c.theta, c.psi);
  const double contrast = look.paperAlbedo - look.inkAlbedo;
  double worst = 0.0;
  int checked = 0;
  const double reach = c.r + c.l + 2.0;
  for (int y = 0; y < cam.height; ++y)
    for (int x = 0; x < cam.width; ++x) {
      const double dx = x - cam.cx, dy = y - cam.cy;
      const double d = dx * nx + dy * ny;      // towards the paper
      const double along = -dx * ny + dy * nx; // along the side
      if (std::abs(d) > reach || std::abs(along) > 10.0) continue;
      const double expected = look.inkAlbedo + contrast * model.cdf(d);
      const double err = std::abs(img->at<double>(y, x) - expected) / contrast;
      if (err > 0.003 && std::getenv("HWSIM_EDGE_DEBUG"))
        std::printf("x %d y %d d %.3f along %.3f got %.5f want %.5f\n", x, y, d, along, img->at<double>(y, x), expected);
      worst = std::max(worst, err);
      ++checked;
    }
  EXPECT_GT(checked, 60);
  std::printf("worst %.5f of the contrast over %d pixels\n", worst, checked);
  EXPECT_LE(worst, 0.002) << "r " << c.r << " l " << c.l << " theta " << c.theta << " psi " << c.psi;
}

INSTANTIATE_TEST_SUITE_P(Cases, StraightEdge,
                         ::testing::Values(EdgeCase{0.0, 0.0, 0.0, 0.0}, EdgeCase{0.0, 0.0, 0.0, 0.41},
                                           EdgeCase{0.5, 0.0, 0.0, 0.0}, EdgeCase{0.5, 0.0, 0.0, 0.3},
                                           EdgeCase{2.0, 0.0, 0.0, 0.7}, EdgeCase{1.0, 2.0, 0.4, 0.2},
                                           EdgeCase{0.0, 3.0, 1.0, 0.5}, EdgeCase{2.5, 2.5, 2.0, 1.1},
                                           EdgeCase{0.5, 1.0, 2.6, 2.2}));

}  // namespace
}  // namespace blurmatch::hwsim

// hw_sim's geometry against OpenCV and the marker spec: the painter equals
// marker::paintAt, undistortion inverts OpenCV's model, rendered corners land
// where cv::projectPoints puts them (0.01 px), the rendered ID decodes.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include <opencv2/calib3d.hpp>

#include "hw_sim/renderer.h"
#include "marker/marker_spec.h"

namespace blurmatch::hwsim {
namespace {

TEST(HwSimGeometry, PainterAgreesWithMarkerSpec) {
  std::mt19937 rng(0);
  std::uniform_real_distribution<double> u(-0.8, 0.8);
  for (int id : {0, 7, 170, 255}) {
    MarkerLook look;
    look.id = id;
    const MarkerPainter p(look);
    for (int i = 0; i < 100000; ++i) {
      const double x = u(rng), y = u(rng);
      double want = look.backgroundAlbedo;
      if (marker::isInsideQuietZone(x, y))
        want = marker::paintAt(id, x, y) == marker::Paint::kWhite ? look.paperAlbedo : look.inkAlbedo;
      ASSERT_EQ(p.albedo(x, y), want) << "id " << id << " at " << x << ", " << y;
      // The distance bound: no colour change within it.
      const double d = p.edgeDistance(x, y);
      const double a = 2.0 * 3.14159265 * (i % 16) / 16.0;
      EXPECT_EQ(p.albedo(x + 0.99 * d * std::cos(a), y + 0.99 * d * std::sin(a)), p.albedo(x, y));
    }
  }
}

TEST(HwSimGeometry, UndistortInvertsOpenCvsModel) {
  PinholeCamera cam;
  cam.width = 640, cam.height = 480, cam.fx = cam.fy = 600, cam.cx = 319.5, cam.cy = 239.5;
  cam.distortion = {-0.25, 0.08, 0.001, -0.0015, -0.01};
  cv::Mat K = (cv::Mat_<double>(3, 3) << cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1);
  cv::Mat dist(1, 5, CV_64F, cam.distortion.data());
  std::vector<cv::Point3d> pts;
  for (double x = -0.5; x <= 0.5; x += 0.1)
    for (double y = -0.4; y <= 0.4; y += 0.1) pts.emplace_back(x, y, 1.0);
  std::vector<cv::Point2d> px;
  cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, dist, px);
  for (size_t i = 0; i < pts.size(); ++i) {
    Vec2 n;
    ASSERT_TRUE(cam.pixelToNormalized({px[i].x, px[i].y}, n));
    EXPECT_NEAR(n.x, pts[i].x, 1e-9);
    EXPECT_NEAR(n.y, pts[i].y, 1e-9);
    Vec2 back;
    ASSERT_TRUE(cam.project({pts[i].x, pts[i].y, 1.0}, back));
    EXPECT_NEAR(back.x, px[i].x, 1e-9);
    EXPECT_NEAR(back.y, px[i].y, 1e-9);
  }
}

struct RenderSetup {
  PinholeCamera cam;
  MarkerLook look;
  OpticalFrame frame;
  cv::Mat K, dist;
};

RenderSetup tiltedMarker(std::array<double, 5> distortion) {
  RenderSetup s;
  s.cam.width = 150, s.cam.height = 130, s.cam.fx = 300, s.cam.fy = 305, s.cam.cx = 74.2, s.cam.cy = 64.7;
  s.cam.distortion = distortion;
  s.look.id = 0;
  s.look.sizeM = 0.1;
  s.look.backgroundAlbedo = s.look.paperAlbedo;  // only the body's sides are edges out there
  cv::Mat R1, R2, rv;
  cv::Rodrigues(cv::Vec3d(3.14159265 + 0.25, 0, 0), R1);
  cv::Rodrigues(cv::Vec3d(0, 0.2, 0.3), R2);
  cv::Rodrigues(R2 * R1, rv);
  s.frame.rvec = {rv.at<double>(0), rv.at<double>(1), rv.at<double>(2)};
  s.frame.tvec = {0.003, -0.002, 0.45};
  s.K = (cv::Mat_<double>(3, 3) << s.cam.fx, 0, s.cam.cx, 0, s.cam.fy, s.cam.cy, 0, 0, 1);
  s.dist = cv::Mat(1, 5, CV_64F);
  for (int i = 0; i < 5; ++i) s.dist.at<double>(i) = distortion[static_cast<size_t>(i)];
  return s;
}

std::vector<cv::Point2d> project(const RenderSetup& s, const std::vector<cv::Point3d>& markerUnits) {
  std::vector<cv::Point3d> m;
  for (const auto& p : markerUnits) m.emplace_back(p.x * s.look.sizeM, p.y * s.look.sizeM, 0.0);
  std::vector<cv::Point2d> px;
  cv::projectPoints(m, cv::Vec3d(s.frame.rvec[0], s.frame.rvec[1], s.frame.rvec[2]),
                    cv::Vec3d(s.frame.tvec[0], s.frame.tvec[1], s.frame.tvec[2]), s.K, s.dist, px);
  return px;
}

// Edge position along a row (near-vertical side) or a column, from the ink
// area in a window: exact for a straight edge, since a strip's ink area is the
// edge's position at the strip's centre line.
struct EdgeSample {
  double along, across;
};

std::vector<EdgeSample> sampleSide(const cv::Mat& img, const RenderSetup& s, cv::Point2d a, cv::Point2d b, bool rows) {
  const double ink = s.look.inkAlbedo, paper = s.look.paperAlbedo;
  std::vector<EdgeSample> out;
  const double lo = rows ? std::min(a.y, b.y) : std::min(a.x, b.x), hi = rows ? std::max(a.y, b.y) : std::max(a.x, b.x);
  for (int t = static_cast<int>(std::ceil(lo + 8)); t <= static_cast<int>(std::floor(hi - 8)); ++t) {
    // Approximate crossing from the corner chord, window +-6 px.
    const double f = (t - (rows ? a.y : a.x)) / ((rows ? b.y : b.x) - (rows ? a.y : a.x));
    const double guess = rows ? a.x + f * (b.x - a.x) : a.y + f * (b.y - a.y);
    const int c0 = static_cast<int>(std::lround(guess)) - 6, c1 = c0 + 12;
    const double v0 = rows ? img.at<double>(t, c0) : img.at<double>(c0, t);
    const bool inkFirst = v0 < 0.5 * (ink + paper);
    double inkArea = 0;
    for (int c = c0; c <= c1; ++c) inkArea += (paper - (rows ? img.at<double>(t, c) : img.at<double>(c, t))) / (paper - ink);
    const double pos = inkFirst ? c0 - 0.5 + inkArea : c1 + 0.5 - inkArea;
    out.push_back({static_cast<double>(t), pos});
  }
  return out;
}

// Fits across = sum_k c_k along^k (degree 1 for straight, 2 for distorted sides).
std::vector<double> fitPoly(const std::vector<EdgeSample>& s, int degree) {
  cv::Mat A(static_cast<int>(s.size()), degree + 1, CV_64F), y(static_cast<int>(s.size()), 1, CV_64F), c;
  for (size_t i = 0; i < s.size(); ++i) {
    for (int k = 0; k <= degree; ++k) A.at<double>(static_cast<int>(i), k) = std::pow(s[i].along, k);
    y.at<double>(static_cast<int>(i)) = s[i].across;
  }
  cv::solve(A, y, c, cv::DECOMP_SVD);
  return std::vector<double>(c.begin<double>(), c.end<double>());
}

double evalPoly(const std::vector<double>& c, double t) {
  double v = 0;
  for (size_t k = 0; k < c.size(); ++k) v += c[k] * std::pow(t, static_cast<double>(k));
  return v;
}

void expectCornersWhereOpenCvPutsThem(std::array<double, 5> distortion, int degree, double tolPx) {
  RenderSetup s = tiltedMarker(distortion);
  auto img = renderOptical(s.cam, s.look, s.frame);
  ASSERT_TRUE(img.hasValue()) << img.status().toString();
  std::vector<cv::Point3d> corners;
  for (const auto& c : marker::cornersUnit()) corners.emplace_back(c.x, c.y, 0.0);
  const auto px = project(s, corners);
  // Sides: 0-1 top, 1-2 right, 2-3 bottom, 3-0 left (in the marker).
  std::vector<std::vector<double>> fits(4);
  std::vector<bool> byRows(4);
  for (int k = 0; k < 4; ++k) {
    const cv::Point2d a = px[static_cast<size_t>(k)], b = px[static_cast<size_t>((k + 1) % 4)];
    byRows[static_cast<size_t>(k)] = std::abs(b.y - a.y) > std::abs(b.x - a.x);
    const auto samples = sampleSide(*img, s, a, b, byRows[static_cast<size_t>(k)]);
    ASSERT_GT(samples.size(), 20u);
    fits[static_cast<size_t>(k)] = fitPoly(samples, degree);
  }
  for (int k = 0; k < 4; ++k) {
    // Corner k joins side k-1 and side k; intersect by fixed-point iteration.
    const auto& f1 = fits[static_cast<size_t>((k + 3) % 4)];
    const auto& f2 = fits[static_cast<size_t>(k)];
    const bool r1 = byRows[static_cast<size_t>((k + 3) % 4)], r2 = byRows[static_cast<size_t>(k)];
    ASSERT_NE(r1, r2);
    double x = px[static_cast<size_t>(k)].x, y = px[static_cast<size_t>(k)].y;
    for (int it = 0; it < 100; ++it) {
      if (r1) x = evalPoly(f1, y); else y = evalPoly(f1, x);
      if (r2) x = evalPoly(f2, y); else y = evalPoly(f2, x);
    }
    EXPECT_NEAR(x, px[static_cast<size_t>(k)].x, tolPx) << "corner " << k;
    EXPECT_NEAR(y, px[static_cast<size_t>(k)].y, tolPx) << "corner " << k;
  }
}

TEST(HwSimGeometry, CornersLandWhereProjectPointsPutsThem) {
  expectCornersWhereOpenCvPutsThem({0, 0, 0, 0, 0}, 1, 0.01);
}

TEST(HwSimGeometry, CornersLandWhereProjectPointsPutsThemUnderDistortion) {
  // Curved sides: a quadratic fit per side (the residual curvature is below 0.01 px here).
  expectCornersWhereOpenCvPutsThem({-0.08, 0.0, 0.0005, -0.0004, 0.0}, 2, 0.01);
}

TEST(HwSimGeometry, RenderedIdDecodes) {
  for (int id : {0, 7, 89, 200, 255}) {
    RenderSetup s = tiltedMarker({-0.05, 0.01, 0, 0, 0});
    s.look.id = id;
    s.frame.psf = {1.0, 0.8, 0.6, 0.0};
    auto img = renderOptical(s.cam, s.look, s.frame);
    ASSERT_TRUE(img.hasValue());
    std::vector<cv::Point3d> slots;
    for (int k = 0; k < marker::kSlotCount; ++k) {
      const auto c = marker::slotCentre(k);
      slots.emplace_back(c.x, c.y, 0.0);
    }
    const auto px = project(s, slots);
    std::array<bool, marker::kSlotCount> observed{};
    for (int k = 0; k < marker::kSlotCount; ++k) {
      const cv::Point2d p = px[static_cast<size_t>(k)];
      const int x = static_cast<int>(std::floor(p.x)), y = static_cast<int>(std::floor(p.y));
      const double fx = p.x - x, fy = p.y - y;
      const cv::Mat& m = *img;
      const double v = (1 - fy) * ((1 - fx) * m.at<double>(y, x) + fx * m.at<double>(y, x + 1)) +
                       fy * ((1 - fx) * m.at<double>(y + 1, x) + fx * m.at<double>(y + 1, x + 1));
      observed[static_cast<size_t>(k)] = v > 0.5 * (s.look.inkAlbedo + s.look.paperAlbedo);
    }
    const auto d = marker::decodeSlots(observed);
    ASSERT_TRUE(d.has_value()) << "id " << id;
    EXPECT_EQ(d->id, id);
    EXPECT_EQ(d->quarterTurns, 0);
  }
}

}  // namespace
}  // namespace blurmatch::hwsim

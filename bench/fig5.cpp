// The seed's Fig. 5 and its peers: a marker at 0.9 m as defocus grows (r 0..6 px),
// 1024x768, f = 1440 px, a 0.10 m marker (160 px), three tilted poses per r, noise on,
// fixed seeds. Distance from the corners (IPPE square) for plain thresholding (the
// ARToolKit way) and for ours; corner RMSE for ours, the thresholding, OpenCV ArUco
// (SUBPIX, CONTOUR) and AprilTag 3, each on its own marker rendered by hw_sim at the
// same blur. Prints markdown tables.
//   build-bench/bin/bench_fig5
// libapriltag's common/ headers declare C functions without extern "C".
extern "C" {
#include <apriltag/apriltag.h>
#include <apriltag/tag36h11.h>
}

#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <iostream>
#include <map>
#include <numbers>
#include <string>
#include <vector>

#include <opencv2/aruco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include "bench/estimation_bench_support.h"
#include "estimation/estimator.h"
#include "hw_sim/peer_markers.h"
#include "hw_sim/renderer.h"
#include "hw_sim/sensor.h"
#include "marker/marker_spec.h"
#include "estimation/third_party_logging.h"

using namespace blurmatch;

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kSizeM = 0.10;
constexpr double kDistanceM = 0.9;
using Quad = std::array<cv::Point2d, 4>;

hwsim::PinholeCamera camera() {
  hwsim::PinholeCamera c;
  c.width = 1024, c.height = 768, c.fx = c.fy = 1440, c.cx = 511.5, c.cy = 383.5;
  return c;
}
cv::Matx33d kMatrix() {
  const auto c = camera();
  return {c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1};
}

struct Pose {
  std::array<double, 3> rvec, tvec;
};
std::vector<Pose> poses() {
  const double off = 0.012, z = std::sqrt(kDistanceM * kDistanceM - 2 * off * off);
  return {{{kPi + 0.10, 0.05, 0.2}, {off, -off, z}},
          {{kPi - 0.08, 0.10, -0.4}, {-off, off, z}},
          {{kPi, -0.12, 0.9}, {off, off, z}}};
}

cv::Mat sensorImage(const cv::Mat& optical, double paperAlbedo, uint64_t seed) {
  const cv::Mat e = hwsim::meanElectrons(optical, 6000 / paperAlbedo, {});
  return hwsim::readOut(e, hwsim::SensorModel{}, {}, seed);
}

Quad project(const std::array<cv::Point3d, 4>& obj, const Pose& p) {
  std::vector<cv::Point2d> img;
  cv::projectPoints(std::vector<cv::Point3d>(obj.begin(), obj.end()), cv::Vec3d(p.rvec[0], p.rvec[1], p.rvec[2]),
                    cv::Vec3d(p.tvec[0], p.tvec[1], p.tvec[2]), kMatrix(), cv::noArray(), img);
  return {img[0], img[1], img[2], img[3]};
}

// Squared corner errors after matching each found corner to its nearest true one.
double sumSqMatched(const Quad& found, const Quad& truth, cv::Point2d shift = {0, 0}) {
  double ss = 0;
  for (const auto& f : found) {
    double best = 1e300;
    for (const auto& t : truth) best = std::min(best, std::pow(cv::norm(f + shift - t), 2));
    ss += best;
  }
  return ss;
}
cv::Point2d meanOffset(const Quad& found, const Quad& truth) {
  cv::Point2d sum(0, 0);
  for (const auto& f : found) {
    double best = 1e300;
    cv::Point2d d;
    for (const auto& t : truth)
      if (cv::norm(f - t) < best) best = cv::norm(f - t), d = f - t;
    sum += d;
  }
  return sum / 4.0;
}

// The ARToolKit way: one global threshold, the dark regions' contours, a
// quadrilateral, a line fit to each side's contour points, corners from the
// intersections. `level` is the threshold in grey levels.
std::optional<Quad> thresholdCorners(const cv::Mat& img, double level) {
  cv::Mat bin;
  cv::threshold(img, bin, level, 255, cv::THRESH_BINARY_INV);
  std::vector<std::vector<cv::Point>> contours;
  std::vector<cv::Vec4i> hierarchy;
  cv::findContours(bin, contours, hierarchy, cv::RETR_CCOMP, cv::CHAIN_APPROX_NONE);
  std::optional<Quad> best;
  double bestArea = 0;
  for (size_t ci = 0; ci < contours.size(); ++ci) {
    if (hierarchy[ci][3] != -1) continue;  // a hole's outline (e.g. the quiet zone inside the background), not a dark region's
    const auto& c = contours[ci];
    const double area = std::abs(cv::contourArea(c));
    if (area < 2000 || area < bestArea) continue;
    const cv::Rect box = cv::boundingRect(c);  // the background beyond the quiet zone touches the border
    if (box.x <= 1 || box.y <= 1 || box.br().x >= img.cols - 1 || box.br().y >= img.rows - 1) continue;
    std::vector<cv::Point> hull, poly;
    cv::convexHull(c, hull);
    cv::approxPolyDP(hull, poly, 0.03 * cv::arcLength(hull, true), true);
    if (poly.size() != 4) continue;
    std::array<cv::Vec4f, 4> lines;
    for (int i = 0; i < 4; ++i) {
      const cv::Point2d a = poly[i], b = poly[(i + 1) % 4], d = b - a;
      const double len = cv::norm(d);
      std::vector<cv::Point2f> pts;
      for (const auto& p : c) {
        const cv::Point2d v = cv::Point2d(p) - a;
        const double along = v.dot(d) / (len * len), across = std::abs(v.x * d.y - v.y * d.x) / len;
        if (along > 0.1 && along < 0.9 && across < 3) pts.emplace_back(p);
      }
      if (pts.size() < 5) break;
      cv::fitLine(pts, lines[i], cv::DIST_L2, 0, 0.01, 0.01);
    }
    Quad q;
    bool ok = true;
    for (int i = 0; i < 4 && ok; ++i) {
      const cv::Vec4f &l1 = lines[(i + 3) % 4], &l2 = lines[i];
      const double den = l1[0] * l2[1] - l1[1] * l2[0];
      if (std::abs(den) < 1e-6) ok = false;
      const double t = ((l2[2] - l1[2]) * l2[1] - (l2[3] - l1[3]) * l2[0]) / den;
      q[i] = {l1[2] + t * l1[0], l1[3] + t * l1[1]};
    }
    if (!ok) continue;
    best = q;
    bestArea = area;
  }
  return best;
}

double distanceFromCorners(const Quad& corners, const std::array<cv::Point3d, 4>& obj, const Quad& truth) {
  // Order the found corners like the object points (nearest true corner).
  std::vector<cv::Point2d> ordered(4);
  for (int i = 0; i < 4; ++i) {
    double best = 1e300;
    for (const auto& f : corners)
      if (cv::norm(f - truth[i]) < best) best = cv::norm(f - truth[i]), ordered[i] = f;
  }
  cv::Mat rvec, tvec;
  cv::solvePnP(std::vector<cv::Point3d>(obj.begin(), obj.end()), ordered, kMatrix(), cv::noArray(), rvec, tvec, false,
               cv::SOLVEPNP_IPPE_SQUARE);
  return cv::norm(tvec);
}

std::string fmt(double v, int digits = 3) {
  char b[32];
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

struct Acc {
  double ss = 0;
  int corners = 0, missed = 0;
  std::vector<double> distErrPct;
  void add(const std::optional<Quad>& q, const Quad& truth, cv::Point2d shift = {0, 0}) {
    if (!q) {
      ++missed;
      return;
    }
    ss += sumSqMatched(*q, truth, shift);
    corners += 4;
  }
  std::string rmse() const {
    if (corners == 0) return "not found";
    std::string s = fmt(std::sqrt(ss / corners));
    if (missed) s += " (" + std::to_string(missed) + " missed)";
    return s;
  }
};

}  // namespace

int main() {
  blurmatch::estimation::routeThirdPartyLogging();  // Ceres' glog lines through BLURMATCH_LOG
  cv::setNumThreads(1);
  struct {
    int frames = 0, r = 0, l = 0, rvec = 0, tvec = 0, poseComponents = 0;
  } cover;
  const auto cam = camera();
  const std::array<cv::Point3d, 4> obj = {cv::Point3d(-kSizeM / 2, kSizeM / 2, 0), {kSizeM / 2, kSizeM / 2, 0},
                                          {kSizeM / 2, -kSizeM / 2, 0}, {-kSizeM / 2, -kSizeM / 2, 0}};
  // Peers' markers.
  auto dict = cv::aruco::getPredefinedDictionary(cv::aruco::DICT_4X4_50);
  cv::Mat arucoCells;
  cv::aruco::drawMarker(dict, 7, 6, arucoCells, 1);
  auto arucoMarker = hwsim::gridMarkerFromImage(arucoCells, kSizeM);
  apriltag_family_t* tf = tag36h11_create();
  image_u8_t* tagImg = apriltag_to_image(tf, 7);
  // The tag image is 10 x 10 cells with a one-cell white border; keep the 8 x 8 inside the border.
  cv::Mat tagCells(8, 8, CV_8UC1);
  for (int r = 0; r < 8; ++r)
    for (int c = 0; c < 8; ++c) tagCells.at<uint8_t>(r, c) = tagImg->buf[(r + 1) * tagImg->stride + (c + 1)];
  // image_u8_destroy is not exported by libapriltag 3.3: free as it would (buffer, then struct).
  std::free(tagImg->buf);
  std::free(tagImg);
  auto tagMarker = hwsim::gridMarkerFromImage(tagCells, kSizeM);
  if (!arucoMarker || !tagMarker) {
    std::cerr << "peer markers: " << arucoMarker.status().toString() << tagMarker.status().toString() << "\n";
    return 1;
  }
  arucoMarker->quietCells = 2;  // 0.33 of the side
  tagMarker->quietCells = 2;    // 0.25 of the side, as ours
  apriltag_detector_t* td = apriltag_detector_create();
  apriltag_detector_add_family(td, tf);
  td->quad_decimate = 1.0;  // full resolution (the default 2.0 halves it)
  td->nthreads = 1;
  td->refine_edges = true;

  auto subpix = cv::aruco::DetectorParameters::create();
  subpix->cornerRefinementMethod = cv::aruco::CORNER_REFINE_SUBPIX;
  auto contour = cv::aruco::DetectorParameters::create();
  contour->cornerRefinementMethod = cv::aruco::CORNER_REFINE_CONTOUR;
  auto arucoCorners = [&](const cv::Mat& img, const cv::Ptr<cv::aruco::DetectorParameters>& p) -> std::optional<Quad> {
    std::vector<std::vector<cv::Point2f>> corners;
    std::vector<int> ids;
    cv::aruco::detectMarkers(img, dict, corners, ids, p);
    for (size_t i = 0; i < ids.size(); ++i)
      if (ids[i] == 7) return Quad{corners[i][0], corners[i][1], corners[i][2], corners[i][3]};
    return std::nullopt;
  };
  auto tagCorners = [&](const cv::Mat& img) -> std::optional<Quad> {
    image_u8_t im{img.cols, img.rows, static_cast<int32_t>(img.step), const_cast<uint8_t*>(img.data)};
    zarray_t* dets = apriltag_detector_detect(td, &im);
    std::optional<Quad> out;
    for (int i = 0; i < zarray_size(dets); ++i) {
      apriltag_detection_t* d;
      zarray_get(dets, i, &d);
      if (d->id == 7) out = Quad{cv::Point2d(d->p[0][0], d->p[0][1]), {d->p[1][0], d->p[1][1]},
                                 {d->p[2][0], d->p[2][1]}, {d->p[3][0], d->p[3][1]}};
    }
    apriltag_detections_destroy(dets);
    return out;
  };

  // The pixel conventions on sharp renders (r = 0, no noise visible in the mean offset).
  cv::Point2d arucoShift(0, 0), tagShift(0, 0);
  {
    const Pose p = poses()[0];
    hwsim::OpticalFrame f;
    f.rvec = p.rvec, f.tvec = p.tvec;
    const Quad truth = project(obj, p);
    auto a = hwsim::renderGridMarkerOptical(cam, *arucoMarker, f);
    auto t = hwsim::renderGridMarkerOptical(cam, *tagMarker, f);
    const auto ac = arucoCorners(sensorImage(*a, 0.85, 1), subpix);
    const auto tc = tagCorners(sensorImage(*t, 0.85, 1));
    std::cout << "### Pixel conventions on a sharp render (r = 0)\n\n";
    if (ac) {
      const auto o = meanOffset(*ac, truth);
      std::cout << "- ArUco (SUBPIX) mean corner offset from truth: (" << fmt(o.x) << ", " << fmt(o.y)
                << ") px: OpenCV's convention (pixel centres at integers) is ours; no shift applied.\n";
    }
    if (tc) {
      const auto o = meanOffset(*tc, truth);
      // The convention differs by whole half pixels: round the sharp offset to one.
      tagShift = {-std::round(2 * o.x) / 2, -std::round(2 * o.y) / 2};
      std::cout << "- AprilTag 3 mean corner offset from truth: (" << fmt(o.x) << ", " << fmt(o.y)
                << ") px: its corners are shifted by (" << fmt(tagShift.x, 1) << ", " << fmt(tagShift.y, 1)
                << ") px in every table below.\n";
    }
    std::cout << "\n";
  }

  const std::vector<double> radii = {0, 1, 2, 3, 4, 5, 6};
  std::map<double, std::map<std::string, Acc>> res;
  uint64_t seed = 500;
  for (double r : radii) {
    for (const Pose& p : poses()) {
      hwsim::OpticalFrame f;
      f.rvec = p.rvec, f.tvec = p.tvec;
      f.psf.rPx = r;
      const Quad truth = project(obj, p);
      ++seed;
      // Ours and the thresholding, on our marker.
      hwsim::MarkerLook look;
      look.id = 93;
      look.sizeM = kSizeM;
      auto optical = hwsim::renderOptical(cam, look, f);
      if (!optical) {
        std::cerr << optical.status().toString() << "\n";
        return 1;
      }
      const cv::Mat img = sensorImage(*optical, look.paperAlbedo, seed);
      estimation::EstimatorOptions opt;
      opt.expectedId = 93;
      const estimation::CameraModel cm{cam.fx, cam.fy, cam.cx, cam.cy, {}};
      const auto e = estimation::estimateFrame(img, &cm, kSizeM, opt);
      auto& ours = res[r]["ours"];
      if (e.status == "ok" && e.psf.interval95.valid) {
        const auto& iv = e.psf.interval95;
        ++cover.frames;
        cover.r += r >= iv.r[0] && r <= iv.r[1];
        cover.l += iv.l[0] <= 0.0;  // the truth: no motion
      }
      if (e.status == "ok" && e.pose && e.pose->covValid) {
        // rvec as the estimate writes it may be the other form of the same rotation
        // (angle - 2 pi about the same axis): the truth in the form nearest the estimate.
        cv::Vec3d truthR(f.rvec[0], f.rvec[1], f.rvec[2]);
        const double angle = cv::norm(truthR);
        if (angle > 0) {
          const cv::Vec3d other = truthR * ((angle - 2 * CV_PI) / angle);
          if (cv::norm(other - e.pose->rvec) < cv::norm(truthR - e.pose->rvec)) truthR = other;
        }
        for (int i = 0; i < 3; ++i) {
          const double st = 1.96 * std::sqrt(e.pose->cov(i + 3, i + 3)), sr = 1.96 * std::sqrt(e.pose->cov(i, i));
          cover.tvec += std::abs(e.pose->tvec[i] - f.tvec[i]) <= st;
          cover.rvec += std::abs(e.pose->rvec[i] - truthR[i]) <= sr;
          cover.poseComponents += 1;
        }
      }
      if (e.status == "ok" && e.pose) {
        ours.add(e.corners, truth);
        ours.distErrPct.push_back(100 * (cv::norm(e.pose->tvec) - kDistanceM) / kDistanceM);
      } else {
        ours.add(std::nullopt, truth);
      }
      // Levels for the mid-level threshold: the ink and the paper (2nd and 98th percentiles).
      cv::Mat flat = img.reshape(1, 1).clone();
      cv::sort(flat, flat, cv::SORT_ASCENDING);
      const double ink = flat.at<uint8_t>(static_cast<int>(0.02 * flat.cols));
      const double paper = flat.at<uint8_t>(static_cast<int>(0.98 * flat.cols));
      for (auto [name, level] : {std::pair<std::string, double>{"threshold mid-level", 0.5 * (ink + paper)},
                                 std::pair<std::string, double>{"threshold 100 (ARToolKit default)", 100.0}}) {
        auto q = thresholdCorners(img, level);
        auto& a = res[r][name];
        a.add(q, truth);
        if (q) a.distErrPct.push_back(100 * (distanceFromCorners(*q, obj, truth) - kDistanceM) / kDistanceM);
      }
      // Peers on their own markers.
      auto ao = hwsim::renderGridMarkerOptical(cam, *arucoMarker, f);
      auto to = hwsim::renderGridMarkerOptical(cam, *tagMarker, f);
      if (!ao || !to) {
        std::cerr << "peer render failed\n";
        return 1;
      }
      const cv::Mat aimg = sensorImage(*ao, 0.85, seed), timg = sensorImage(*to, 0.85, seed);
      res[r]["ArUco SUBPIX"].add(arucoCorners(aimg, subpix), truth, arucoShift);
      res[r]["ArUco CONTOUR"].add(arucoCorners(aimg, contour), truth, arucoShift);
      res[r]["AprilTag 3"].add(tagCorners(timg), truth, tagShift);
    }
    std::cerr << "r = " << r << " done\n";
  }
  apriltag_detector_destroy(td);
  tag36h11_destroy(tf);

  std::cout << "### Coverage of our 95 % intervals over the " << cover.frames
            << " frames (3 poses x 7 r; goal 90 to 98 %)\n\n"
            << "r " << fmt(100.0 * cover.r / std::max(1, cover.frames), 1) << " %, l (truth 0) "
            << fmt(100.0 * cover.l / std::max(1, cover.frames), 1) << " %, rvec components "
            << fmt(100.0 * cover.rvec / std::max(1, cover.poseComponents), 1) << " %, tvec components "
            << fmt(100.0 * cover.tvec / std::max(1, cover.poseComponents), 1) << " % (of " << cover.poseComponents
            << ")\n\n";
  std::cout << "### Fig. 5: distance error (%) to the marker at 0.9 m (mean of 3 poses; goal |err| <= 0.1 %)\n\n"
               "| r (px) | ours (exact) | threshold mid-level | threshold 100 (ARToolKit default) |\n|---|---|---|---|\n";
  auto meanOf = [](const std::vector<double>& v) {
    if (v.empty()) return std::string("not found");
    double s = 0, worst = 0;
    for (double x : v) s += x, worst = std::max(worst, std::abs(x));
    return fmt(s / v.size()) + " (max abs " + fmt(worst) + ")";
  };
  for (double r : radii)
    std::cout << "| " << fmt(r, 0) << " | " << meanOf(res[r]["ours"].distErrPct) << " | "
              << meanOf(res[r]["threshold mid-level"].distErrPct) << " | "
              << meanOf(res[r]["threshold 100 (ARToolKit default)"].distErrPct) << " |\n";
  std::cout << "\n### Corner RMSE (px) against defocus r, each detector on its own marker (3 poses x 4 corners)\n\n"
               "| r (px) | ours (exact) | threshold mid-level | threshold 100 | ArUco SUBPIX | ArUco CONTOUR | AprilTag 3 |\n"
               "|---|---|---|---|---|---|---|\n";
  for (double r : radii) {
    auto& m = res[r];
    std::cout << "| " << fmt(r, 0) << " | " << m["ours"].rmse() << " | " << m["threshold mid-level"].rmse() << " | "
              << m["threshold 100 (ARToolKit default)"].rmse() << " | " << m["ArUco SUBPIX"].rmse() << " | "
              << m["ArUco CONTOUR"].rmse() << " | " << m["AprilTag 3"].rmse() << " |\n";
  }
  return 0;
}

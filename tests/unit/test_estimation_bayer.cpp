// Estimation on the raw Bayer mosaic (estimation/colour/bayer_estimate.h) on
// hw_sim colour frames (brute force; fixed seeds): the green channel's blur
// and pose against the same scene rendered monochrome, R's and B's defocus,
// the lateral magnification, the focus side; and the four patterns.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include "estimation/colour/bayer_estimate.h"
#include "estimation/estimator.h"
#include "hw_sim/scene.h"
#include "hw_sim/simulate.h"
#include "marker/marker_spec.h"

namespace blurmatch::estimation::colour {
namespace {

constexpr double kSizeM = 0.10;
constexpr double kDR = 0.6, kDB = -0.4;      // axial_px
constexpr double kMR = 4e-4, kMB = -3e-4;    // lateral

struct Shot {
  double r, l, theta;
  int sign;
  const char* rvec;
  const char* tvec;
};

// The shipped colour scene's look (config/scenes/colour.yaml): a warm light,
// the white balance that undoes it, both chromatic aberrations. `mono`: the
// same scene through a monochrome camera whose pixels get the green
// channel's signal (6000 e- of paper in the brightest channel, R, under the
// light's 1.15: 6000 / 1.15 in green).
std::string sceneYaml(const std::string& format, int w, int h, const std::vector<Shot>& shots, bool mono,
                      unsigned seed) {
  std::ostringstream y;
  y.precision(10);
  y << "name: bayer\nseed: " << seed << "\n";
  y << "camera: {width: " << w << ", height: " << h << ", fx: 1250.0, fy: 1250.0, cx: " << (w - 1) / 2.0
    << ", cy: " << (h - 1) / 2.0 << ", distortion: [0, 0, 0, 0, 0], pixel_format: " << (mono ? "Mono8" : format)
    << "}\n";
  y << "marker: {size_m: 0.10, id: 7, ink_albedo: 0.05, paper_albedo: 0.85, background_albedo: 0.30}\n";
  if (mono)
    y << "illumination: {paper_electrons: " << 6000.0 / 1.15 << ", reference_exposure_us: 8000}\n";
  else
    y << "illumination: {paper_electrons: 6000, reference_exposure_us: 8000, colour: [1.15, 1.0, 0.7]}\n";
  y << "noise: {enabled: true, full_well_e: 10000, read_noise_e: 5.0}\n";
  if (!mono)
    y << "effects:\n  chromatic_aberration: {axial_px: [" << kDR << ", " << kDB << "], lateral: [" << kMR << ", " << kMB
      << "]}\n  white_balance: {gains: [0.87, 1.43]}\n";
  y << "frames:\n";
  for (const auto& s : shots) {
    y << "  - {r_px: " << s.r << ", l_px: " << s.l << ", theta_rad: " << s.theta << ", rvec: " << s.rvec
      << ", tvec: " << s.tvec << ", exposure_us: 8000";
    if (!mono) y << ", defocus_sign: " << s.sign;
    y << "}\n";
  }
  return y.str();
}

struct Truth {
  double r, l, theta, distance;
  double rR, rB;
  int sign;
};

struct Result {
  std::vector<ColourFrameEstimate> colour;
  std::vector<FrameEstimate> mono;
  std::vector<Truth> truth;
};

Result run(const std::string& format, int w, int h, const std::vector<Shot>& shots, unsigned seed) {
  Result out;
  for (bool mono : {false, true}) {
    auto scene = hwsim::parseScene(sceneYaml(format, w, h, shots, mono, seed), "test");
    EXPECT_TRUE(scene.hasValue()) << scene.status().toString();
    if (!scene) return out;
    const CameraModel cam{1250.0, 1250.0, (w - 1) / 2.0, (h - 1) / 2.0, {}};
    for (size_t i = 0; i < scene->frames.size(); ++i) {
      const auto& f = scene->frames[i];
      auto img = hwsim::renderFrameImage(*scene, f, true);
      EXPECT_TRUE(img.hasValue()) << img.status().toString();
      if (!img) return out;
      EstimatorOptions opt;
      opt.expectedId = 7;
      opt.saturationLevel = 255;
      if (mono) {
        out.mono.push_back(estimateFrame(*img, &cam, kSizeM, opt));
      } else {
        ColourOptions c;
        c.pattern = pixelFormatBayerPattern(*pixelFormatFromName(format));
        c.axialPx = {{kDR, kDB}};
        out.colour.push_back(estimateBayerFrame(*img, &cam, kSizeM, opt, c));
        Truth t;
        t.r = f.rPx, t.l = f.lPx, t.theta = f.thetaRad, t.sign = f.defocusSign;
        t.distance = std::hypot(f.tvec[0], f.tvec[1], f.tvec[2]);
        t.rR = std::abs(f.defocusSign * f.rPx + kDR);
        t.rB = std::abs(f.defocusSign * f.rPx + kDB);
        out.truth.push_back(t);
      }
    }
  }
  return out;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

double distanceOf(const FrameEstimate& e) {
  return e.pose ? std::hypot(e.pose->tvec[0], e.pose->tvec[1], e.pose->tvec[2]) : NAN;
}

// Prints the frame table; returns the worst figures.
struct Figures {
  double medErrR = 0, medErrL = 0, monoErrR = 0, monoErrL = 0;
  // R's and B's r where the channel's true radius is at least 0.5 px; below
  // it (the edge widths grow with r squared: r is hardly told from 0) each
  // is checked against its interval: how far truth lies outside it.
  double worstRR = 0, worstRB = 0, worstOutsideSmall = 0, worstSmall = 0;
  double worstMR = 0, worstMB = 0, worstDist = 0, monoWorstDist = 0;
  int focusWrong = 0, focusUnknownWhereTold = 0, focusTold = 0;
  int lateralUnmeasured = 0;  // channels whose m was not measured (a side along the grid, a sharp edge)
};

Figures check(const Result& res, const char* what) {
  Figures f;
  std::vector<double> er, el, mr, ml;
  for (size_t i = 0; i < res.truth.size(); ++i) {
    const auto& t = res.truth[i];
    const auto& c = res.colour[i];
    const auto& m = res.mono[i];
    EXPECT_EQ(c.green.status, "ok") << what << " frame " << i << ": " << c.green.message;
    EXPECT_EQ(m.status, "ok") << what << " mono frame " << i << ": " << m.message;
    if (c.green.status != "ok" || m.status != "ok" || !c.colour) continue;
    const auto& col = *c.colour;
    er.push_back(std::abs(c.green.psf.rPx - t.r));
    el.push_back(std::abs(c.green.psf.lPx - t.l));
    mr.push_back(std::abs(m.psf.rPx - t.r));
    ml.push_back(std::abs(m.psf.lPx - t.l));
    for (const auto& [ch, truth, worst] : {std::tuple{&col.red, t.rR, &f.worstRR}, std::tuple{&col.blue, t.rB, &f.worstRB}}) {
      EXPECT_EQ(ch->status, "ok") << what << " frame " << i << ": " << ch->message;
      if (truth >= 0.5) {
        *worst = std::max(*worst, std::abs(ch->rPx - truth));
      } else {
        f.worstSmall = std::max(f.worstSmall, std::abs(ch->rPx - truth));
        const double outside = std::max({0.0, ch->rInterval95[0] - truth, truth - ch->rInterval95[1]});
        f.worstOutsideSmall = std::max(f.worstOutsideSmall, ch->rIntervalValid ? outside : 1e9);
      }
    }
    // (an unmeasured m, NaN, is counted, never compared)
    for (const auto* ch : {&col.red, &col.blue})
      if (!std::isfinite(ch->lateral)) ++f.lateralUnmeasured;
    if (std::isfinite(col.red.lateral)) f.worstMR = std::max(f.worstMR, std::abs(col.red.lateral - kMR));
    if (std::isfinite(col.blue.lateral)) f.worstMB = std::max(f.worstMB, std::abs(col.blue.lateral - kMB));
    f.worstDist = std::max(f.worstDist, std::abs(distanceOf(c.green) - t.distance) / t.distance);
    f.monoWorstDist = std::max(f.monoWorstDist, std::abs(distanceOf(m) - t.distance) / t.distance);
    const bool told = std::abs(kDR - kDB) >= 0.5 && t.r >= 0.5;
    if (told) ++f.focusTold;
    if (col.defocusSign != 0 && col.defocusSign != t.sign) ++f.focusWrong;
    if (told && col.defocusSign == 0) ++f.focusUnknownWhereTold;
    std::printf("%s %zu: r %.3f (%.3f) mono %.3f | l %.3f (%.3f) mono %.3f | rR %.3f (%.3f) [%.3f %.3f] rB %.3f (%.3f) "
                "[%.3f %.3f] | mR %.6f +- %.6f mB %.6f +- %.6f | dist %.4f%% mono %.4f%% | side %d (%d) %s\n",
                what, i, c.green.psf.rPx, t.r, m.psf.rPx, c.green.psf.lPx, t.l, m.psf.lPx, col.red.rPx, t.rR,
                col.red.rInterval95[0], col.red.rInterval95[1], col.blue.rPx, t.rB, col.blue.rInterval95[0],
                col.blue.rInterval95[1], col.red.lateral, col.red.lateralSd, col.blue.lateral, col.blue.lateralSd,
                100 * (distanceOf(c.green) - t.distance) / t.distance, 100 * (distanceOf(m) - t.distance) / t.distance,
                col.defocusSign, t.sign, col.focusReason.c_str());
  }
  if (!er.empty()) {
    f.medErrR = median(er), f.medErrL = median(el), f.monoErrR = median(mr), f.monoErrL = median(ml);
  }
  std::printf("%s: median |r err| %.4f (mono %.4f), |l err| %.4f (mono %.4f); worst rR %.4f rB %.4f (radii >= 0.5 px; "
              "below: worst error %.4f, truth outside the interval by %.4f), mR %.2e mB %.2e, "
              "distance %.4f%% (mono %.4f%%); focus wrong %d, unknown where told %d of %d; m unmeasured %d\n",
              what, f.medErrR, f.monoErrR, f.medErrL, f.monoErrL, f.worstRR, f.worstRB, f.worstSmall,
              f.worstOutsideSmall, f.worstMR, f.worstMB,
              100 * f.worstDist, 100 * f.monoWorstDist, f.focusWrong, f.focusUnknownWhereTold, f.focusTold,
              f.lateralUnmeasured);
  return f;
}

// The 1024 x 768 BayerRG8 camera of the seed's experiments, twelve frames on
// both sides of the green plane of best focus, with and without motion, the
// marker off the centre (the lateral magnification's lever), against the same
// frames through a monochrome camera.
TEST(EstimateBayer, BayerRG8At1024x768AgainstTheMonochromeTwin) {
  const std::vector<Shot> shots = {
      {1.0, 0.0, 0.0, 1, "[3.1416, 0, 0.2]", "[0.05, 0.02, 0.60]"},
      {1.0, 0.0, 0.0, -1, "[3.0, -0.2, 0.0]", "[-0.04, 0.03, 0.62]"},
      {2.0, 1.5, 0.3927, 1, "[3.0, -0.25, 0.1]", "[0.06, -0.03, 0.60]"},
      {2.0, 1.5, 1.2, -1, "[3.1, 0.2, 0.5]", "[-0.06, -0.03, 0.64]"},
      {0.5, 3.0, 2.3562, 1, "[2.9, 0.1, 0.0]", "[0.10, 0.06, 0.66]"},
      {1.5, 0.8, 0.7, -1, "[3.2, 0.15, -0.3]", "[-0.08, 0.05, 0.58]"},
      {3.0, 0.0, 0.0, 1, "[3.1416, 0.1, 1.0]", "[0.02, -0.07, 0.63]"},
      {0.7, 1.0, 2.0, -1, "[3.05, -0.1, 0.4]", "[0.09, -0.05, 0.61]"},
      {2.5, 2.0, 0.1, -1, "[3.1416, -0.15, -0.6]", "[-0.10, -0.06, 0.65]"},
      {1.2, 0.5, 2.8, 1, "[2.95, 0.2, 0.2]", "[0.0, 0.07, 0.59]"},
      {0.8, 2.0, 1.6, 1, "[3.25, 0.0, 0.8]", "[-0.07, 0.0, 0.62]"},
      {1.8, 1.0, 0.9, -1, "[3.1416, 0.25, -1.0]", "[0.08, 0.04, 0.60]"},
  };
  const Result res = run("BayerRG8", 1024, 768, shots, 20261224);
  ASSERT_EQ(res.colour.size(), shots.size());
  ASSERT_EQ(res.mono.size(), shots.size());
  const Figures f = check(res, "BayerRG8 1024x768");
  EXPECT_LE(f.medErrR, 1.5 * f.monoErrR);
  EXPECT_LE(f.medErrL, 1.5 * f.monoErrL);
  EXPECT_LE(f.worstRR, 0.05);
  EXPECT_LE(f.worstRB, 0.05);
  EXPECT_LE(f.worstOutsideSmall, 0.0);
  EXPECT_LE(f.worstMR, 1e-4);
  EXPECT_LE(f.worstMB, 1e-4);
  EXPECT_EQ(f.lateralUnmeasured, 0);
  EXPECT_LE(f.worstDist, 2e-4);
  EXPECT_EQ(f.focusWrong, 0);
  EXPECT_EQ(f.focusUnknownWhereTold, 0);
}

// Each of the four patterns on a smaller camera: the same two frames (one on
// each side of the focus), every channel from its own sites.
TEST(EstimateBayer, EveryPatternFromItsOwnSites) {
  const std::vector<Shot> shots = {
      {1.5, 1.0, 0.6, 1, "[3.1416, 0.15, 0.3]", "[0.03, 0.02, 0.60]"},
      {2.0, 0.0, 0.0, -1, "[3.0, -0.1, -0.4]", "[-0.03, -0.02, 0.62]"},
  };
  unsigned seed = 41;
  for (const char* format : {"BayerRG8", "BayerGR8", "BayerGB8", "BayerBG8"}) {
    const Result res = run(format, 560, 480, shots, seed++);
    ASSERT_EQ(res.colour.size(), shots.size()) << format;
    const Figures f = check(res, format);
    EXPECT_LE(f.worstRR, 0.05) << format;
    EXPECT_LE(f.worstRB, 0.05) << format;
    EXPECT_LE(f.worstMR, 1e-4) << format;
    EXPECT_LE(f.worstMB, 1e-4) << format;
    EXPECT_EQ(f.lateralUnmeasured, 0) << format;
    EXPECT_LE(f.worstDist, 2e-4) << format;
    EXPECT_EQ(f.focusWrong, 0) << format;
    EXPECT_EQ(f.focusUnknownWhereTold, 0) << format;
    for (size_t i = 0; i < shots.size(); ++i) {
      EXPECT_LT(std::abs(res.colour[i].green.psf.rPx - shots[i].r), 0.05) << format << " frame " << i;
      // l near 0 is biased up by its bound, in colour as in mono: on the still
      // frame (r 2 px, l 0) green's l came out 0.224, 0.193, 0.098, 0.368 px
      // (RG, GR, GB, BG) and the monochrome twin's 0.011, 0.370, 0.267, 0.291;
      // BG's interval there, [0.242, 0.463], misses 0.
      const auto& psf = res.colour[i].green.psf;
      EXPECT_LT(std::abs(psf.lPx - shots[i].l), shots[i].l > 0 ? 0.1 : 0.4) << format << " frame " << i;
    }
  }
}

// The sites of each pattern's channels, and the green image detection sees.
TEST(EstimateBayer, LatticesAndTheGreenForDetection) {
  for (auto p : {BayerPattern::kRG, BayerPattern::kGR, BayerPattern::kGB, BayerPattern::kBG}) {
    int count[3] = {0, 0, 0};
    for (int c = 0; c < 3; ++c)
      for (int y = 0; y < 2; ++y)
        for (int x = 0; x < 2; ++x) count[c] += channelLattice(p, c).at(x + 6, y + 10) ? 1 : 0;
    EXPECT_EQ(count[0], 1);
    EXPECT_EQ(count[1], 2);
    EXPECT_EQ(count[2], 1);
    EXPECT_FALSE(channelLattice(p, 1).all());
  }
  EXPECT_EQ(bayerChannelAt(BayerPattern::kRG, 0, 0), 0);
  EXPECT_EQ(bayerChannelAt(BayerPattern::kGR, 1, 0), 0);
  EXPECT_EQ(bayerChannelAt(BayerPattern::kGB, 0, 1), 0);
  EXPECT_EQ(bayerChannelAt(BayerPattern::kBG, 1, 1), 0);
  // G sites kept; an R or B site the mean of its four G neighbours.
  cv::Mat m(4, 4, CV_8UC1);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 4; ++x) m.at<uint8_t>(y, x) = static_cast<uint8_t>(10 * y + x);
  const cv::Mat g = greenForDetection(m, BayerPattern::kRG);
  EXPECT_EQ(g.at<uint8_t>(0, 1), m.at<uint8_t>(0, 1));
  EXPECT_EQ(g.at<uint8_t>(1, 1), (m.at<uint8_t>(0, 1) + m.at<uint8_t>(2, 1) + m.at<uint8_t>(1, 0) + m.at<uint8_t>(1, 2) + 2) / 4);
}

}  // namespace
}  // namespace blurmatch::estimation::colour

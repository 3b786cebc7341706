// hw_sim in colour (docs/hw_sim.md, "Colour cameras"): a neutral colour scene's
// mosaic is the monochrome frame in every channel; the Bayer sampling puts each
// channel where the pattern's name says; chromatic_aberration's lateral part
// magnifies R about the principal point and its axial part gives R and B their
// own defocus (s r_px + d_c); white_balance multiplies R and B; truth gets the
// focus side. Small frames, a few renders each.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "hw_sim/scene.h"
#include "hw_sim/simulate.h"

namespace blurmatch::hwsim {
namespace {

// The same scene as a monochrome or a colour camera: `camera` is the camera's
// extra keys, `marker` the marker's, `frame` the frame's.
std::string sceneYaml(const std::string& camera, const std::string& marker = "", const std::string& frame = "",
                      const std::string& effects = "", bool noise = false) {
  return "name: c\nseed: 9\ncamera: {width: 160, height: 120, fx: 200" + camera + "}\n" +
         "marker: {size_m: 0.1, id: 3" + marker + "}\n" + "noise: {enabled: " + (noise ? "true" : "false") + "}\n" +
         (effects.empty() ? "" : "effects: {" + effects + "}\n") +
         "frames:\n  - {r_px: 1.0, l_px: 0.5, theta_rad: 0.3, rvec: [2.8, 0.3, 0.2], tvec: [0.004, 0.003, 0.6]" +
         frame + "}\n";
}

Scene parsed(const std::string& yaml) {
  auto s = parseScene(yaml, "t.yaml");
  EXPECT_TRUE(s.hasValue()) << s.status().toString();
  return s.hasValue() ? *s : Scene{};
}

cv::Mat render(const Scene& s, bool noise = false) {
  auto img = renderFrameImage(s, s.frames.at(0), noise);
  EXPECT_TRUE(img.hasValue()) << img.status().toString();
  return img.hasValue() ? *img : cv::Mat();
}

int differing(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) return -1;
  return cv::countNonZero(a != b);
}

// The channel at (x, y) as the pattern's name spells it, row by row, written
// out here (not the renderer's table): 'R', 'G' or 'B'.
char named(const std::string& pattern, int x, int y) {
  const std::string rows = pattern == "RG" ? "RGGB" : pattern == "GR" ? "GRBG" : pattern == "GB" ? "GBRG" : "BGGR";
  return rows[static_cast<size_t>((y & 1) * 2 + (x & 1))];
}

const std::vector<std::string> kPatterns = {"RG", "GR", "GB", "BG"};

TEST(HwSimColour, NeutralMosaicIsTheMonochromeFrameInEveryChannel) {
  // Noise on: the same seed draws the same noise for each pixel's own (equal) signal.
  for (const std::string bits : {"8", "16"}) {
    const cv::Mat mono = render(parsed(sceneYaml(", bit_depth: " + bits, "", "", "", true)), true);
    ASSERT_FALSE(mono.empty());
    for (const auto& p : kPatterns) {
      const Scene colour = parsed(sceneYaml(", pixel_format: Bayer" + p + bits, "", "", "", true));
      ASSERT_TRUE(colour.colour());
      EXPECT_EQ(colour.sensor.bitDepth, std::stoi(bits));
      EXPECT_EQ(differing(render(colour, true), mono), 0) << "Bayer" << p << bits;
    }
  }
  // RGB8: each channel the monochrome frame (the mean signal; G's noise is the frame's seed too).
  const cv::Mat mono = render(parsed(sceneYaml("")));
  const cv::Mat rgb = render(parsed(sceneYaml(", pixel_format: RGB8")));
  ASSERT_EQ(rgb.type(), CV_8UC3);
  std::vector<cv::Mat> bgr;
  cv::split(rgb, bgr);
  for (const auto& c : bgr) EXPECT_EQ(differing(c, mono), 0);
  const cv::Mat monoNoisy = render(parsed(sceneYaml("", "", "", "", true)), true);
  cv::split(render(parsed(sceneYaml(", pixel_format: RGB8", "", "", "", true)), true), bgr);
  EXPECT_EQ(differing(bgr[1], monoNoisy), 0);
  EXPECT_GT(differing(bgr[0], monoNoisy), 0);  // R and B have noise of their own
}

TEST(HwSimColour, BayerSamplingPutsEachChannelWhereThePatternSays) {
  // A red paper and background (G and B nearly black): bright pixels are R sites.
  const std::string red = ", ink_albedo: 0.02, paper_albedo: [0.9, 0.02, 0.02], background_albedo: [0.9, 0.02, 0.02]";
  const cv::Mat mono = render(parsed(sceneYaml("", ", ink_albedo: 0.02, background_albedo: 0.9")));
  ASSERT_FALSE(mono.empty());
  for (const auto& p : kPatterns) {
    const cv::Mat mosaic = render(parsed(sceneYaml(", pixel_format: Bayer" + p + "8", red)));
    ASSERT_EQ(mosaic.type(), CV_8UC1);
    int bright = 0, dark = 0, wrong = 0;
    for (int y = 0; y < mosaic.rows; ++y)
      for (int x = 0; x < mosaic.cols; ++x) {
        if (mono.at<uint8_t>(y, x) < 140) continue;  // only where the neutral frame is paper
        const int v = mosaic.at<uint8_t>(y, x);
        const bool isRed = named(p, x, y) == 'R';
        if (isRed && v > 100) ++bright;
        else if (!isRed && v < 10) ++dark;
        else ++wrong;
      }
    EXPECT_EQ(wrong, 0) << "Bayer" << p;
    EXPECT_GT(bright, 2000) << "Bayer" << p;
    EXPECT_GT(dark, 3 * bright - 100) << "Bayer" << p;  // G twice, B once per block
  }
}

// The centroid of the marker's darkness (paper level minus the image) in x and y.
cv::Point2d darknessCentroid(const cv::Mat& optical, double paper) {
  double sw = 0, sx = 0, sy = 0;
  for (int y = 0; y < optical.rows; ++y)
    for (int x = 0; x < optical.cols; ++x) {
      const double w = paper - optical.at<double>(y, x);
      sw += w, sx += w * x, sy += w * y;
    }
  return {sx / sw, sy / sw};
}

TEST(HwSimColour, LateralAberrationMagnifiesRAboutThePrincipalPoint) {
  // The marker off-centre (its centre about 30 px right of and 17 px below the
  // principal point), in focus, background as bright as the paper.
  std::string yaml = sceneYaml(", pixel_format: BayerRG16", ", background_albedo: 0.85", "",
                               "chromatic_aberration: {axial_px: [0, 0], lateral: [0.01, -0.006]}");
  yaml.replace(yaml.find("r_px: 1.0, l_px: 0.5"), 20, "r_px: 0.0, l_px: 0.0");
  yaml.replace(yaml.find("tvec: [0.004, 0.003, 0.6]"), 25, "tvec: [0.09, 0.05, 0.6]");
  const Scene s = parsed(yaml);
  ASSERT_FALSE(s.frames.empty());
  auto g = renderChannelOptical(s, s.frames[0], 1);
  auto r = renderChannelOptical(s, s.frames[0], 0);
  auto b = renderChannelOptical(s, s.frames[0], 2);
  ASSERT_TRUE(g && r && b);
  const cv::Point2d p0(s.camera.cx, s.camera.cy);
  const cv::Point2d cg = darknessCentroid(*g, 0.85), cr = darknessCentroid(*r, 0.85), cb = darknessCentroid(*b, 0.85);
  ASSERT_GT(cg.x - p0.x, 25.0);
  // R outward by 1 %, B inward by 0.6 %: p0 + (1 + m) (p - p0).
  EXPECT_NEAR(cr.x, p0.x + 1.01 * (cg.x - p0.x), 0.01);
  EXPECT_NEAR(cr.y, p0.y + 1.01 * (cg.y - p0.y), 0.01);
  EXPECT_NEAR(cb.x, p0.x + 0.994 * (cg.x - p0.x), 0.01);
  EXPECT_NEAR(cb.y, p0.y + 0.994 * (cg.y - p0.y), 0.01);
  EXPECT_GT(cr.x - cg.x, 0.25);  // the shift is real: 1 % of about 30 px

  // R's edge moved outward: the marker's right edge where it crosses the row
  // through its centroid lies where G's edge point magnified about p0 does
  // (G's edge at the row that maps to this one, between two rows: interpolated).
  auto rightEdge = [&](const cv::Mat& optical, int y) {
    // The sub-pixel x where the marker's right edge crosses half the paper
    // level along row y (the edge blurred smooth, so the interpolation between
    // pixels carries no sampling-phase bias to speak of).
    const double half = 0.5 * (0.85 + s.marker.inkAlbedo);
    for (int x = optical.cols - 2; x > 0; --x) {
      const double a = optical.at<double>(y, x), bb = optical.at<double>(y, x + 1);
      if (a < half && bb >= half) return x + (half - a) / (bb - a);
    }
    return -1.0;
  };
  std::string blurredYaml = yaml;
  blurredYaml.replace(blurredYaml.find("r_px: 0.0"), 9, "r_px: 1.5");
  const Scene blurred = parsed(blurredYaml);
  ASSERT_FALSE(blurred.frames.empty());
  g = renderChannelOptical(blurred, blurred.frames[0], 1);
  r = renderChannelOptical(blurred, blurred.frames[0], 0);
  ASSERT_TRUE(g && r);
  const int row = static_cast<int>(std::lround(cg.y));
  const double er = rightEdge(*r, row);
  const double gRow = p0.y + (row - p0.y) / 1.01;
  const int g0 = static_cast<int>(std::floor(gRow));
  const double e0 = rightEdge(*g, g0), e1 = rightEdge(*g, g0 + 1);
  ASSERT_GT(e0, 0);
  ASSERT_GT(e1, 0);
  const double eg = e0 + (gRow - g0) * (e1 - e0);
  EXPECT_NEAR(er, p0.x + 1.01 * (eg - p0.x), 0.03);
  EXPECT_GT(er, rightEdge(*g, row) + 0.2);
}

TEST(HwSimColour, AxialAberrationGivesRAndBTheirOwnDefocus) {
  // d_R = +1, d_B = -0.5 with r_px 1: beyond focus (s = +1) R's disk has radius
  // 2 and B's 0.5; in front (s = -1) R's 0 and B's 1.5.
  const std::string ca = "chromatic_aberration: {axial_px: [1.0, -0.5], lateral: [0, 0]}";
  for (int sign : {1, -1}) {
    const Scene s = parsed(sceneYaml(", pixel_format: BayerGB8", "", ", defocus_sign: " + std::to_string(sign), ca));
    ASSERT_FALSE(s.frames.empty());
    EXPECT_EQ(s.frames[0].defocusSign, sign);
    const double want[3] = {std::abs(sign * 1.0 + 1.0), 1.0, std::abs(sign * 1.0 - 0.5)};
    for (int c = 0; c < 3; ++c) {
      auto channel = renderChannelOptical(s, s.frames[0], c);
      ASSERT_TRUE(channel.hasValue()) << channel.status().toString();
      // The monochrome frame with that radius: the same optical image.
      Scene mono = parsed(sceneYaml(""));
      FrameSpec f = mono.frames[0];
      f.rPx = want[c];
      auto expect = renderFrameOptical(mono, f);
      ASSERT_TRUE(expect.hasValue());
      EXPECT_LT(cv::norm(*channel, *expect, cv::NORM_INF), 1e-12) << "sign " << sign << " channel " << c;
    }
    // And it shows: R's edges wider than G's beyond focus (the image's total variation falls with blur).
    auto r = renderChannelOptical(s, s.frames[0], 0);
    auto g = renderChannelOptical(s, s.frames[0], 1);
    ASSERT_TRUE(r && g);
    auto variation = [&](const cv::Mat& m) {
      return cv::norm(m.colRange(1, m.cols) - m.colRange(0, m.cols - 1), cv::NORM_L2SQR);
    };
    if (sign == 1) EXPECT_LT(variation(*r), 0.8 * variation(*g));
    if (sign == -1) EXPECT_GT(variation(*r), variation(*g));  // R in focus
  }
}

TEST(HwSimColour, WhiteBalanceMultipliesRAndB) {
  const Scene plain = parsed(sceneYaml(", pixel_format: BayerBG16"));
  const Scene balanced = parsed(sceneYaml(", pixel_format: BayerBG16", "", "", "white_balance: {gains: [1.5, 0.8]}"));
  const cv::Mat a = render(plain), b = render(balanced);
  ASSERT_EQ(a.type(), CV_16UC1);
  int checked[3] = {0, 0, 0};
  for (int y = 0; y < a.rows; ++y)
    for (int x = 0; x < a.cols; ++x) {
      const double va = a.at<uint16_t>(y, x), vb = b.at<uint16_t>(y, x);
      const char c = named("BG", x, y);
      const double gain = c == 'R' ? 1.5 : c == 'B' ? 0.8 : 1.0;
      // Rounded once each: within one DN of the gain times the plain value (+- its rounding).
      ASSERT_NEAR(vb, gain * va, 0.5 + 0.5 * gain) << c << " at " << x << "," << y;
      ++checked[c == 'R' ? 0 : c == 'G' ? 1 : 2];
    }
  EXPECT_EQ(checked[0], a.total() / 4);
  EXPECT_EQ(checked[2], a.total() / 4);
}

TEST(HwSimColour, WhiteBalanceMultipliesTheNoiseToo) {
  // On the paper's R sites, noise on: the spread grows by the gain (variance by
  // its square, 2.25), as a gain applied after the noise does; a gain on the
  // light before the noise would give 1.5 (shot noise: variance = mean).
  const Scene plain = parsed(sceneYaml(", pixel_format: BayerRG16", "", "", "", true));
  const Scene balanced =
      parsed(sceneYaml(", pixel_format: BayerRG16", "", "", "white_balance: {gains: [1.5, 1.0]}", true));
  const cv::Mat mean = render(parsed(sceneYaml(", pixel_format: BayerRG16")));
  const cv::Mat a = render(plain, true), b = render(balanced, true);
  ASSERT_FALSE(mean.empty());
  double maxLevel = 0;
  cv::minMaxLoc(mean, nullptr, &maxLevel);
  std::vector<double> va, vb;
  for (int y = 0; y < mean.rows; y += 2)
    for (int x = 0; x < mean.cols; x += 2)  // R sites of BayerRG
      if (mean.at<uint16_t>(y, x) == maxLevel) {
        va.push_back(a.at<uint16_t>(y, x));
        vb.push_back(b.at<uint16_t>(y, x));
      }
  ASSERT_GT(va.size(), 150u);
  auto variance = [](const std::vector<double>& v) {
    double m = 0, q = 0;
    for (double x : v) m += x;
    m /= static_cast<double>(v.size());
    for (double x : v) q += (x - m) * (x - m);
    return q / static_cast<double>(v.size() - 1);
  };
  EXPECT_NEAR(variance(vb) / variance(va), 2.25, 0.05);
}

TEST(HwSimColour, EachChannelRenderedOnItsOwnIsCostedOnItsOwn) {
  // A neutral colour frame renders its optics once (the channels are equal):
  // the monochrome frame's cost; with chromatic aberration three renders.
  const Scene mono = parsed(sceneYaml(""));
  const Scene neutral = parsed(sceneYaml(", pixel_format: BayerRG8"));
  const Scene aberrated = parsed(sceneYaml(", pixel_format: BayerRG8", "", "",
                                           "chromatic_aberration: {axial_px: [0.5, -0.3], lateral: [0, 0]}"));
  auto m = estimateFrameCost(mono, mono.frames[0]);
  auto n = estimateFrameCost(neutral, neutral.frames[0]);
  auto a = estimateFrameCost(aberrated, aberrated.frames[0]);
  ASSERT_TRUE(m && n && a);
  EXPECT_DOUBLE_EQ(n->seconds, m->seconds);
  EXPECT_GT(a->seconds, 2.5 * m->seconds);
  EXPECT_LT(a->seconds, 3.5 * m->seconds);
}

TEST(HwSimColour, TruthHasTheFocusSideAndTheLensGivesIt) {
  const Scene s = parsed(sceneYaml(", pixel_format: BayerRG8", "", ", defocus_sign: -1"));
  ASSERT_FALSE(s.frames.empty());
  const auto t = truthRecordFor(s, s.frames[0]);
  ASSERT_TRUE(t.extra.contains("defocus_sign"));
  EXPECT_EQ(t.extra["defocus_sign"].get<int>(), -1);
  EXPECT_EQ(sessionInfoFor(s).camera.pixelFormat, "BayerRG8");
  // A monochrome session's truth has none (unchanged).
  const Scene mono = parsed(sceneYaml(""));
  EXPECT_FALSE(truthRecordFor(mono, mono.frames[0]).extra.contains("defocus_sign"));
  // From a trajectory's lens: beyond its focus distance +1, in front -1.
  for (double z : {0.7, 0.5}) {
    const std::string yaml =
        "camera: {width: 160, height: 120, fx: 200, pixel_format: RGB8}\nmarker: {size_m: 0.1}\nnoise: {enabled: false}\n"
        "trajectory: {kind: linear, frame_count: 1, exposure_us: 1000, tvec0: [0, 0, " +
        std::to_string(z) +
        "], rvec0: [3.14159, 0, 0], lens: {focal_length_mm: 8, f_number: 2, focus_distance_m: 0.6, pixel_pitch_um: 5}}\n";
    const Scene tr = parsed(yaml);
    ASSERT_EQ(tr.frames.size(), 1u);
    EXPECT_EQ(tr.frames[0].defocusSign, z > 0.6 ? 1 : -1) << z;
    EXPECT_GT(tr.frames[0].rPx, 0.0);
  }
}

TEST(HwSimColour, ColourKeysOnAMonochromeCameraAreRefusedByName) {
  auto colourPaper = parseScene(sceneYaml("", ", paper_albedo: [0.9, 0.5, 0.5]"), "t.yaml");
  ASSERT_FALSE(colourPaper.hasValue());
  EXPECT_NE(colourPaper.status().message().find("marker.paper_albedo"), std::string::npos)
      << colourPaper.status().message();
  auto ca = parseScene(sceneYaml("", "", "", "white_balance: {gains: [1.2, 1.1]}"), "t.yaml");
  ASSERT_FALSE(ca.hasValue());
  EXPECT_NE(ca.status().message().find("white_balance"), std::string::npos) << ca.status().message();
  auto bits = parseScene(sceneYaml(", pixel_format: BayerRG8, bit_depth: 12"), "t.yaml");
  ASSERT_FALSE(bits.hasValue());
  EXPECT_NE(bits.status().message().find("camera.bit_depth"), std::string::npos) << bits.status().message();
  auto unknown = parseScene(sceneYaml(", pixel_format: YUV422"), "t.yaml");
  ASSERT_FALSE(unknown.hasValue());
  EXPECT_NE(unknown.status().message().find("camera.pixel_format"), std::string::npos);
  auto gradient = parseScene(sceneYaml(", pixel_format: BayerRG8", "", "",
                                       "defocus_gradient: {focus_m: 0.3}, chromatic_aberration: {axial_px: [0.5, 0], "
                                       "lateral: [0, 0]}"),
                             "t.yaml");
  ASSERT_FALSE(gradient.hasValue());
  EXPECT_NE(gradient.status().message().find("chromatic_aberration.axial_px"), std::string::npos)
      << gradient.status().message();
}

}  // namespace
}  // namespace blurmatch::hwsim

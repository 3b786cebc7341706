// The estimator on hw_sim frames (brute-force renderer, fixed seeds): detection,
// PSF recovery for both families, blur-free corners, bad input.
#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include "estimation/estimator.h"
#include "hw_sim/renderer.h"
#include "hw_sim/sensor.h"
#include "marker/marker_spec.h"

namespace blurmatch::estimation {
namespace {

constexpr double kSizeM = 0.1;
constexpr double kPi = std::numbers::pi;

struct Shot {
  std::array<double, 3> rvec{kPi + 0.15, -0.2, 0.1};  // facing the camera, tilted
  std::array<double, 3> tvec{0.005, -0.003, 0.68};
  double r = 2, l = 0, theta = 0;
  int id = 93;
  uint64_t seed = 1;
  double paperElectrons = 6000;
  int width = 480, height = 400;
};

hwsim::PinholeCamera simCamera(const Shot& s) {
  hwsim::PinholeCamera cam;
  cam.width = s.width;
  cam.height = s.height;
  cam.fx = cam.fy = 1100;
  cam.cx = (s.width - 1) / 2.0;
  cam.cy = (s.height - 1) / 2.0;
  return cam;
}

CameraModel estCamera(const Shot& s) {
  const auto c = simCamera(s);
  return CameraModel{c.fx, c.fy, c.cx, c.cy, {}};
}

cv::Mat render(const Shot& s, const hwsim::SensorEffects& effects = {}) {
  hwsim::MarkerLook look;
  look.id = s.id;
  look.sizeM = kSizeM;
  hwsim::OpticalFrame frame;
  frame.rvec = s.rvec;
  frame.tvec = s.tvec;
  frame.psf.rPx = s.r;
  frame.psf.lPx = s.l;
  frame.psf.thetaRad = s.theta;
  auto optical = hwsim::renderOptical(simCamera(s), look, frame);
  EXPECT_TRUE(optical.hasValue()) << optical.status().toString();
  if (!optical) return {};
  hwsim::SensorModel sensor;
  const cv::Mat electrons = hwsim::meanElectrons(*optical, s.paperElectrons / look.paperAlbedo, {});
  return hwsim::readOut(electrons, sensor, effects, s.seed);
}

std::array<cv::Point2d, 4> truthCorners(const Shot& s) {
  std::vector<cv::Point3d> obj;
  for (const auto& c : marker::cornersUnit()) obj.emplace_back(c.x * kSizeM, c.y * kSizeM, 0);
  const auto cam = estCamera(s);
  const cv::Matx33d k(cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1);
  std::vector<cv::Point2d> img;
  cv::projectPoints(obj, cv::Vec3d(s.rvec[0], s.rvec[1], s.rvec[2]), cv::Vec3d(s.tvec[0], s.tvec[1], s.tvec[2]), k,
                    cv::noArray(), img);
  return {img[0], img[1], img[2], img[3]};
}

double thetaError(double a, double b) {
  double d = std::fmod(std::abs(a - b), kPi);
  return std::min(d, kPi - d);
}

TEST(EstimateFrames, DetectsIdAndCornerOrderOnSeveralPoses) {
  const std::vector<std::array<double, 3>> rvecs = {{kPi, 0, 0}, {kPi + 0.3, 0.2, 0.5}, {kPi - 0.2, -0.3, 2.0},
                                                    {0.1, kPi - 0.2, 0.0}};
  int id = 5;
  for (const auto& rv : rvecs) {
    Shot s;
    s.rvec = rv;
    s.id = id;
    s.r = 1.5;
    s.l = 1.0;
    s.theta = 0.7;
    const cv::Mat img = render(s);
    EstimatorOptions opt;
    opt.expectedId = id;
    const CameraModel cam = estCamera(s);
    const FrameEstimate e = estimateFrame(img, &cam, kSizeM, opt);
    ASSERT_EQ(e.status, "ok") << e.message;
    EXPECT_EQ(e.markerId, id);
    const auto truth = truthCorners(s);
    for (int i = 0; i < 4; ++i) EXPECT_LT(cv::norm(e.corners[i] - truth[i]), 0.2) << "corner " << i;
    ASSERT_TRUE(e.pose.has_value());
    EXPECT_NEAR(e.pose->tvec[2], s.tvec[2], 0.002);
    id = id * 7 % 256;
  }
}

TEST(EstimateFrames, ExactFamilyRecoversThePsfOnAGrid) {
  std::vector<double> errR, errL, errTheta;
  uint64_t seed = 10;
  for (double r : {1.0, 2.5})
    for (double l : {0.0, 1.5, 3.0})
      for (double theta : {0.3, 1.9}) {
        if (l == 0 && theta != 0.3) continue;
        Shot s;
        s.r = r;
        s.l = l;
        s.theta = theta;
        s.seed = seed++;
        const FrameEstimate e = estimateFrame(render(s), nullptr, 0, EstimatorOptions{});
        ASSERT_EQ(e.status, "ok") << e.message << " r=" << r << " l=" << l;
        errR.push_back(std::abs(e.psf.rPx - r));
        errL.push_back(std::abs(e.psf.lPx - l));
        if (l >= 1) errTheta.push_back(thetaError(e.psf.thetaRad, theta));
        EXPECT_LT(std::abs(e.psf.rPx - r), 0.15) << "r=" << r << " l=" << l << " theta=" << theta;
        EXPECT_LT(std::abs(e.psf.lPx - l), 0.3) << "r=" << r << " l=" << l << " theta=" << theta;
        EXPECT_TRUE(e.psf.covValid || l == 0);
      }
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  std::cout << "median |err| r " << median(errR) << " l " << median(errL) << " theta " << median(errTheta) << "\n";
  EXPECT_LT(median(errR), 0.05);
  EXPECT_LT(median(errL), 0.05);
  EXPECT_LT(median(errTheta), 0.03);
}

// The disk's edge is curved: motion along its tangent also moves it along its
// normal (by k x^2 / 2), which a straight edge's motion box leaves out and r
// took up. Small r, long motion: the case where it showed (Fig. 6, r 0.02 px
// too large at l = 4.5 px, its interval holding the truth in 69 % of frames).
TEST(EstimateFrames, MotionAlongTheCurvedEdgeDoesNotWidenTheDefocus) {
  double sum = 0;
  int n = 0, inside = 0;
  uint64_t seed = 40;
  for (double theta : {0.0, 0.4, 0.8, 1.2, 1.6, 2.0, 2.4, 2.8}) {
    Shot s;
    s.r = 0.5;
    s.l = 4.5;
    s.theta = theta;
    s.seed = seed++;
    const FrameEstimate e = estimateFrame(render(s), nullptr, 0, EstimatorOptions{});
    ASSERT_EQ(e.status, "ok") << e.message << " theta=" << theta;
    sum += e.psf.rPx - s.r;
    ++n;
    inside += e.psf.interval95.r[0] <= s.r && s.r <= e.psf.interval95.r[1];
  }
  const double bias = sum / n;
  std::cout << "mean r error at r = 0.5, l = 4.5 px: " << bias << " px; r's interval holds it in " << inside << " of " << n
            << "\n";
  EXPECT_LT(std::abs(bias), 0.008);
  EXPECT_GE(inside, 6);
}

TEST(EstimateFrames, PaperFamilyUnderEstimatesMotion) {
  Shot s;
  s.r = 2;
  s.l = 2;
  s.theta = 0.6;
  const cv::Mat img = render(s);
  EstimatorOptions paper;
  paper.family = PsfFamily::kPaper;
  const FrameEstimate p = estimateFrame(img, nullptr, 0, paper);
  const FrameEstimate x = estimateFrame(img, nullptr, 0, EstimatorOptions{});
  ASSERT_EQ(p.status, "ok") << p.message;
  ASSERT_EQ(x.status, "ok") << x.message;
  EXPECT_LT(p.psf.lPx, 1.5);  // NOTES.md: about 0.9 for l = 2, r = 2
  EXPECT_LT(std::abs(x.psf.lPx - 2.0), std::abs(p.psf.lPx - 2.0));
}

// A camera with a response curve (gamma 2.2): its blurred edges are skewed and
// the linear edge model reads biased widths; told the gamma, the estimator
// linearises the frame first and is back to its accuracy.
TEST(EstimateFrames, AKnownResponseCurveIsLinearisedFirst) {
  Shot s;
  s.r = 2.5;
  s.l = 2;
  s.theta = 0.6;
  hwsim::SensorEffects effects;
  ASSERT_TRUE(effects.effects.set("response_curve", {2.2}).isOk());
  const cv::Mat img = render(s, effects);
  const CameraModel cam = estCamera(s);
  const FrameEstimate raw = estimateFrame(img, &cam, kSizeM, EstimatorOptions{});
  EstimatorOptions told;
  auto applied = model::AppliedCameraModel::create({{"response_curve", {2.2}}}, {img.cols, img.rows, cam.cx, cam.cy, 255}, "");
  ASSERT_TRUE(applied.hasValue()) << applied.status().message();
  told.cameraModel = *applied;
  const FrameEstimate lin = estimateFrame(img, &cam, kSizeM, told);
  ASSERT_EQ(raw.status, "ok") << raw.message;
  ASSERT_EQ(lin.status, "ok") << lin.message;
  const auto truth = truthCorners(s);
  double rawCorner = 0, linCorner = 0;
  for (int i = 0; i < 4; ++i) {
    rawCorner = std::max(rawCorner, cv::norm(raw.corners[i] - truth[i]));
    linCorner = std::max(linCorner, cv::norm(lin.corners[i] - truth[i]));
  }
  std::printf("gamma 2.2: raw r %.3f l %.3f corners %.3f px; linearised r %.3f l %.3f corners %.3f px\n", raw.psf.rPx,
              raw.psf.lPx, rawCorner, lin.psf.rPx, lin.psf.lPx, linCorner);
  EXPECT_NEAR(lin.psf.rPx, 2.5, 0.05);
  EXPECT_NEAR(lin.psf.lPx, 2.0, 0.05);
  EXPECT_LT(linCorner, 0.05);
  EXPECT_GT(std::abs(raw.psf.rPx - 2.5) + std::abs(raw.psf.lPx - 2.0) + rawCorner,
            3 * (std::abs(lin.psf.rPx - 2.5) + std::abs(lin.psf.lPx - 2.0) + linCorner));
}

// The pose covariance (from the corners' covariance, from the side fits) says
// how much the pose scatters with the noise: over 12 noise seeds of one shot,
// the empirical sd of tvec x and z against the reported one.
TEST(EstimateFrames, PoseCovarianceMatchesTheScatterOverNoise) {
  Shot s;
  s.r = 2;
  s.l = 1.5;
  s.theta = 0.4;
  const CameraModel cam = estCamera(s);
  std::vector<double> tx, tz, sdX, sdZ;
  for (uint64_t seed = 1; seed <= 12; ++seed) {
    s.seed = seed;
    const FrameEstimate e = estimateFrame(render(s), &cam, kSizeM, EstimatorOptions{});
    ASSERT_EQ(e.status, "ok") << e.message;
    ASSERT_TRUE(e.pose && e.pose->covValid);
    tx.push_back(e.pose->tvec[0]);
    tz.push_back(e.pose->tvec[2]);
    sdX.push_back(std::sqrt(e.pose->cov(3, 3)));
    sdZ.push_back(std::sqrt(e.pose->cov(5, 5)));
  }
  auto sd = [](const std::vector<double>& v) {
    double m = 0, q = 0;
    for (double x : v) m += x / v.size();
    for (double x : v) q += (x - m) * (x - m) / (v.size() - 1);
    return std::sqrt(q);
  };
  auto mean = [](const std::vector<double>& v) {
    double m = 0;
    for (double x : v) m += x / v.size();
    return m;
  };
  const double ratioX = sd(tx) / mean(sdX), ratioZ = sd(tz) / mean(sdZ);
  std::printf("pose scatter / reported sd: tvec x %.2f (%.2e m), z %.2f (%.2e m)\n", ratioX, sd(tx), ratioZ, sd(tz));
  // 12 samples: the sample sd is within about +-40 % of the true one (95 %).
  EXPECT_GT(ratioX, 0.55);
  EXPECT_LT(ratioX, 1.6);
  EXPECT_GT(ratioZ, 0.55);
  EXPECT_LT(ratioZ, 1.6);
}

TEST(EstimateFrames, CornersAreBlurFreeAtLargeDefocus) {
  Shot s;
  s.r = 4;
  s.width = 560;
  s.height = 480;
  s.tvec = {0.0, 0.0, 0.6};
  const FrameEstimate e = estimateFrame(render(s), nullptr, 0, EstimatorOptions{});
  ASSERT_EQ(e.status, "ok") << e.message;
  const auto truth = truthCorners(s);
  double ss = 0;
  for (int i = 0; i < 4; ++i) ss += std::pow(cv::norm(e.corners[i] - truth[i]), 2);
  const double rms = std::sqrt(ss / 4);
  std::cout << "corner RMS at r = 4: " << rms << " px\n";
  EXPECT_LT(rms, 0.05);
}

// The 95 % intervals: at l = 0 the profile likelihood
// reaches 0 and theta is undetermined; far from the bound the covariance's
// +- 1.96 sd; over noise seeds they hold the truth about 95 % of the time.
TEST(EstimateFrames, IntervalsReachZeroForNoMotionAndHoldTheTruth) {
  Shot still;
  still.r = 2.0, still.l = 0.0;
  const FrameEstimate a = estimateFrame(render(still), nullptr, 0, EstimatorOptions{});
  ASSERT_EQ(a.status, "ok") << a.message;
  const auto& ia = a.psf.interval95;
  ASSERT_TRUE(ia.valid);
  EXPECT_TRUE(ia.lProfiled);
  EXPECT_EQ(ia.l[0], 0.0) << "no motion is inside";
  EXPECT_GT(ia.l[1], a.psf.lPx);
  EXPECT_FALSE(ia.theta) << "theta is undetermined when l may be 0";
  EXPECT_LE(ia.r[0], 2.0);
  EXPECT_GE(ia.r[1], 2.0);

  Shot moving;
  moving.r = 2.0, moving.l = 3.0, moving.theta = 0.8;
  const FrameEstimate b = estimateFrame(render(moving), nullptr, 0, EstimatorOptions{});
  ASSERT_EQ(b.status, "ok") << b.message;
  const auto& ib = b.psf.interval95;
  ASSERT_TRUE(ib.valid);
  EXPECT_FALSE(ib.lProfiled);
  EXPECT_GT(ib.l[0], 2.0);
  EXPECT_NEAR(ib.l[1] - ib.l[0], 2 * 1.96 * std::sqrt(b.psf.cov[1][1]), 1e-9);
  ASSERT_TRUE(ib.theta);
  EXPECT_LT((*ib.theta)[0], (*ib.theta)[1]);

  EstimatorOptions off;
  off.intervals = false;
  EXPECT_FALSE(estimateFrame(render(moving), nullptr, 0, off).psf.interval95.valid);

  // Small motion, near the bound: the truth inside in most of 20 noise draws.
  int inside = 0, frames = 0;
  for (uint64_t seed = 100; seed < 120; ++seed) {
    Shot s;
    s.r = 1.5, s.l = 0.5, s.theta = 0.3, s.seed = seed;
    const FrameEstimate e = estimateFrame(render(s), nullptr, 0, EstimatorOptions{});
    if (e.status != "ok" || !e.psf.interval95.valid) continue;
    ++frames;
    inside += e.psf.interval95.l[0] <= 0.5 && 0.5 <= e.psf.interval95.l[1];
  }
  EXPECT_EQ(frames, 20);
  EXPECT_GE(inside, 16) << inside << " of " << frames;
}

TEST(EstimateFrames, BadInputGetsAStatus) {
  EstimatorOptions opt;
  EXPECT_EQ(estimateFrame(cv::Mat(), nullptr, 0, opt).status, "unreadable");
  EXPECT_EQ(estimateFrame(cv::Mat(400, 480, CV_8UC1, cv::Scalar(128)), nullptr, 0, opt).status, "no_marker");
  EXPECT_EQ(estimateFrame(cv::Mat(400, 480, CV_8UC1, cv::Scalar(0)), nullptr, 0, opt).status, "no_marker");
  cv::Mat noise(400, 480, CV_8UC1);
  cv::randu(noise, 0, 255);
  EXPECT_EQ(estimateFrame(noise, nullptr, 0, opt).status, "no_marker");
  EXPECT_EQ(estimateFrame(cv::Mat(10, 10, CV_32FC1, cv::Scalar(0)), nullptr, 0, opt).status, "unreadable");
  // The test pattern of a camera that sees no marker (Aravis' fake camera: a diagonal
  // ramp, dark bands with straight sides meeting the border) is no marker, not a cut one.
  for (int id = 0; id < 255; id += 51) {
    cv::Mat ramp(512, 512, CV_8UC1);
    for (int y = 0; y < ramp.rows; ++y)
      for (int x = 0; x < ramp.cols; ++x) ramp.at<uint8_t>(y, x) = static_cast<uint8_t>((x + y + id) % 255);
    const FrameEstimate r = estimateFrame(ramp, nullptr, 0, opt);
    EXPECT_EQ(r.status, "no_marker") << "ramp " << id << ": " << r.message;
  }

  Shot s;
  const cv::Mat img = render(s);
  opt.expectedId = 94;
  FrameEstimate e = estimateFrame(img, nullptr, 0, opt);
  EXPECT_EQ(e.status, "wrong_id");
  EXPECT_EQ(e.markerId, 93);

  opt.expectedId.reset();
  // A marker cut by the border: EstimateFrames.AMarkerCutByTheBorderThroughItsBodyIsPartial.

  Shot bright = s;
  bright.paperElectrons = 20000;  // past the full well: the paper clips
  EXPECT_EQ(estimateFrame(render(bright), nullptr, 0, opt).status, "saturated");

  Shot small = s;
  small.tvec = {0.0, 0.0, 4.0};
  EXPECT_EQ(estimateFrame(render(small), nullptr, 0, opt).status, "too_small");
}

// A marker cut by the image border through its body (ink, ID dots, the
// circle) is `partial`, whichever side the border cuts and however deep.
TEST(EstimateFrames, AMarkerCutByTheBorderThroughItsBodyIsPartial) {
  Shot s;
  const cv::Mat img = render(s);
  const auto corners = truthCorners(s);
  double minX = 1e9, maxX = -1e9, minY = 1e9, maxY = -1e9;
  for (const auto& c : corners) minX = std::min(minX, c.x), maxX = std::max(maxX, c.x), minY = std::min(minY, c.y), maxY = std::max(maxY, c.y);
  for (double f : {0.08, 0.2, 0.35, 0.5}) {
    const int cutLeft = static_cast<int>(minX + f * (maxX - minX));
    const FrameEstimate left = estimateFrame(img(cv::Rect(cutLeft, 0, img.cols - cutLeft, img.rows)).clone(), nullptr, 0, EstimatorOptions{});
    EXPECT_EQ(left.status, "partial") << "cut " << f << " into the marker from the left: " << left.message;
    const int cutBottom = static_cast<int>(maxY - f * (maxY - minY));
    const FrameEstimate bottom = estimateFrame(img(cv::Rect(0, 0, img.cols, cutBottom)).clone(), nullptr, 0, EstimatorOptions{});
    EXPECT_EQ(bottom.status, "partial") << "cut " << f << " into the marker from below: " << bottom.message;
    const int cutRight = static_cast<int>(maxX - f * (maxX - minX));
    const FrameEstimate right = estimateFrame(img(cv::Rect(0, 0, cutRight, img.rows)).clone(), nullptr, 0, EstimatorOptions{});
    EXPECT_EQ(right.status, "partial") << "cut " << f << " into the marker from the right: " << right.message;
    const int cutTop = static_cast<int>(minY + f * (maxY - minY));
    const FrameEstimate top = estimateFrame(img(cv::Rect(0, cutTop, img.cols, img.rows - cutTop)).clone(), nullptr, 0, EstimatorOptions{});
    EXPECT_EQ(top.status, "partial") << "cut " << f << " into the marker from above: " << top.message;
  }
  // Whole, it is found as before.
  EXPECT_EQ(estimateFrame(img, nullptr, 0, EstimatorOptions{}).status, "ok");
}

}  // namespace
}  // namespace blurmatch::estimation

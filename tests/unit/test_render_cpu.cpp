// The CPU reference path: coverage, levels, blur conservation, compositing,
// and the plateau measurements the twin and the noise take from the frame.
#include <cmath>
#include <numbers>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include "marker/marker_spec.h"
#include "render/blur_kernel.h"
#include "render/compositor.h"
#include "render/cpu_compositor.h"
#include "render/frame_levels.h"
#include "render/prepared_object.h"

namespace blurmatch::render {
namespace {

const RenderCamera kCam{640, 480, 800.0, 800.0, 319.5, 239.5, {}};
const MarkerPose kFrontal{{std::numbers::pi, 0, 0}, {-0.05, 0.0, 0.6}, 0.1};  // 133 px per marker unit

std::array<cv::Point2d, 4> cornersOf(const MarkerPose& pose, double dx = 0) {
  std::vector<cv::Point3d> pts;
  for (const auto& c : marker::cornersUnit()) pts.emplace_back((c.x + dx) * pose.markerSizeM, c.y * pose.markerSizeM, 0);
  std::vector<cv::Point2d> px;
  const cv::Matx33d K(kCam.fx, 0, kCam.cx, 0, kCam.fy, kCam.cy, 0, 0, 1);
  cv::projectPoints(pts, pose.rvec, pose.tvec, K, cv::noArray(), px);
  return {px[0], px[1], px[2], px[3]};
}

TEST(RenderCpu, TwinCoversItsProjectedAreaWithItsLevels) {
  const Photometry levels{20, 220};
  auto prepared = prepareObject(makeTwin(1.6, 0, 7), kCam, kFrontal, levels, 0);
  ASSERT_TRUE(prepared.hasValue()) << prepared.status().message();
  const cv::Mat layer = rasteriseLayerCpu(*prepared, kCam, 4);
  ASSERT_FALSE(layer.empty());
  double alpha = 0;
  for (int y = 0; y < layer.rows; ++y)
    for (int x = 0; x < layer.cols; ++x) alpha += layer.at<cv::Vec2f>(y, x)[1];
  const double side = 1.5 * 0.1 * 800 / 0.6;  // px
  EXPECT_NEAR(alpha, side * side, 0.005 * side * side);
  // The twin's centre is paper (the disk), a point of the body is ink.
  auto at = [&](double mx, double my) {
    std::vector<cv::Point2d> px;
    cv::projectPoints(std::vector<cv::Point3d>{{mx * 0.1, my * 0.1, 0}}, kFrontal.rvec, kFrontal.tvec,
                      cv::Matx33d(800, 0, 319.5, 0, 800, 239.5, 0, 0, 1), cv::noArray(), px);
    const cv::Point p(static_cast<int>(std::lround(px[0].x)) - prepared->layerBox.x,
                      static_cast<int>(std::lround(px[0].y)) - prepared->layerBox.y);
    return layer.at<cv::Vec2f>(p);
  };
  EXPECT_NEAR(at(1.6, 0)[0], 220.0, 1e-3);
  EXPECT_NEAR(at(1.6, 0)[1], 1.0, 1e-6);
  EXPECT_NEAR(at(1.6 + 0.3, -0.3)[0], 20.0, 1e-3);
  EXPECT_NEAR(at(1.6 + 0.65, 0.0)[0], 220.0, 1e-3);  // the quiet zone
}

TEST(RenderCpu, BlurKeepsTheLayersMassAndSpreadsIt) {
  auto kernel = buildBlurKernel({PsfKind::kExact, 2.0, 3.0, 0.5});
  ASSERT_TRUE(kernel.hasValue());
  auto prepared = prepareObject(makeTwin(1.6, 0, 7), kCam, kFrontal, {20, 220}, kernel->rows / 2);
  ASSERT_TRUE(prepared.hasValue());
  const cv::Mat sharp = rasteriseLayerCpu(*prepared, kCam, 4);
  const cv::Mat blurred = blurLayerCpu(sharp, *kernel);
  const cv::Scalar a = cv::sum(sharp), b = cv::sum(blurred);
  EXPECT_NEAR(a[0], b[0], 1e-4 * a[0]);
  EXPECT_NEAR(a[1], b[1], 1e-4 * a[1]);
  // The box grew by the kernel radius: the outermost ring of the sharp layer is empty.
  EXPECT_EQ(sharp.at<cv::Vec2f>(0, 0)[1], 0.0f);
  EXPECT_GT(cv::norm(sharp, blurred, cv::NORM_INF), 10.0);
}

TEST(RenderCpu, CompositeIsPremultipliedOver) {
  cv::Mat frame(4, 4, CV_32FC1, cv::Scalar(100));
  cv::Mat layer(2, 2, CV_32FC2, cv::Scalar(0, 0));
  layer.at<cv::Vec2f>(0, 0) = {50.0f, 0.25f};  // a quarter covered by level 200
  layer.at<cv::Vec2f>(1, 1) = {200.0f, 1.0f};
  compositeLayerCpu(layer, cv::Rect(-1, -1, 2, 2), frame);  // only layer (1, 1) lands in the frame, at (0, 0)
  EXPECT_FLOAT_EQ(frame.at<float>(0, 0), 200.0f);
  compositeLayerCpu(layer, cv::Rect(2, 2, 2, 2), frame);
  EXPECT_FLOAT_EQ(frame.at<float>(2, 2), 50.0f + 0.75f * 100.0f);
  EXPECT_FLOAT_EQ(frame.at<float>(3, 3), 200.0f);
  EXPECT_FLOAT_EQ(frame.at<float>(1, 1), 100.0f);
}

TEST(RenderCpu, CompositeFrameLeavesTheRestOfTheFrameAlone) {
  cv::Mat frame(480, 640, CV_8UC1, cv::Scalar(77));
  MarkerLevels levels;
  levels.levels = {20, 220};
  CompositeRequest req{kCam, kFrontal, {PsfKind::kExact, 1.5, 2.0, 0.3}, levels};
  auto out = compositeFrame(frame, 255, makeTwin(1.6, 0, 7), req, {}, nullptr);
  ASSERT_TRUE(out.hasValue()) << out.status().message();
  EXPECT_EQ(out->image.type(), CV_8UC1);
  EXPECT_EQ(out->image.at<uint8_t>(10, 10), 77);  // far from the twin
  const cv::Rect inside = out->layerBox & cv::Rect(0, 0, 640, 480);
  cv::Mat outside = out->image.clone();
  outside(inside).setTo(77);
  EXPECT_EQ(cv::countNonZero(outside != 77), 0);
  EXPECT_GT(cv::countNonZero(out->image(inside) != 77), inside.area() / 2);
}

// A camera model's neighbour mix (here a leak of 0.3 of each pixel's signal
// to the pixel below, written out for the test: render/ knows no effect) is
// undone on the frame around the object and applied again after drawing: the
// frame a camera with that leak would give of the composited scene.
TEST(RenderCpu, ANeighbourMixIsUndoneAndAppliedAroundTheObject) {
  constexpr double f = 0.3;
  auto leak = [](cv::Mat& m) {  // CV_64FC1, in place; the top row as if the scene continued above
    for (int y = m.rows - 1; y >= 1; --y)
      for (int x = 0; x < m.cols; ++x) m.at<double>(y, x) = (1 - f) * m.at<double>(y, x) + f * m.at<double>(y - 1, x);
  };
  auto unleak = [](cv::Mat& m) {
    for (int y = 1; y < m.rows; ++y)
      for (int x = 0; x < m.cols; ++x) m.at<double>(y, x) = (m.at<double>(y, x) - f * m.at<double>(y - 1, x)) / (1 - f);
  };
  // A textured scene, and the frame the leaking camera makes of it (16 bits).
  std::mt19937 rng(35);
  std::uniform_real_distribution<double> u(10000, 50000);
  cv::Mat light(480, 640, CV_64FC1);
  for (int y = 0; y < light.rows; ++y)
    for (int x = 0; x < light.cols; ++x) light.at<double>(y, x) = std::round(u(rng));
  cv::Mat mixed = light.clone(), frame, lightFrame;
  leak(mixed);
  mixed.convertTo(frame, CV_16U);
  light.convertTo(lightFrame, CV_16U);
  MarkerLevels levels;
  levels.levels = {2000, 60000};
  const CompositeRequest req{kCam, kFrontal, {PsfKind::kExact, 1.5, 2.0, 0.3}, levels};
  CompositeOptions withMix;
  withMix.transfer.mix = leak;
  withMix.transfer.unmix = unleak;
  withMix.transfer.mixReachPx = 1;
  auto out = compositeFrame(frame, 65535, makeTwin(1.6, 0, 7), req, withMix, nullptr);
  ASSERT_TRUE(out.hasValue()) << out.status().message();
  // The reference: the object composited into the scene's light, then leaked.
  auto inLight = compositeFrame(lightFrame, 65535, makeTwin(1.6, 0, 7), req, {}, nullptr);
  ASSERT_TRUE(inLight.hasValue()) << inLight.status().message();
  cv::Mat reference, refFrame;
  inLight->image.convertTo(reference, CV_64F);
  leak(reference);
  reference.convertTo(refFrame, CV_16U);
  cv::Mat diff;
  cv::absdiff(out->image, refFrame, diff);
  double worst = 0;
  cv::minMaxLoc(diff, nullptr, &worst);
  EXPECT_LE(worst, 2.0) << "the leaked composite against the composite leaked (the frame's rounding, undone)";
  // Without the mix the object's edges lack the leak: far off the reference.
  auto plain = compositeFrame(frame, 65535, makeTwin(1.6, 0, 7), req, {}, nullptr);
  ASSERT_TRUE(plain.hasValue());
  cv::absdiff(plain->image, refFrame, diff);
  cv::minMaxLoc(diff, nullptr, &worst);
  EXPECT_GT(worst, 5000.0);
  // Far from the object the frame is left alone.
  const cv::Rect touched = (out->layerBox + cv::Size(40, 40) - cv::Point(20, 20)) & cv::Rect(0, 0, 640, 480);
  cv::Mat outside = out->image.clone(), original = frame.clone();
  outside(touched).setTo(0), original(touched).setTo(0);
  EXPECT_EQ(cv::countNonZero(outside != original), 0);
}

// Through a lens, the object lands where OpenCV's model puts it: its coverage,
// carried back into undistorted coordinates by cv::undistortPoints (each
// pixel's area scaled by the undistortion's Jacobian), has the area and the
// centre of the twin's square through the pinhole (the frontal pose makes it
// axis-aligned: centre and side from projectPoints); drawn through a pinhole
// the coverage is pixels away from where the lens puts it.
TEST(RenderCpu, ADistortedCameraDrawsThroughTheLens) {
  RenderCamera lens = kCam;
  lens.distortion = {-0.25, 0.05, 0.001, 0, 0};
  MarkerPose pose = kFrontal;
  pose.tvec = {-0.16, -0.1, 0.6};  // towards the corner, where the lens moves it most
  const cv::Matx33d K(kCam.fx, 0, kCam.cx, 0, kCam.fy, kCam.cy, 0, 0, 1);
  const std::vector<double> dist(lens.distortion.begin(), lens.distortion.end());
  auto undistort = [&](std::vector<cv::Point2d> p) {
    std::vector<cv::Point2d> u;
    cv::undistortPoints(p, u, K, dist, cv::noArray(), K, cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-14));
    return u;
  };
  struct Area {
    double area = 0;
    cv::Point2d centroid;
  };
  auto measure = [&](const RenderCamera& cam, bool backThroughLens) {
    auto prepared = prepareObject(makeTwin(0, 0, 7), cam, pose, {20, 220}, 0);
    EXPECT_TRUE(prepared.hasValue()) << prepared.status().message();
    const cv::Mat layer = rasteriseLayerCpu(*prepared, cam, 4);
    Area out;
    for (int y = 0; y < layer.rows; ++y)
      for (int x = 0; x < layer.cols; ++x) {
        const double a = layer.at<cv::Vec2f>(y, x)[1];
        if (x == 0 || y == 0 || x == layer.cols - 1 || y == layer.rows - 1) EXPECT_EQ(a, 0.0) << "inside its box";
        if (a == 0) continue;
        const double px = x + prepared->layerBox.x, py = y + prepared->layerBox.y;
        cv::Point2d c(px, py);
        double scale = 1;
        if (backThroughLens) {
          const auto u = undistort({{px, py}, {px + 0.5, py}, {px - 0.5, py}, {px, py + 0.5}, {px, py - 0.5}});
          c = u[0];
          const cv::Point2d ex = u[1] - u[2], ey = u[3] - u[4];
          scale = std::abs(ex.x * ey.y - ex.y * ey.x);
        }
        out.area += a * scale;
        out.centroid += a * scale * c;
      }
    out.centroid /= out.area;
    return out;
  };
  const double h = marker::kQuietHalfSide * pose.markerSizeM;
  std::vector<cv::Point2d> square;
  cv::projectPoints(std::vector<cv::Point3d>{{-h, -h, 0}, {h, h, 0}}, pose.rvec, pose.tvec, K, cv::noArray(), square);
  const cv::Point2d centre = 0.5 * (square[0] + square[1]);
  const double area = std::abs((square[1].x - square[0].x) * (square[1].y - square[0].y));
  const Area back = measure(lens, true), pinhole = measure(kCam, false);
  EXPECT_NEAR(back.area, area, 1e-3 * area);
  EXPECT_LT(cv::norm(back.centroid - centre), 0.03) << back.centroid << " against " << centre;
  EXPECT_NEAR(pinhole.area, area, 1e-3 * area);
  EXPECT_GT(cv::norm(measure(lens, false).centroid - centre), 5.0) << "the lens moves it";
}

TEST(RenderCpu, RefusesAnObjectBehindTheCamera) {
  MarkerPose behind = kFrontal;
  behind.tvec[2] = -0.5;
  auto p = prepareObject(makeTwin(0, 0, 7), kCam, behind, {}, 0);
  ASSERT_FALSE(p.hasValue());
  EXPECT_NE(p.status().message().find("behind the camera"), std::string::npos);
}

TEST(RenderLevels, MeasuresTheMarkersLevelsAndNoise) {
  // A frame made of the marker itself (the twin at offset 0) over a background,
  // blurred, with Gaussian noise of sigma 2 DN.
  std::mt19937 rng(0);
  const MarkerPose pose = kFrontal;
  MarkerLevels truth;
  truth.levels = {30.0, 180.0};
  cv::Mat frame(480, 640, CV_8UC1, cv::Scalar(90));
  CompositeRequest req{kCam, pose, {PsfKind::kExact, 1.5, 1.0, 0.2}, truth};
  auto clean = compositeFrame(frame, 255, makeTwin(0, 0, 7), req, {}, nullptr);
  ASSERT_TRUE(clean.hasValue());
  cv::Mat noisy;
  clean->image.convertTo(noisy, CV_32F);
  cv::Mat noise(noisy.size(), CV_32F);
  cv::randn(noise, 0.0, 2.0);
  noisy += noise;
  cv::Mat eight;
  noisy.convertTo(eight, CV_8U);
  auto m = measureMarkerLevels(eight, cornersOf(pose), 2.5);
  ASSERT_TRUE(m.hasValue()) << m.status().message();
  EXPECT_NEAR(m->levels.inkLevel, 30.0, 0.3);
  EXPECT_NEAR(m->levels.paperLevel, 180.0, 0.3);
  EXPECT_NEAR(m->inkSigma, 2.0, 0.25);  // quantisation adds 1/12 DN^2
  EXPECT_NEAR(m->paperSigma, 2.0, 0.25);
  EXPECT_GT(m->inkPixels, 500);
  EXPECT_GT(m->paperPixels, 500);
}

TEST(RenderLevels, MatchedNoiseHasTheMeasuredSigma) {
  cv::Mat frame(480, 640, CV_8UC1, cv::Scalar(90));
  MarkerLevels levels;
  levels.levels = {100, 100};  // a flat twin: every pixel at 100
  levels.inkSigma = levels.paperSigma = 3.0;
  CompositeRequest req{kCam, kFrontal, {PsfKind::kExact, 0, 0, 0}, levels};
  CompositeOptions opt;
  opt.matchNoise = true;
  opt.noiseSeed = 5;
  auto out = compositeFrame(frame, 255, makeTwin(1.6, 0, 7), req, opt, nullptr);
  ASSERT_TRUE(out.hasValue());
  // The twin's interior: 40 x 40 px about its centre.
  std::vector<cv::Point2d> c;
  cv::projectPoints(std::vector<cv::Point3d>{{0.16, 0, 0}}, kFrontal.rvec, kFrontal.tvec,
                    cv::Matx33d(800, 0, 319.5, 0, 800, 239.5, 0, 0, 1), cv::noArray(), c);
  cv::Mat roi = out->image(cv::Rect(static_cast<int>(c[0].x) - 20, static_cast<int>(c[0].y) - 20, 40, 40));
  cv::Scalar mean, sd;
  cv::meanStdDev(roi, mean, sd);
  EXPECT_NEAR(mean[0], 100.0, 0.4);
  EXPECT_NEAR(sd[0], std::sqrt(9.0 + 1.0 / 12), 0.25);
}

TEST(RenderContactSheet, GridOfThumbnails) {
  std::vector<cv::Mat> images(5, cv::Mat(480, 640, CV_16UC1, cv::Scalar(4095)));
  const cv::Mat sheet = contactSheet(images, 4095, 4, 160);
  EXPECT_EQ(sheet.type(), CV_8UC1);
  EXPECT_EQ(sheet.cols, 4 * 164 + 4);
  EXPECT_EQ(sheet.rows, 2 * 124 + 4);
  EXPECT_EQ(sheet.at<uint8_t>(10, 10), 255);
}

}  // namespace
}  // namespace blurmatch::render

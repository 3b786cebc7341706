// The sensor stage against its model: mean and variance of the read-out DN
// follow (signal + read^2) / gain^2 (+ 1/12 of quantisation), the response
// curve and the full-well clip.
#include <gtest/gtest.h>

#include <cmath>

#include <opencv2/core.hpp>

#include "hw_sim/sensor.h"

namespace blurmatch::hwsim {
namespace {

struct Stats {
  double mean = 0, var = 0;
};

Stats statsOf(const cv::Mat& m) {
  cv::Mat d;
  m.convertTo(d, CV_64F);
  cv::Scalar mean, sd;
  cv::meanStdDev(d, mean, sd);
  return {mean[0], sd[0] * sd[0]};
}

TEST(HwSimNoise, VarianceFollowsPoissonGaussianModel) {
  SensorModel model;
  model.bitDepth = 16;
  model.fullWellE = 60000;
  model.readNoiseE = 8;
  model.gainEPerDn = 2.0;
  for (double signal : {50.0, 500.0, 5000.0, 30000.0}) {
    cv::Mat e(200, 200, CV_64FC1, cv::Scalar(signal));
    const Stats s = statsOf(readOut(e, model, {}, 17));
    const double g = model.gainEPerDn;
    const double wantVar = (signal + model.readNoiseE * model.readNoiseE) / (g * g) + 1.0 / 12.0;
    EXPECT_NEAR(s.mean, signal / g, 0.05 + 3 * std::sqrt(wantVar / 40000)) << "signal " << signal;
    // 40000 samples: the variance estimate's relative sd is sqrt(2 / n) = 0.7 %.
    EXPECT_NEAR(s.var, wantVar, 0.04 * wantVar) << "signal " << signal;
  }
}

TEST(HwSimNoise, NoNoiseGivesTheRoundedMean) {
  SensorModel model;
  model.noise = false;
  model.gainEPerDn = 40.0;
  cv::Mat e(4, 4, CV_64FC1, cv::Scalar(4020.0));
  const cv::Mat out = readOut(e, model, {}, 1);
  EXPECT_EQ(out.type(), CV_8UC1);
  EXPECT_EQ(out.at<uint8_t>(0, 0), 101);  // 100.5 rounds away from zero
}

TEST(HwSimNoise, ResponseCurveAndFullWell) {
  SensorModel model;
  model.noise = false;
  model.bitDepth = 12;
  model.fullWellE = 4095;
  model.gainEPerDn = 1.0;
  SensorEffects fx;
  ASSERT_TRUE(fx.effects.set("response_curve", {2.2}).isOk());
  cv::Mat e(1, 3, CV_64FC1);
  e.at<double>(0) = 1000, e.at<double>(1) = 4095, e.at<double>(2) = 9000;
  const cv::Mat out = readOut(e, model, fx, 1);
  EXPECT_EQ(out.type(), CV_16UC1);
  EXPECT_EQ(out.at<uint16_t>(0), static_cast<uint16_t>(std::lround(4095 * std::pow(1000.0 / 4095, 1 / 2.2))));
  EXPECT_EQ(out.at<uint16_t>(1), 4095);
  EXPECT_EQ(out.at<uint16_t>(2), 4095);  // clipped at the full well
}

TEST(HwSimNoise, CrosstalkMovesChargeToTheRight) {
  SensorEffects fx;
  ASSERT_TRUE(fx.effects.set("sensor_crosstalk", {0.1}).isOk());
  cv::Mat a(1, 4, CV_64FC1);
  a.at<double>(0) = 0, a.at<double>(1) = 0, a.at<double>(2) = 1, a.at<double>(3) = 1;
  const cv::Mat e = meanElectrons(a, 100.0, fx);
  EXPECT_DOUBLE_EQ(e.at<double>(1), 0.0);
  EXPECT_DOUBLE_EQ(e.at<double>(2), 90.0);
  EXPECT_DOUBLE_EQ(e.at<double>(3), 100.0);
}

}  // namespace
}  // namespace blurmatch::hwsim

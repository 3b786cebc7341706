// The forward model's mean output under a response curve, against hw_sim's
// read-out of flat fields (brute force: Poisson and read noise in electrons,
// then the response, then the rounding). The noise goes through the response
// before the rounding, so the mean output is E[f(x + n)], below f(x) for a
// concave response (gamma > 1) by f'' var / 2: 0.02 DN at the ink of the
// sweep's sessions. The model predicted f(x) and fitted gamma low
// (docs/diagnose.md, "What it found").
#include <cmath>
#include <iostream>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "estimation/model/forward_model.h"
#include "hw_sim/sensor.h"

namespace blurmatch::estimation::model {
namespace {

struct Flat {
  double mean = 0, variance = 0, standardError = 0;
};

// hw_sim's read-out of `n` mean electrons over a 1000 x 1000 field (fixed seed).
Flat readFlat(double electrons, double gamma, uint64_t seed) {
  hwsim::SensorModel sensor;  // the sweep's: 10,000 e- full well, 5 e- read noise, 8 bits
  hwsim::SensorEffects se;
  EXPECT_TRUE(se.effects.set("response_curve", {gamma}).isOk());
  const cv::Mat e(1000, 1000, CV_64FC1, cv::Scalar(electrons));
  const cv::Mat out = hwsim::readOut(e, sensor, se, seed);
  cv::Scalar m, sd;
  cv::meanStdDev(out, m, sd);
  Flat f;
  f.mean = m[0], f.variance = sd[0] * sd[0];
  f.standardError = sd[0] / std::sqrt(static_cast<double>(out.total()));
  return f;
}

// The model's prediction of an ink plateau pixel at linear level x (DN) with
// the pixel's sigma as the noise model gives it (here the flat's own).
double predictInk(const ForwardModel& m, double gamma, double x, double sigmaDn) {
  ModelCamera cam;
  cam.width = 640, cam.height = 480, cam.fx = cam.fy = 800, cam.cx = 319.5, cam.cy = 239.5;
  std::vector<double> frame(m.frameParamCount(), 0.0);
  frame[5] = 0.6;
  std::vector<std::vector<double>> session;
  for (size_t i = 0; i < m.effects().size(); ++i) {
    std::vector<double> v = startValues(*m.effects()[i]);
    if (m.effects()[i]->name() == "response_curve") v = {gamma};
    if (auto levels = m.effects()[i]->linearLevels(); levels && m.frameOffset(i) >= 0) {
      v[(*levels)[0]] = x;
      v[(*levels)[1]] = 150;
    }
    if (m.frameOffset(i) >= 0) std::copy(v.begin(), v.end(), frame.begin() + m.frameOffset(i));
    if (m.sessionBlock(i) >= 0) session.push_back(v);
  }
  std::vector<const double*> s;
  for (const auto& b : session) s.push_back(b.data());
  ModelPixel px;
  px.u = 320, px.v = 240, px.kind = PixelKind::kInk, px.sigma = sigmaDn;
  return m.predict(cam, FrameContext{}, frame.data(), s.data(), px);
}

TEST(ResponseMean, PlateauPredictionIsHwSimsMeanOutputUnderAConcaveResponse) {
  auto m = ForwardModel::create({"response_curve"});
  ASSERT_TRUE(m.hasValue()) << m.status().toString();
  const double gain = 10000.0 / 255.0;  // e- per DN
  int checked = 0;
  for (double gamma : {2.17, 1.6}) {
    // The sweep's ink (353 e-), darker and brighter levels, the paper (6000 e-).
    for (double electrons : {150.0, 353.0, 1000.0, 6000.0}) {
      const Flat flat = readFlat(electrons, gamma, 1000 + static_cast<uint64_t>(electrons));
      const double x = electrons / gain;
      const double predicted = predictInk(*m, gamma, x, std::sqrt(flat.variance));
      const double plain = 255.0 * std::pow(x / 255.0, 1.0 / gamma);  // f(x), the response of the mean
      std::cout << "gamma " << gamma << ", " << electrons << " e- (x " << x << " DN): hw_sim's mean " << flat.mean
                << " +- " << flat.standardError << ", model " << predicted << " (" << predicted - flat.mean
                << "), f(x) " << plain << " (" << plain - flat.mean << ")\n";
      // Within 4 standard errors of the mean (about 0.005 DN) and 0.002 DN of the model's expansion.
      EXPECT_NEAR(predicted, flat.mean, 4 * flat.standardError + 0.002)
          << "gamma " << gamma << ", " << electrons << " e-: f(x) " << plain << ", hw_sim's mean " << flat.mean
          << " +- " << flat.standardError;
      ++checked;
    }
  }
  EXPECT_EQ(checked, 8);
}

// At the sweep's ink under gamma 2.17 the response of the mean is far outside
// the flat's standard error: the test above can tell the two apart.
TEST(ResponseMean, TheResponseOfTheMeanIsNotTheMeanOutput) {
  const double gain = 10000.0 / 255.0, x = 353.0 / gain;
  const Flat flat = readFlat(353.0, 2.17, 1353);
  const double plain = 255.0 * std::pow(x / 255.0, 1.0 / 2.17);
  EXPECT_GT(plain - flat.mean, 8 * flat.standardError) << "f(x) " << plain << ", mean " << flat.mean;
}

// Without a response hook the prediction is the linear signal, whatever the noise.
TEST(ResponseMean, NoResponseNoCorrection) {
  auto m = ForwardModel::create({});
  ASSERT_TRUE(m.hasValue());
  EXPECT_DOUBLE_EQ(predictInk(*m, 1.0, 9.0, 1.3), 9.0);
}

}  // namespace
}  // namespace blurmatch::estimation::model

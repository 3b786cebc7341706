// A response curve's gamma, fitted on hw_sim sessions, is not pulled by the
// forward model's own error on the circular edge. The curvature's first order
// was a shift of s by -kappa sigma_t^2 / 2, which takes the PSF's tangential
// second moment along each line parallel to the edge as constant; the defocus
// disk's is 4/3 of its mean at the edge and 0 at |s| = r. The circle's pixels
// then read darker than predicted at the edge and brighter at |s| ~ r (-0.28 /
// +0.16 DN on the frames below), a bend that a response curve fits: gamma came
// out 0.2 to 0.3 % low, 4 to 8 of its sigmas (docs/diagnose.md, "What it
// found"). 320x240 and 640x480 frames, fixed seeds.
#include <cmath>
#include <iostream>
#include <map>
#include <string>

#include "tests/support/diagnose_support.h"

namespace blurmatch::estimation::diagnose {
namespace {

// The four poses of the diagnose tests, with the defocus disk large (r 2.5 to
// 3.25 px, where the bend is largest) and half their motion.
std::vector<testing::SimShot> shots(int variant) {
  std::vector<testing::SimShot> out = testing::defaultShots(variant);
  out.push_back(testing::defaultShots(variant + 3)[0]);
  for (size_t i = 0; i < out.size(); ++i) out[i].r = 2.5 + 0.25 * static_cast<double>(i), out[i].l *= 0.5;
  return out;
}

struct Fitted {
  double gamma = 0, sigma = 0, chi2Dof = 0;
};

Fitted fitGamma(double gamma, const std::vector<testing::SimShot>& sh, uint64_t seed, bool noise, int width) {
  testing::HiddenEffects fx;
  fx.gamma = gamma;
  hwsim::SensorModel sensor;
  sensor.noise = noise;
  const auto s = testing::renderSession(fx, sh, seed, width, width * 3 / 4, sensor);
  DiagnoseOptions opt;
  opt.addedEffects = {"response_curve"};
  opt.candidates = false;
  auto r = diagnoseSession(s, opt);
  EXPECT_TRUE(r.hasValue()) << r.status().toString();
  Fitted out;
  if (!r) return out;
  out.chi2Dof = r->fit.chi2Dof;
  for (const auto& [effect, params] : r->params)
    if (effect == "response_curve")
      for (const auto& [name, value, sigma] : params)
        if (name == "gamma") out.gamma = value, out.sigma = sigma;
  std::cout << "gamma " << gamma << (noise ? "" : " (no noise)") << ", " << width << " px: fitted " << out.gamma
            << " +- " << out.sigma << " (z " << (out.gamma - gamma) / out.sigma << "), chi2/dof " << out.chi2Dof
            << "\n";
  return out;
}

// Without noise (hw_sim's mean signal, rounded) only the model's own error is
// left: gamma 2.1861 +- 0.0007 (0.63 % low, z -20.7) before, 2.2015 +- 0.0004
// after (0.07 % high, z +3.6: not yet within 2 sigmas; what is left, the
// segment's and the pixel box's share of the same moment, is under "What it
// found"). With the sweep's noise on 640x480 frames of the same scene: z -6.8
// before, -4.4 after.
TEST(DiagnoseResponseBias, GammaIsFittedWithinATenthOfAPercentWithoutNoise) {
  const Fitted f = fitGamma(2.2, shots(0), 71, false, 320);
  ASSERT_GT(f.sigma, 0.0);
  EXPECT_LT(std::abs(f.gamma - 2.2), 0.001 * 2.2) << f.gamma << " +- " << f.sigma;
}

// The cause itself: the base model fitted to noise-free frames without motion
// (a defocus disk, the pixel box), the circle's residuals binned by s / r.
// Before, -0.28 DN at the edge and +0.16 at |s| ~ r; the sides' within 0.05.
TEST(DiagnoseResponseBias, TheCirclesResidualsHaveNoBendAcrossTheEdge) {
  std::vector<testing::SimShot> sh = shots(0);
  for (auto& s : sh) s.l = 0;
  hwsim::SensorModel sensor;
  sensor.noise = false;
  const auto session = testing::renderSession({}, sh, 71, 320, 240, sensor);
  auto model = model::ForwardModel::create({});
  ASSERT_TRUE(model.hasValue());
  auto setup = testing::fitSetup(session, sh, *model);
  for (auto& f : setup.frames)
    for (auto& p : f.pixels) p.sigma = 1;
  FitOptions o;
  o.chi2Tolerance = 0;
  const SessionFit fit = fitSession(*model, setup.cam, setup.frames, setup.start, o);
  ASSERT_EQ(fit.residualsDn.size(), setup.frames.size());
  std::map<int, std::pair<double, int>> disk, sides;  // bin of s / r in quarters -> (sum, count)
  for (size_t f = 0; f < setup.frames.size(); ++f) {
    const double* pose = fit.params.frames[f].data();
    const double r = fit.params.frames[f][6];
    for (size_t i = 0; i < setup.frames[f].pixels.size(); ++i) {
      const auto& p = setup.frames[f].pixels[i];
      if (static_cast<int>(p.kind) < 0) continue;
      model::ForwardModel::PixelRay<double> ray;
      if (!model::ForwardModel::pixelRay(setup.cam, pose, p.u, p.v, ray)) continue;
      double s, phi, kappa;
      model::ForwardModel::edgeDistance(ray, p.kind, s, phi, kappa);
      auto& bin = (p.kind == model::PixelKind::kDisk ? disk : sides)[static_cast<int>(std::floor(s / r * 4))];
      bin.first += fit.residualsDn[f][i], ++bin.second;
    }
  }
  int checked = 0;
  for (const auto* bins : {&disk, &sides})
    for (const auto& [b, sum] : *bins) {
      if (sum.second < 100 || std::abs(b) > 6) continue;  // within 1.5 r of the edge, 100 pixels or more
      const double mean = sum.first / sum.second;
      EXPECT_LT(std::abs(mean), 0.1) << (bins == &disk ? "circle" : "sides") << ", s / r from " << b / 4.0 << ": "
                                     << mean << " DN over " << sum.second << " pixels";
      ++checked;
    }
  EXPECT_GE(checked, 20);
}

}  // namespace
}  // namespace blurmatch::estimation::diagnose

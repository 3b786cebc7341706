// The forward model's shortcuts against its full evaluation: an edge pixel
// beyond its PSF's reach is predicted as a plateau, in double (residuals) and
// in the session fit's Jacobian (ForwardModel::linearize), from bounds that
// leave the normal's angle out (ForwardModel::reachBound). Every pixel of a
// frame's selection, for PSFs long and short, against the generic Jets (which
// take no shortcut): the values, and the Jacobian's derivatives.
#include <cmath>
#include <string>

#include <gtest/gtest.h>

#include "estimation/model/forward_model.h"
#include "estimation/model/pixel_selection.h"
#include "tests/support/diagnose_support.h"

namespace blurmatch::estimation::model {
namespace {

struct Psf {
  double r, l, theta;
};

class Shortcuts : public ::testing::TestWithParam<Psf> {};

TEST_P(Shortcuts, MatchTheFullPrediction) {
  const auto shots = testing::defaultShots(0);
  const auto s = testing::renderSession({}, {shots[0]}, 11);
  ModelCamera cam;
  cam.width = s.width, cam.height = s.height, cam.fx = s.camera.fx, cam.fy = s.camera.fy;
  cam.cx = s.camera.cx, cam.cy = s.camera.cy, cam.markerSizeM = 0.1, cam.markerId = 93;
  const std::array<double, 6> pose{shots[0].rvec[0], shots[0].rvec[1], shots[0].rvec[2],
                                   shots[0].tvec[0], shots[0].tvec[1], shots[0].tvec[2]};
  const Psf psf = GetParam();
  const auto pixels = selectPixels(s.frames[0].image, cam, pose, psf.r + psf.l).pixels;
  auto m = ForwardModel::create({});
  ASSERT_TRUE(m.hasValue());
  // The base frame block: pose, r, l, theta, ink, paper.
  const std::vector<double> frame{pose[0], pose[1], pose[2], pose[3], pose[4], pose[5],
                                  psf.r,   psf.l,   psf.theta, 12.0,  180.0};
  ASSERT_EQ(static_cast<int>(frame.size()), m->frameParamCount());
  ForwardModel::Linearization lin;
  ASSERT_TRUE(m->linearize(cam, {}, frame.data(), nullptr, lin));
  const auto state = m->prepare<double>(cam, {}, frame.data(), nullptr);
  std::vector<double> dFrame(frame.size());
  int beyond = 0, within = 0, ramp = 0;  // ramp: edge pixels strictly between the plateaus
  for (const auto& px : pixels) {
    if (px.kind == PixelKind::kInk || px.kind == PixelKind::kPaper) continue;
    bool bright = false;
    ++(m->beyondPsf(cam, lin.valueState, px, bright) ? beyond : within);
    const double fast = m->predict(cam, state, px);
    const double withDerivatives = m->predictWithDerivatives(cam, lin, px, dFrame.data(), nullptr);
    // The full evaluation, the Jets seeded on every frame parameter.
    std::vector<Jet> jf(frame.begin(), frame.end());
    for (size_t k = 0; k < jf.size(); ++k) jf[k].v[k] = 1;
    const Jet full = m->predict(cam, FrameContext{}, jf.data(), static_cast<const Jet* const*>(nullptr), px);
    if (full.a > 12.0 + 1e-9 && full.a < 180.0 - 1e-9) ++ramp;
    ASSERT_NEAR(fast, full.a, 1e-11 * (1 + std::abs(full.a)))
        << "pixel " << px.u << "," << px.v << " kind " << int(px.kind);
    ASSERT_NEAR(withDerivatives, full.a, 1e-11 * (1 + std::abs(full.a))) << "pixel " << px.u << "," << px.v;
    for (size_t k = 0; k < frame.size(); ++k)
      ASSERT_NEAR(dFrame[k], full.v[k], 1e-7 * (1 + std::abs(full.v[k])))
          << "pixel " << px.u << "," << px.v << " kind " << int(px.kind) << " param " << k;
  }
  // Both kinds of edge pixel occur, and most of the band is in the ramp or beyond it.
  EXPECT_GT(beyond, 100);
  EXPECT_GT(within, 100);
  EXPECT_GT(ramp, 100);
}

INSTANTIATE_TEST_SUITE_P(Psfs, Shortcuts,
                         ::testing::Values(Psf{1.6, 1.2, 0.7}, Psf{0.3, 3.0, 2.0}, Psf{2.5, 0.0, 0.0},
                                           Psf{0.0, 0.6, 1.2}),
                         [](const ::testing::TestParamInfo<Psf>& info) {
                           const Psf& p = info.param;
                           return "r" + std::to_string(int(p.r * 10)) + "_l" + std::to_string(int(p.l * 10)) +
                                  "_theta" + std::to_string(int(p.theta * 10));
                         });

}  // namespace
}  // namespace blurmatch::estimation::model

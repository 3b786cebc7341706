// The one generic test over every registered effect (built in or plugin):
// parameters round-trip through JSON, neutral parameters change nothing, and
// the Jet derivatives of the prediction agree with finite differences.
#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>

#include "estimation/model/effect.h"
#include "estimation/model/forward_model.h"
#include "estimation/model/pixel_selection.h"
#include "tests/support/diagnose_support.h"

namespace blurmatch::estimation::model {
namespace {

struct Fixture {
  ModelCamera cam;
  std::array<double, 6> pose{};
  std::vector<ModelPixel> pixels;  // a sample of every kind
};

const Fixture& fixture() {
  static const Fixture f = [] {
    Fixture x;
    const auto shots = testing::defaultShots(0);
    const auto s = testing::renderSession({}, {shots[0]}, 11);
    x.cam.width = s.width, x.cam.height = s.height, x.cam.fx = s.camera.fx, x.cam.fy = s.camera.fy;
    x.cam.cx = s.camera.cx, x.cam.cy = s.camera.cy, x.cam.markerSizeM = 0.1, x.cam.markerId = 93;
    x.pose = {shots[0].rvec[0], shots[0].rvec[1], shots[0].rvec[2], shots[0].tvec[0], shots[0].tvec[1], shots[0].tvec[2]};
    const auto all = selectPixels(s.frames[0].image, x.cam, x.pose, 3.0);
    std::array<int, 7> perKind{};
    for (const auto& px : all.pixels) {
      int& n = perKind[static_cast<int>(px.kind) + 2];
      if (n < 12 && (px.u + px.v) % 3 == 0) ++n, x.pixels.push_back(px);
    }
    return x;
  }();
  return f;
}

// Parameters of `model`: the frame block and session blocks, each effect at
// `at` (its start values unless overridden).
struct Params {
  std::vector<double> frame;
  std::vector<std::vector<double>> session;
};

Params paramsOf(const ForwardModel& m, const std::array<double, 6>& pose) {
  Params p;
  p.frame.assign(m.frameParamCount(), 0.0);
  std::copy(pose.begin(), pose.end(), p.frame.begin());
  for (size_t i = 0; i < m.effects().size(); ++i) {
    auto v = startValues(*m.effects()[i]);
    const std::string n = m.effects()[i]->name();
    if (n == "defocus") v = {1.6};
    if (n == "motion") v = {1.2, 0.7};
    if (n == "photometry") v = {10.0, 150.0};
    if (m.frameOffset(i) >= 0) std::copy(v.begin(), v.end(), p.frame.begin() + m.frameOffset(i));
    if (m.sessionBlock(i) >= 0) p.session.push_back(v);
  }
  return p;
}

// The base model, plus the effect unless it is part of it.
Expected<ForwardModel> modelWith(const Effect& e) {
  std::vector<std::string> extra;
  if (!e.base()) extra.push_back(e.name());
  return ForwardModel::create(extra);
}

double predict(const ForwardModel& m, const Params& p, const ModelPixel& px, const FrameContext& fc = {}) {
  std::vector<const double*> s;
  for (const auto& b : p.session) s.push_back(b.data());
  return m.predict(fixture().cam, fc, p.frame.data(), s.data(), px);
}

// An exposure-tied motion for the effects that need one, else none.
FrameContext contextFor(const Effect& e) {
  return e.needsExposureMotion() ? FrameContext{8000.0, true, 2e-4, 0.4} : FrameContext{};
}

class EveryEffect : public ::testing::TestWithParam<std::string> {};

TEST_P(EveryEffect, ParametersRoundTrip) {
  auto e = EffectRegistry::instance().make(GetParam());
  ASSERT_TRUE(e.hasValue());
  std::vector<double> values;
  for (const auto& s : (*e)->params()) values.push_back(std::clamp(0.125 * (values.size() + 1), s.lower, s.upper));
  const auto back = paramsFromJson(**e, paramsToJson(**e, values));
  ASSERT_TRUE(back.hasValue()) << back.status().toString();
  EXPECT_EQ(*back, values);
  for (const auto& s : (*e)->params()) {
    EXPECT_FALSE(s.name.empty());
    EXPECT_LE(s.lower, s.neutral);
    EXPECT_GE(s.upper, s.neutral);
    EXPECT_GT(s.step, 0);
  }
  nlohmann::json bad = paramsToJson(**e, values);
  bad["no_such_param"] = 1;
  EXPECT_FALSE(paramsFromJson(**e, bad).hasValue());
}

// An effect with a `linear` hook declares which parameters are its output at
// E = 0 and E = 1 (Effect::linearLevels), and the declaration holds.
TEST_P(EveryEffect, LinearLevelsAreWhatTheLinearHookGives) {
  auto e = EffectRegistry::instance().make(GetParam());
  ASSERT_TRUE(e.hasValue());
  const auto levels = (*e)->linearLevels();
  if (!((*e)->hooks() & Effect::kLinearHook)) {
    EXPECT_FALSE(levels) << GetParam() << " declares linear levels without a linear hook";
    return;
  }
  ASSERT_TRUE(levels) << GetParam() << " has a linear hook: it must say which parameters are its levels";
  std::vector<double> p;
  for (const auto& s : (*e)->params()) p.push_back(std::clamp(17.0 + 40.0 * p.size(), s.lower, s.upper));
  double dark = 0, bright = 0;
  ASSERT_TRUE((*e)->linear(p.data(), 0.0, dark));
  ASSERT_TRUE((*e)->linear(p.data(), 1.0, bright));
  EXPECT_DOUBLE_EQ(dark, p[static_cast<size_t>((*levels)[0])]);
  EXPECT_DOUBLE_EQ(bright, p[static_cast<size_t>((*levels)[1])]);
}

TEST_P(EveryEffect, NeutralParametersChangeNothing) {
  auto e = EffectRegistry::instance().make(GetParam());
  ASSERT_TRUE(e.hasValue());
  if ((*e)->base()) GTEST_SKIP() << GetParam() << " is part of the base model";
  auto base = ForwardModel::create({});
  auto with = ForwardModel::create({GetParam()});
  ASSERT_TRUE(base.hasValue() && with.hasValue());
  Params pb = paramsOf(*base, fixture().pose), pw = paramsOf(*with, fixture().pose);
  const int idx = with->effectIndex(GetParam());
  std::vector<double> neutral;
  for (const auto& s : (*e)->params()) neutral.push_back(s.neutral);
  if (with->sessionBlock(idx) >= 0) pw.session[with->sessionBlock(idx)] = neutral;
  ASSERT_GT(fixture().pixels.size(), 40u);
  for (const auto& px : fixture().pixels) EXPECT_NEAR(predict(*with, pw, px), predict(*base, pb, px), 1e-9);
}

TEST_P(EveryEffect, DerivativesMatchFiniteDifferences) {
  auto e = EffectRegistry::instance().make(GetParam());
  ASSERT_TRUE(e.hasValue());
  auto m = modelWith(**e);
  ASSERT_TRUE(m.hasValue());
  const Params p = paramsOf(*m, fixture().pose);
  const int idx = m->effectIndex(GetParam());
  const auto specs = (*e)->params();
  const FrameContext fc = contextFor(**e);
  // (block, index) of each of the effect's parameters and of the pose's.
  std::vector<std::tuple<int, int, double>> targets;  // block -1 = frame
  for (size_t k = 0; k < specs.size(); ++k) {
    if (m->frameOffset(idx) >= 0) targets.emplace_back(-1, m->frameOffset(idx) + static_cast<int>(k), specs[k].step);
    else targets.emplace_back(m->sessionBlock(idx), static_cast<int>(k), specs[k].step);
  }
  for (int k = 0; k < kPoseParams; ++k) targets.emplace_back(-1, k, k < 3 ? 1e-6 : 1e-7);
  int nonZero = 0;  // derivatives of the effect's own parameters that are not zero
  for (size_t t = 0; t < targets.size(); ++t) {
    const auto& [block, k, step] = targets[t];
    // Jets: seed the one parameter.
    std::vector<Jet> frame(p.frame.size());
    for (size_t i = 0; i < frame.size(); ++i) frame[i] = Jet(p.frame[i]);
    std::vector<std::vector<Jet>> session;
    for (const auto& b : p.session) {
      session.emplace_back();
      for (double v : b) session.back().push_back(Jet(v));
    }
    if (block < 0) frame[k].v[0] = 1; else session[block][k].v[0] = 1;
    std::vector<const Jet*> sp;
    for (const auto& b : session) sp.push_back(b.data());
    for (const auto& px : fixture().pixels) {
      const Jet j = m->predict(fixture().cam, fc, frame.data(), sp.data(), px);
      Params plus = p, minus = p;
      if (block < 0) plus.frame[k] += step, minus.frame[k] -= step;
      else plus.session[block][k] += step, minus.session[block][k] -= step;
      const double fd = (predict(*m, plus, px, fc) - predict(*m, minus, px, fc)) / (2 * step);
      EXPECT_NEAR(j.v[0], fd, 2e-3 * std::abs(fd) + 2e-4 * (1 + std::abs(j.a)) )
          << GetParam() << " param " << k << " (block " << block << ") at pixel " << px.u << "," << px.v << " kind "
          << int(px.kind);
      EXPECT_NEAR(j.a, predict(*m, p, px, fc), 1e-9);
      if (t < specs.size() && std::abs(j.v[0]) > 1e-6) ++nonZero;
    }
  }
  if (!specs.empty()) EXPECT_GT(nonZero, 0) << "no parameter of " << GetParam() << " changes any prediction";
}

// The session fit's fast derivatives (ForwardModel::linearize) against Jets
// over every parameter, one seeded lane at a time.
TEST_P(EveryEffect, LinearizationMatchesJets) {
  auto e = EffectRegistry::instance().make(GetParam());
  ASSERT_TRUE(e.hasValue());
  auto m = modelWith(**e);
  ASSERT_TRUE(m.hasValue());
  const Params p = paramsOf(*m, fixture().pose);
  std::vector<const double*> sp;
  for (const auto& b : p.session) sp.push_back(b.data());
  const FrameContext fc = contextFor(**e);
  ForwardModel::Linearization lin;
  if (!m->linearize(fixture().cam, fc, p.frame.data(), sp.data(), lin)) {
    EXPECT_TRUE(lin.state.mixed) << GetParam() << " is left to the generic Jets without a reason";
    GTEST_SKIP() << GetParam() << " mixes taps: the generic Jets";
  }
  const int nf = m->frameParamCount();
  std::vector<double> dFrame(nf);
  std::vector<std::vector<double>> dSession;
  std::vector<double*> dSessionPtr;
  for (int b = 0; b < m->sessionBlockCount(); ++b) dSession.emplace_back(m->sessionBlockSize(b));
  for (auto& d : dSession) dSessionPtr.push_back(d.data());
  int beyond = 0, within = 0;  // edge pixels beyond the PSF's reach (predicted as plateaus) and within it
  for (const auto& px : fixture().pixels) {
    bool bright = false;
    if (px.kind != PixelKind::kInk && px.kind != PixelKind::kPaper)
      ++(m->beyondPsf(fixture().cam, lin.valueState, px, bright) ? beyond : within);
    const double value = m->predictWithDerivatives(fixture().cam, lin, px, dFrame.data(), dSessionPtr.data());
    std::vector<const double*> sd;
    for (const auto& b : p.session) sd.push_back(b.data());
    EXPECT_NEAR(value, m->predict(fixture().cam, fc, p.frame.data(), sd.data(), px), 1e-9 * (1 + std::abs(value)));
    // Every parameter, seeded alone.
    for (int block = -1; block < m->sessionBlockCount(); ++block) {
      const int n = block < 0 ? nf : m->sessionBlockSize(block);
      for (int k = 0; k < n; ++k) {
        std::vector<Jet> frame(p.frame.begin(), p.frame.end());
        std::vector<std::vector<Jet>> session;
        for (const auto& b : p.session) session.emplace_back(b.begin(), b.end());
        (block < 0 ? frame[k] : session[block][k]).v[0] = 1;
        std::vector<const Jet*> sj;
        for (const auto& b : session) sj.push_back(b.data());
        const Jet j = m->predict(fixture().cam, fc, frame.data(), sj.data(), px);
        const double fast = block < 0 ? dFrame[k] : dSession[block][k];
        EXPECT_NEAR(fast, j.v[0], 1e-7 * (1 + std::abs(j.v[0])))
            << GetParam() << " block " << block << " param " << k << " at pixel " << px.u << "," << px.v << " kind "
            << int(px.kind);
      }
    }
  }
  // Both paths of predictWithDerivatives were checked.
  EXPECT_GT(beyond, 0) << GetParam();
  EXPECT_GT(within, 0) << GetParam();
}

INSTANTIATE_TEST_SUITE_P(Registry, EveryEffect, ::testing::ValuesIn(EffectRegistry::instance().names()),
                         [](const ::testing::TestParamInfo<std::string>& info) { return info.param; });

}  // namespace
}  // namespace blurmatch::estimation::model

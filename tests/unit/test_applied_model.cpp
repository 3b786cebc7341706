// The camera model applied through its effects (estimation/model/applied_model.h):
// the response's inverse and forward maps, the gain field, the psf hooks'
// extra Gaussian and r's scale with depth, the distortion hooks, and what is
// not applied; a plugin's effect (unknown to the vocabulary) applied like a
// built-in one.
#include "estimation/model/applied_model.h"

#include <cmath>
#include <memory>

#include <gtest/gtest.h>

#include "estimation/model/effect.h"

namespace blurmatch::estimation::model {
namespace {

vocab::EffectSpec pluginSpec(const std::string& name, const std::string& param, double lower, double upper) {
  vocab::EffectSpec e;
  e.name = name;
  e.cause = "a test's own effect";
  e.does = "a test's own effect";
  e.scope = vocab::Scope::kSession;
  e.plugin = true;
  vocab::Param p;
  p.name = p.json = param;
  p.lower = lower, p.upper = upper, p.neutral = 0.0;
  e.params = {p};
  return e;
}

// A lamp to the right (a gain rising along u) and a knee in the response:
// neither is a built-in effect, and nothing in applied_model.cpp names them.
class TestLamp : public EffectBase<TestLamp> {
 public:
  std::string name() const override { return "test_lamp"; }
  vocab::EffectSpec spec() const override { return pluginSpec(name(), "slope", -0.5, 0.5); }
  // p[0] = slope: gain 1 + slope (u / width - 0.5); output fs (x / fs)^(1 / (1 + slope))
  template <typename T>
  void gainT(const T* p, const PixelContext& c, T& value) const {
    value = value * (T(1.0) + p[0] * (T(c.u / c.width) - T(0.5)));
  }
  template <typename T>
  void responseT(const T* p, double fs, T& value) const {
    using std::pow;
    const T x = value < T(1e-9) ? T(1e-9) : value;
    value = T(fs) * pow(x / fs, T(1.0) / (T(1.0) + p[0]));
  }
};

// A charge leak: taps only, which no verb applies.
class TestLeak : public EffectBase<TestLeak> {
 public:
  std::string name() const override { return "test_leak"; }
  vocab::EffectSpec spec() const override { return pluginSpec(name(), "fraction", 0.0, 0.5); }
  template <typename T>
  bool tapsT(const T* p, std::vector<Tap<T>>& out) const {
    out.push_back({0, 0, T(1.0) - p[0]});
    out.push_back({-1, 0, p[0]});
    return true;
  }
};

// A response that falls: no inverse.
class TestFalling : public EffectBase<TestFalling> {
 public:
  std::string name() const override { return "test_falling"; }
  vocab::EffectSpec spec() const override { return pluginSpec(name(), "depth", 0.0, 1.0); }
  template <typename T>
  void responseT(const T* p, double fs, T& value) const {
    value = T(fs) - p[0] * value;
  }
};

const bool kRegistered = [] {
  auto& r = EffectRegistry::instance();
  r.add("test_lamp", [] { return std::unique_ptr<Effect>(std::make_unique<TestLamp>()); });
  r.add("test_leak", [] { return std::unique_ptr<Effect>(std::make_unique<TestLeak>()); });
  r.add("test_falling", [] { return std::unique_ptr<Effect>(std::make_unique<TestFalling>()); });
  return true;
}();

std::shared_ptr<const AppliedCameraModel> make(const std::vector<ModelEffect>& effects, double fullScale = 255) {
  auto m = AppliedCameraModel::create(effects, {640, 480, 319.5, 239.5, fullScale}, "m.yaml");
  EXPECT_TRUE(m.hasValue()) << m.status().message();
  return m ? *m : nullptr;
}

TEST(AppliedModel, ResponseRoundTripsThroughItsInverse) {
  ASSERT_TRUE(kRegistered);
  for (double fs : {255.0, 4095.0}) {
    const auto m = make({{"response_curve", {2.2}}}, fs);
    ASSERT_TRUE(m);
    ASSERT_TRUE(m->hasResponse());
    ASSERT_EQ(m->linearTable().size(), static_cast<size_t>(fs) + 1);
    for (double x = 0.01 * fs; x <= fs; x += 0.0137 * fs) EXPECT_NEAR(m->linearOf(m->outputOf(x)), x, 1e-9 * fs) << x;
    // Every whole DN: forward of the table's value is that DN.
    for (size_t v = 1; v < m->linearTable().size(); ++v)
      ASSERT_NEAR(m->outputOf(m->linearTable()[v]), static_cast<double>(v), 1e-9 * fs) << v;
    // Between whole DN (a measured level) the same by bisection.
    EXPECT_NEAR(m->outputOf(m->linearOf(20.37)), 20.37, 1e-9 * fs);
    // Clamped at the ends.
    EXPECT_EQ(m->linearOf(0.0), 0.0);
    EXPECT_EQ(m->linearOf(fs + 10), fs);
  }
}

TEST(AppliedModel, WithoutAResponseTheTransferIsTheIdentity) {
  const auto m = make({{"gaussian_blur", {0.9}}});
  ASSERT_TRUE(m);
  EXPECT_FALSE(m->transfersPixels());
  EXPECT_EQ(m->linearOf(100.0), 100.0);
  EXPECT_EQ(m->outputOf(100.0), 100.0);
  EXPECT_EQ(m->gainAt(5, 5), 1.0);
  EXPECT_NEAR(m->extraGaussVarPx2(), 0.81, 1e-12);
  EXPECT_FALSE(m->rVariesWithDepth());
}

TEST(AppliedModel, GainFieldIsTheProductOfTheHooks) {
  const std::vector<double> vig = {-0.3, 0.05, 300.0, 200.0};
  const auto m = make({{"vignetting", vig}, {"test_lamp", {0.2}}});
  ASSERT_TRUE(m);
  ASSERT_TRUE(m->hasGain());
  auto vEffect = EffectRegistry::instance().make("vignetting");
  auto lEffect = EffectRegistry::instance().make("test_lamp");
  ASSERT_TRUE(vEffect.hasValue() && lEffect.hasValue());
  const double lamp = 0.2;
  for (double u : {0.0, 123.0, 639.0})
    for (double v : {0.0, 240.0, 479.0}) {
      PixelContext c;
      c.u = u, c.v = v, c.width = 640, c.height = 480, c.cx = 319.5, c.cy = 239.5, c.fullScale = 255;
      double g1 = 1, g2 = 1;
      (*vEffect)->gain(vig.data(), c, g1);
      (*lEffect)->gain(&lamp, c, g2);
      EXPECT_DOUBLE_EQ(m->gainAt(u, v), g1 * g2) << u << ", " << v;
      EXPECT_EQ(m->gainField().at(static_cast<size_t>(v) * 640 + static_cast<size_t>(u)), m->gainAt(u, v));
      EXPECT_NE(g1, 1.0);
    }
}

TEST(AppliedModel, APluginEffectIsAppliedLikeABuiltInOne) {
  const auto m = make({{"test_lamp", {0.25}}});
  ASSERT_TRUE(m);
  EXPECT_TRUE(m->hasResponse());
  EXPECT_TRUE(m->hasGain());
  EXPECT_TRUE(m->notApplied().empty());
  EXPECT_NE(m->describe().find("test_lamp slope 0.25"), std::string::npos) << m->describe();
  // Its response: output = fs (x / fs)^(1 / 1.25), so linear = fs (y / fs)^1.25.
  for (double y : {10.0, 100.0, 200.0}) EXPECT_NEAR(m->linearOf(y), 255 * std::pow(y / 255, 1.25), 1e-9 * 255);
  EXPECT_NEAR(m->gainAt(640, 0), 1.125, 1e-12);
}

TEST(AppliedModel, WhatNoVerbAppliesIsSaid) {
  const auto m = make({{"test_leak", {0.08}}, {"response_curve", {2.0}}});
  ASSERT_TRUE(m);
  ASSERT_EQ(m->notApplied().size(), 1u);
  EXPECT_NE(m->notApplied()[0].find("test_leak"), std::string::npos);
  EXPECT_NE(m->notApplied()[0].find("taps"), std::string::npos);
}

TEST(AppliedModel, RefusesWhatItCannotApply) {
  auto unknown = AppliedCameraModel::create({{"no_such_effect", {1.0}}}, {640, 480, 319.5, 239.5, 255}, "m.yaml");
  ASSERT_FALSE(unknown.hasValue());
  EXPECT_NE(unknown.status().message().find("m.yaml: effects.no_such_effect"), std::string::npos)
      << unknown.status().message();
  EXPECT_NE(unknown.status().message().find("--plugin"), std::string::npos);
  auto count = AppliedCameraModel::create({{"vignetting", {-0.3}}}, {640, 480, 319.5, 239.5, 255}, "m.yaml");
  ASSERT_FALSE(count.hasValue());
  EXPECT_NE(count.status().message().find("effects.vignetting: 1 values, the effect has 4"), std::string::npos)
      << count.status().message();
  auto falling = AppliedCameraModel::create({{"test_falling", {0.5}}}, {640, 480, 319.5, 239.5, 255}, "m.yaml");
  ASSERT_FALSE(falling.hasValue());
  EXPECT_NE(falling.status().message().find("not increasing"), std::string::npos) << falling.status().message();
}

TEST(AppliedModel, DefocusGradientScalesRWithDepthAsItsHookDoes) {
  const auto m = make({{"defocus_gradient", {0.45}}});
  ASSERT_TRUE(m);
  ASSERT_TRUE(m->rVariesWithDepth());
  ASSERT_EQ(m->depthEffects(), std::vector<std::string>{"defocus_gradient"});
  auto e = EffectRegistry::instance().make("defocus_gradient");
  ASSERT_TRUE(e.hasValue());
  const double focus = 0.45;
  for (double z : {0.55, 0.6, 0.65}) {
    PsfContext<double> c;
    c.depthM = z, c.centreDepthM = 0.6;
    PsfState<double> s;
    s.rPx = 1.0;
    (*e)->psf(&focus, c, s);
    EXPECT_DOUBLE_EQ(m->rScaleAt(z, 0.6), s.rPx);
  }
  EXPECT_DOUBLE_EQ(m->rScaleAt(0.6, 0.6), 1.0);
  EXPECT_GT(m->rScaleAt(0.65, 0.6), 1.0);  // farther from a near focus: more defocus
  // Off (focus 0): nothing varies.
  const auto off = make({{"defocus_gradient", {0.0}}});
  ASSERT_TRUE(off);
  EXPECT_FALSE(off->rVariesWithDepth());
}

TEST(AppliedModel, DistortionHooksAddToTheCalibration) {
  const auto m = make({{"lens_distortion", {0.01, -0.002, 0.0, 0.0, 0.0}}});
  ASSERT_TRUE(m);
  ASSERT_TRUE(m->distorts());
  const auto d = m->distortion({-0.2, 0.05, 0, 0, 0});
  EXPECT_DOUBLE_EQ(d[0], -0.19);
  EXPECT_DOUBLE_EQ(d[1], 0.048);
}

}  // namespace
}  // namespace blurmatch::estimation::model

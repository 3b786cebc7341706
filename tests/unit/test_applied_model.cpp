// The camera model applied through its effects (estimation/model/applied_model.h):
// the response's inverse and forward maps, the gain field, the psf hooks'
// extra Gaussian and r's scale with depth, the distortion hooks, the taps'
// neighbour mix and its inverse, and what is not applied; a plugin's effect (unknown to the vocabulary) applied like a
// built-in one.
#include "estimation/model/applied_model.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <random>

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

// A charge leak to the right: taps only.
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

// Charge spread to the four neighbours (a mix from both sides), fraction a each.
class TestSpread : public EffectBase<TestSpread> {
 public:
  std::string name() const override { return "test_spread"; }
  vocab::EffectSpec spec() const override { return pluginSpec(name(), "each", 0.0, 0.25); }
  template <typename T>
  bool tapsT(const T* p, std::vector<Tap<T>>& out) const {
    out.push_back({0, 0, T(1.0) - 4.0 * p[0]});
    for (auto [du, dv] : {std::pair{1, 0}, std::pair{-1, 0}, std::pair{0, 1}, std::pair{0, -1}}) out.push_back({du, dv, p[0]});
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
  r.add("test_spread", [] { return std::unique_ptr<Effect>(std::make_unique<TestSpread>()); });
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

// A frame of noise-like values (the mix acts on any signal), w x h, row by row.
std::vector<double> randomImage(int w, int h, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 255.0);
  std::vector<double> v(static_cast<size_t>(w) * static_cast<size_t>(h));
  for (double& x : v) x = u(rng);
  return v;
}

// The mix written out by hand for a test: weight(du, dv) * in at the clamped neighbour.
std::vector<double> mixedByHand(const std::vector<double>& in, int w, int h,
                                const std::vector<std::array<double, 3>>& taps) {
  std::vector<double> out(in.size(), 0.0);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (const auto& [du, dv, weight] : taps)
        out[static_cast<size_t>(y) * w + x] +=
            weight * in[static_cast<size_t>(std::clamp(y + int(dv), 0, h - 1)) * w + std::clamp(x + int(du), 0, w - 1)];
  return out;
}

double largestDifference(const std::vector<double>& a, const std::vector<double>& b) {
  double d = 0;
  for (size_t i = 0; i < a.size(); ++i) d = std::max(d, std::abs(a[i] - b[i]));
  return d;
}

TEST(AppliedModel, TapsAreMixedAndUndoneInTheLinearSignal) {
  const auto m = make({{"test_leak", {0.08}}, {"response_curve", {2.0}}});
  ASSERT_TRUE(m);
  EXPECT_TRUE(m->notApplied().empty()) << m->notApplied()[0];
  EXPECT_TRUE(m->mixesPixels());
  EXPECT_TRUE(m->transfersPixels());
  ASSERT_EQ(m->taps().size(), 2u);
  EXPECT_EQ(m->taps()[0].du, 0);
  EXPECT_DOUBLE_EQ(m->taps()[0].weight, 0.92);
  EXPECT_EQ(m->taps()[1].du, -1);
  EXPECT_DOUBLE_EQ(m->taps()[1].weight, 0.08);
  EXPECT_EQ(m->tapReachPx(), 1);
  EXPECT_NEAR(m->tapSum(), 1.0, 1e-15);
  EXPECT_NEAR(m->tapContraction(), 0.08 / 0.92, 1e-15);
  const int w = 37, h = 23;
  const std::vector<double> light = randomImage(w, h, 35);
  // The forward mix is the hook's taps, with a neighbour beyond the image its nearest pixel inside.
  std::vector<double> mixed = light;
  m->mixTaps(mixed.data(), w, h, w);
  EXPECT_LT(largestDifference(mixed, mixedByHand(light, w, h, {{0, 0, 0.92}, {-1, 0, 0.08}})), 1e-12);
  // Undone in one forward sweep (the mix comes from the left), the second confirms it.
  std::vector<double> back = mixed;
  EXPECT_EQ(m->unmixTaps(back.data(), w, h, w), 2);
  EXPECT_LT(largestDifference(back, light), 1e-9);
  // A stride wider than the image: the padding is left alone.
  std::vector<double> padded(static_cast<size_t>(w + 3) * h, -1.0);
  for (int y = 0; y < h; ++y) std::copy_n(mixed.begin() + y * w, w, padded.begin() + y * (w + 3));
  m->unmixTaps(padded.data(), w, h, w + 3);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) ASSERT_NEAR(padded[static_cast<size_t>(y) * (w + 3) + x], light[y * w + x], 1e-9);
    for (int x = w; x < w + 3; ++x) ASSERT_EQ(padded[static_cast<size_t>(y) * (w + 3) + x], -1.0);
  }
}

TEST(AppliedModel, AMixFromEverySideIsUndoneToo) {
  // Four neighbours at 0.1 each: the pixel keeps 0.6 against 0.4, which no
  // sweep order undoes at once.
  const auto m = make({{"test_spread", {0.1}}});
  ASSERT_TRUE(m);
  EXPECT_NEAR(m->tapContraction(), 0.4 / 0.6, 1e-12);
  EXPECT_NEAR(m->tapSum(), 1.0, 1e-12);
  const int w = 41, h = 29;
  const std::vector<double> light = randomImage(w, h, 36);
  std::vector<double> mixed = light;
  m->mixTaps(mixed.data(), w, h, w);
  EXPECT_LT(largestDifference(mixed, mixedByHand(light, w, h,
                                                 {{0, 0, 0.6}, {1, 0, 0.1}, {-1, 0, 0.1}, {0, 1, 0.1}, {0, -1, 0.1}})),
            1e-12);
  std::vector<double> back = mixed;
  const int sweeps = m->unmixTaps(back.data(), w, h, w);
  EXPECT_GT(sweeps, 2);
  EXPECT_LT(sweeps, 80);
  EXPECT_LT(largestDifference(back, light), 1e-7);
}

TEST(AppliedModel, TapsThatCannotBeUndoneAreRefused) {
  // Half the charge leaving: the mix (0.5, 0.5) has no inverse (a pattern
  // alternating along u is mixed to its mean).
  auto half = AppliedCameraModel::create({{"test_leak", {0.5}}}, {640, 480, 319.5, 239.5, 255}, "m.yaml");
  ASSERT_FALSE(half.hasValue());
  EXPECT_NE(half.status().message().find("m.yaml: effects.test_leak.fraction 0.5: its taps cannot be undone"),
            std::string::npos)
      << half.status().message();
  EXPECT_NE(half.status().message().find("diagonally dominant"), std::string::npos) << half.status().message();
  auto spread = AppliedCameraModel::create({{"test_spread", {0.2}}}, {640, 480, 319.5, 239.5, 255}, "m.yaml");
  ASSERT_FALSE(spread.hasValue());
  EXPECT_NE(spread.status().message().find("effects.test_spread.each 0.2"), std::string::npos)
      << spread.status().message();
  // Just inside: accepted.
  EXPECT_TRUE(AppliedCameraModel::create({{"test_leak", {0.49}}}, {640, 480, 319.5, 239.5, 255}, "m.yaml").hasValue());
}

TEST(AppliedModel, TapsAtTheirNeutralValueMixNothing) {
  const auto m = make({{"test_leak", {0.0}}});
  ASSERT_TRUE(m);
  EXPECT_FALSE(m->mixesPixels());
  EXPECT_FALSE(m->transfersPixels());
  EXPECT_EQ(m->tapReachPx(), 0);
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

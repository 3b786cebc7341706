// hw_sim's registry of simulator effects (hw_sim/effects/): every vocabulary
// effect beyond the base model has a simulator side; one generic test runs over
// every registered effect (its parameters' JSON round trip through the scene
// parser, and no change to a rendered frame at its neutral values); the
// registry refuses a name taken and an effect without a description; scene
// effects merge and resolve by the vocabulary's defaults, never by name.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "config/effect_vocabulary.h"
#include "hw_sim/colour.h"
#include "hw_sim/effects.h"
#include "hw_sim/scene.h"
#include "hw_sim/simulate.h"

namespace blurmatch::hwsim {
namespace {

const std::string kScene = R"(name: t
seed: 5
camera: {width: 160, height: 120, fx: 200}
marker: {size_m: 0.1, id: 3}
noise: {enabled: false}
frames:
  - {r_px: 1.0, l_px: 0.5, theta_rad: 0.3, rvec: [2.8, 0.3, 0.2], tvec: [0.004, 0.003, 0.6]}
)";

// A colour effect (chromatic_aberration, white_balance) needs a colour camera:
// the same scene with a Bayer sensor.
std::string sceneFor(const SimEffect* effect) {
  if (!isColourEffect(effect)) return kScene;
  std::string s = kScene;
  s.replace(s.find("fx: 200}"), 8, "fx: 200, pixel_format: BayerRG8}");
  return s;
}

// Values within an effect's bounds, away from its neutral ones.
SimParams someValues(const vocab::EffectSpec& spec) {
  SimParams v;
  for (const auto& p : spec.params) {
    const double span = std::min(p.upper - p.lower, 1.0);
    v.push_back(std::clamp(p.neutral + 0.1 * span, p.lower, p.upper));
  }
  return v;
}

SimParams neutralValues(const vocab::EffectSpec& spec) {
  SimParams v;
  for (const auto& p : spec.params) v.push_back(p.neutral);
  return v;
}

Expected<EffectSet> parse(const nlohmann::json& j) {
  const KeyTree tree = KeyTree::fromJson(j, "test");
  return parseEffects(tree, tree.root(), "effects");
}

TEST(HwSimEffects, EveryEffectBeyondTheBaseModelHasASimulatorSide) {
  const auto names = knownEffectNames();
  for (const auto& n : vocab::Vocabulary::instance().beyondBaseNames()) {
    if (vocab::Vocabulary::instance().find(n)->plugin) continue;
    EXPECT_NE(SimEffectRegistry::instance().find(n), nullptr) << n;
  }
  // In the vocabulary's order of image formation, hw_sim's own after.
  const auto vocabOrder = vocab::Vocabulary::instance().beyondBaseNames();
  ASSERT_GE(names.size(), vocabOrder.size());
  for (size_t i = 0; i + 1 < vocabOrder.size(); ++i) EXPECT_EQ(names[i], vocabOrder[i]);
  EXPECT_EQ(names.back(), "sensor_crosstalk");
}

// Generic: for every registered effect, its values survive truth's JSON and
// the parser, and at its neutral values a frame renders byte for byte as
// without it.
TEST(HwSimEffects, RoundTripAndNeutralValuesForEveryEffect) {
  for (const auto& name : knownEffectNames()) {
    const SimEffect* effect = SimEffectRegistry::instance().find(name);
    ASSERT_NE(effect, nullptr) << name;
    auto scene = parseScene(sceneFor(effect), "t.yaml");
    ASSERT_TRUE(scene.hasValue()) << scene.status().toString();
    auto plain = renderFrameImage(*scene, scene->frames[0], false);
    ASSERT_TRUE(plain.hasValue()) << plain.status().toString();
    const vocab::EffectSpec& spec = *effect->spec();
    EffectSet set;
    set.set(effect, someValues(spec));
    const nlohmann::json j = set.toJson();
    ASSERT_TRUE(j.contains(name)) << j.dump();
    auto back = parse(j);
    ASSERT_TRUE(back.hasValue()) << name << ": " << back.status().toString();
    ASSERT_NE(back->find(name), nullptr);
    EXPECT_EQ(*back->find(name), someValues(spec)) << name << " " << j.dump();
    EXPECT_EQ(back->toJson(), j) << name;

    FrameSpec f = scene->frames[0];
    f.effects.set(effect, neutralValues(spec));
    ASSERT_TRUE(validateFrame(*scene, f).isOk()) << name;
    auto img = renderFrameImage(*scene, f, false);
    ASSERT_TRUE(img.hasValue()) << name << ": " << img.status().toString();
    EXPECT_EQ(cv::countNonZero(*img != *plain), 0) << name << " changes the frame at its neutral values";
  }
}

TEST(HwSimEffects, AnEffectAwayFromNeutralChangesTheFrame) {
  auto given = parse(nlohmann::json::parse(R"({"gaussian_blur": {"sigma_px": 1.0}, "vignetting": {"k1": -0.3},
      "response_curve": {"gamma": 2.0}, "sensor_crosstalk": {"fraction": 0.2}, "exposure_offset": {"offset_us": 3000},
      "lens_distortion": {"coeffs": [0.2, 0, 0, 0, 0]}, "defocus_gradient": {"focus_m": 0.3},
      "chromatic_aberration": {"axial_px": [0.5, -0.3], "lateral": [0.002, -0.001]},
      "white_balance": {"gains": [1.4, 0.7]}})"));
  ASSERT_TRUE(given.hasValue()) << given.status().toString();
  ASSERT_EQ(given->effects().size(), knownEffectNames().size());
  for (const auto& e : given->effects()) {
    auto scene = parseScene(sceneFor(e.effect), "t.yaml");
    ASSERT_TRUE(scene.hasValue());
    auto plain = renderFrameImage(*scene, scene->frames[0], false);
    ASSERT_TRUE(plain.hasValue());
    FrameSpec f = scene->frames[0];
    f.effects.set(e.effect, e.params);
    ASSERT_TRUE(validateFrame(*scene, f).isOk()) << e.effect->name();
    auto img = renderFrameImage(*scene, f, false);
    ASSERT_TRUE(img.hasValue()) << e.effect->name() << ": " << img.status().toString();
    EXPECT_GT(cv::countNonZero(*img != *plain), 0) << e.effect->name();
  }
}

class Unnamed : public SimEffect {
 public:
  std::string name() const override { return "no_such_effect_anywhere"; }
};

class Again : public SimEffect {
 public:
  std::string name() const override { return "vignetting"; }
};

TEST(HwSimEffects, RegistryRefusesATakenNameAndAnUndescribedEffect) {
  const size_t before = knownEffectNames().size();
  const Status undescribed = SimEffectRegistry::instance().add(std::make_unique<Unnamed>());
  EXPECT_FALSE(undescribed.isOk());
  EXPECT_NE(undescribed.message().find("no description"), std::string::npos) << undescribed.message();
  const Status taken = SimEffectRegistry::instance().add(std::make_unique<Again>());
  EXPECT_FALSE(taken.isOk());
  EXPECT_NE(taken.message().find("already registered"), std::string::npos) << taken.message();
  EXPECT_EQ(knownEffectNames().size(), before);
}

// Tests and benches that render without a scene set an effect by its name.
TEST(HwSimEffects, AnEffectSetByNameIsTheRegisteredOneOrAClearError) {
  EffectSet set;
  ASSERT_TRUE(set.set("response_curve", {2.2}).isOk());
  ASSERT_NE(set.find("response_curve"), nullptr);
  EXPECT_EQ(*set.find("response_curve"), SimParams{2.2});
  const Status unknown = set.set("no_such_effect", {1.0});
  EXPECT_FALSE(unknown.isOk());
  EXPECT_NE(unknown.message().find("no simulator effect is named 'no_such_effect'"), std::string::npos) << unknown.message();
  const Status count = set.set("vignetting", {-0.2});
  EXPECT_FALSE(count.isOk());
  EXPECT_NE(count.message().find("1 values, it has 4 parameters"), std::string::npos) << count.message();
  EXPECT_EQ(set.effects().size(), 1u) << "a refused set adds nothing";
}

TEST(HwSimEffects, ParseErrorsNameTheEffectAndKey) {
  auto unknown = parse(nlohmann::json::parse(R"({"blur_of_doom": {}})"));
  ASSERT_FALSE(unknown.hasValue());
  EXPECT_NE(unknown.status().message().find("effects.blur_of_doom: unknown effect (known: lens_distortion"),
            std::string::npos)
      << unknown.status().message();
  auto base = parse(nlohmann::json::parse(R"({"defocus": {"r_px": 1}})"));
  ASSERT_FALSE(base.hasValue());
  EXPECT_NE(base.status().message().find("part of the base model"), std::string::npos);
  auto focus = parse(nlohmann::json::parse(R"({"defocus_gradient": {"focus_m": 0}})"));
  ASSERT_FALSE(focus.hasValue());
  EXPECT_NE(focus.status().message().find("effects.defocus_gradient.focus_m: must be > 0"), std::string::npos)
      << focus.status().message();
  auto coeff = parse(nlohmann::json::parse(R"({"lens_distortion": {"coeffs": [0, 0, 0.5, 0, 0]}})"));
  ASSERT_FALSE(coeff.hasValue());
  EXPECT_NE(coeff.status().message().find("effects.lens_distortion.coeffs[2]"), std::string::npos)
      << coeff.status().message();
}

TEST(HwSimEffects, MergeAndDefaultsFollowTheVocabulary) {
  auto scene = parse(nlohmann::json::parse(R"({"defocus_gradient": {"focus_m": 0.9}, "vignetting": {"k1": -0.2, "cx": 10}})"));
  ASSERT_TRUE(scene.hasValue()) << scene.status().toString();
  auto frame = parse(nlohmann::json::parse(R"({"defocus_gradient": {}, "vignetting": {"k1": -0.1}, "gaussian_blur": {"sigma_px": 0.5}})"));
  ASSERT_TRUE(frame.hasValue()) << frame.status().toString();
  EXPECT_EQ(frame->missingFromLens(), std::optional<std::string>("effects.defocus_gradient.focus_m"));
  const EffectSet m = scene->mergedWith(*frame);
  // A focus from the lens left out keeps the scene's; the frame's vignetting replaces the scene's whole.
  EXPECT_EQ((*m.find("defocus_gradient"))[0], 0.9);
  EXPECT_FALSE(m.missingFromLens());
  EXPECT_EQ((*m.find("vignetting"))[0], -0.1);
  EXPECT_TRUE(std::isnan((*m.find("vignetting"))[2]));
  const EffectSet r = m.withPrincipalPoint(79.5, 59.5);
  EXPECT_EQ((*r.find("vignetting"))[2], 79.5);
  EXPECT_EQ((*r.find("vignetting"))[3], 59.5);
  EXPECT_EQ(r.toJson()["vignetting"]["cx"], 79.5);
  EXPECT_FALSE(m.toJson()["vignetting"].contains("cx"));
  EXPECT_EQ(frame->withLensFocus(0.8).toJson()["defocus_gradient"]["focus_m"], 0.8);
  // In the order of image formation, whatever the order given.
  std::vector<std::string> order;
  for (const auto& e : m.effects()) order.push_back(e.effect->name());
  EXPECT_EQ(order, (std::vector<std::string>{"defocus_gradient", "gaussian_blur", "vignetting"}));
  EXPECT_EQ(m.psf().gaussianSigmaPx, 0.5);
  EXPECT_EQ(m.psf().defocusFocusM, std::optional<double>(0.9));
}

}  // namespace
}  // namespace blurmatch::hwsim

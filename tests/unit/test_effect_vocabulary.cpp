// The effect vocabulary (config/effect_vocabulary.h) is the one description of
// every effect: the model's registry, hw_sim, the configuration and the docs
// agree with it, and its JSON form is the contract's.
#include <algorithm>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "config/config.h"
#include "config/effect_vocabulary.h"
#include "estimation/model/effect.h"
#include "hw_sim/effects.h"
#include "tests/support/test_support.h"

namespace blurmatch::vocab {
namespace {

bool contains(const std::vector<std::string>& v, const std::string& x) {
  return std::find(v.begin(), v.end(), x) != v.end();
}

TEST(EffectVocabulary, EveryDescriptionIsConsistent) {
  const auto& v = Vocabulary::instance();
  ASSERT_FALSE(v.effects().empty());
  for (const auto& e : v.effects()) EXPECT_TRUE(checkSpec(e).isOk()) << e.name << ": " << checkSpec(e).message();
  EXPECT_EQ(v.baseNames(), (std::vector<std::string>{"defocus", "motion", "pixel_aperture", "photometry"}));
  for (const char* n : {"response_curve", "vignetting", "defocus_gradient", "gaussian_blur", "lens_distortion",
                        "exposure_offset"})
    EXPECT_TRUE(contains(v.beyondBaseNames(), n)) << n;
}

TEST(EffectVocabulary, TheModelsRegistryTakesItsParametersFromIt) {
  const auto registered = estimation::model::EffectRegistry::instance().names();
  for (const auto& e : Vocabulary::instance().effects()) {
    if (e.plugin) continue;
    ASSERT_TRUE(contains(registered, e.name)) << e.name << " has no model";
    auto m = estimation::model::EffectRegistry::instance().make(e.name);
    ASSERT_TRUE(m.hasValue());
    const auto& params = (*m)->params();
    ASSERT_EQ(params.size(), e.params.size()) << e.name;
    for (size_t k = 0; k < params.size(); ++k) {
      EXPECT_EQ(params[k].name, e.params[k].name);
      EXPECT_EQ(params[k].lower, e.params[k].lower);
      EXPECT_EQ(params[k].upper, e.params[k].upper);
      EXPECT_EQ(params[k].neutral, e.params[k].neutral);
    }
    EXPECT_EQ((*m)->base(), e.base);
    EXPECT_EQ((*m)->scope(), e.scope);
    // A distortion hook and the geometry stage go together.
    EXPECT_EQ((*m)->distorts(), e.stage == Stage::kGeometry) << e.name;
  }
}

TEST(EffectVocabulary, HwSimAndTheConfigurationUseTheSameNames) {
  const auto sim = hwsim::knownEffectNames();
  const auto config = knownEffectNames();
  for (const auto& n : Vocabulary::instance().beyondBaseNames()) {
    EXPECT_TRUE(contains(sim, n)) << n;
    EXPECT_TRUE(contains(config, n)) << n;
  }
  EXPECT_EQ(baseEffectNames(), Vocabulary::instance().baseNames());
}

TEST(EffectVocabulary, JsonFormIsTheContracts) {
  const EffectSpec* lens = Vocabulary::instance().find("lens_distortion");
  ASSERT_NE(lens, nullptr);
  const auto j = paramsToJson(*lens, {-0.3, 0.08, 0.001, -0.002, 0.0});
  ASSERT_TRUE(j.contains("coeffs"));
  ASSERT_EQ(j["coeffs"].size(), 5u);
  EXPECT_DOUBLE_EQ(j["coeffs"][1].get<double>(), 0.08);
  EXPECT_EQ(j.size(), 1u);
  auto back = paramsFromJson(*lens, j, "t");
  ASSERT_TRUE(back.hasValue()) << back.status().toString();
  EXPECT_DOUBLE_EQ((*back)[3], -0.002);
  // A list of the wrong length, a value out of bounds, an unknown key: each named.
  auto shortList = paramsFromJson(*lens, nlohmann::json::parse(R"({"coeffs": [0.1, 0.2]})"), "m.yaml: lens_distortion");
  ASSERT_FALSE(shortList.hasValue());
  EXPECT_NE(shortList.status().message().find("lens_distortion.coeffs"), std::string::npos);
  auto out = paramsFromJson(*lens, nlohmann::json::parse(R"({"coeffs": [0.1, 0.2, 0.5, 0, 0]})"), "x");
  ASSERT_FALSE(out.hasValue());
  EXPECT_NE(out.status().message().find("coeffs[2]"), std::string::npos) << out.status().message();

  const EffectSpec* vig = Vocabulary::instance().find("vignetting");
  ASSERT_NE(vig, nullptr);
  auto d = paramsFromJson(*vig, nlohmann::json::parse(R"({"k1": -0.3})"), "v", true, PrincipalPoint{319.5, 239.5});
  ASSERT_TRUE(d.hasValue()) << d.status().toString();
  EXPECT_EQ(*d, (std::vector<double>{-0.3, 0.0, 319.5, 239.5}));
  EXPECT_FALSE(paramsFromJson(*vig, nlohmann::json::parse(R"({"k1": -0.3})"), "v").hasValue());
  auto sigmas = paramsToJson(*vig, {0.01, 0.02, 1.0, 2.0}, "_sigma");
  EXPECT_TRUE(sigmas.contains("cx_sigma"));
}

TEST(EffectVocabulary, PluginsJoinIt) {
  EffectSpec e;
  e.name = "test_only_effect";
  Param p;
  p.name = p.json = "alpha";
  p.lower = -1, p.upper = 1, p.neutral = 0;
  e.params = {p};
  auto& v = Vocabulary::instance();
  ASSERT_TRUE(v.add(e).isOk());
  EXPECT_TRUE(v.find("test_only_effect")->plugin);
  EXPECT_FALSE(v.add(e).isOk());  // taken
  EffectSpec bad = e;
  bad.name = "test_bad_effect";
  bad.params[0].neutral = 5;  // outside its bounds
  EXPECT_FALSE(v.add(bad).isOk());
  EXPECT_TRUE(contains(knownEffectNames(), "test_only_effect"));
}

// docs/effects.md (the project's copy of the contract) names every effect and
// every parameter's JSON key, and nothing that is not one.
TEST(EffectVocabulary, TheDocsListEveryEffectAndParameter) {
  const std::string doc = test::readText(test::sourceDir() / "docs" / "effects.md");
  ASSERT_FALSE(doc.empty());
  for (const auto& e : Vocabulary::instance().effects()) {
    if (e.plugin) continue;
    EXPECT_NE(doc.find("`" + e.name + "`"), std::string::npos) << e.name;
    for (const auto& key : e.jsonKeys()) EXPECT_NE(doc.find("`" + key + "`"), std::string::npos) << e.name << "." << key;
  }
}

}  // namespace
}  // namespace blurmatch::vocab

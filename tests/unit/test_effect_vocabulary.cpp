// The effect vocabulary (config/effect_vocabulary.h) is the one description of
// every effect: the model's registry, hw_sim, the configuration and the docs
// (docs/effects.md, field by field) agree with it, and its JSON form is the contract's.
#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "config/config.h"
#include "config/effect_vocabulary.h"
#include "estimation/model/effect.h"
#include "hw_sim/effects.h"
#include "tests/support/markdown_tables.h"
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
    // One parameter type: the model's parameters are the vocabulary's own.
    const std::vector<estimation::model::ParamSpec>& params = (*m)->params();
    ASSERT_EQ(params.size(), e.params.size()) << e.name;
    const auto starts = estimation::model::startValues(**m);
    for (size_t k = 0; k < params.size(); ++k) {
      EXPECT_EQ(params[k].name, e.params[k].name);
      EXPECT_EQ(params[k].unit, e.params[k].unit);
      EXPECT_EQ(params[k].lower, e.params[k].lower);
      EXPECT_EQ(params[k].upper, e.params[k].upper);
      EXPECT_EQ(params[k].neutral, e.params[k].neutral);
      EXPECT_EQ(params[k].step, e.params[k].step);
      EXPECT_EQ(starts[k], e.params[k].start ? *e.params[k].start : e.params[k].neutral) << e.name << "." << params[k].name;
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

// docs/effects.md describes each effect as the table does: its cause and what
// it does (the cells of the two tables of effects), and each parameter's JSON
// key in the parameters' cell; and no effect that is not in the table.
TEST(EffectVocabulary, TheDocsDescribeEachEffectAsTheTableDoes) {
  const auto tables = test::markdownTables(test::readText(test::sourceDir() / "docs" / "effects.md"));
  const test::MarkdownTable* base = nullptr;
  const test::MarkdownTable* beyond = nullptr;
  for (const auto& t : tables) {
    if (t.section == "The base model (always on)") base = &t;
    if (t.section == "Effects beyond the base model (the candidates)") beyond = &t;
  }
  ASSERT_NE(base, nullptr);
  ASSERT_NE(beyond, nullptr);
  std::vector<std::string> described;
  for (const auto* t : {base, beyond}) {
    const std::string doesColumn = t == base ? "what it is" : "what it does to the image";
    for (const auto& row : t->rows) {
      const std::string name = test::withoutBackticks(t->cell(row, "name"));
      described.push_back(name);
      const EffectSpec* e = Vocabulary::instance().find(name);
      ASSERT_NE(e, nullptr) << "docs/effects.md describes \"" << name << "\", which is not in the vocabulary";
      EXPECT_EQ(e->base, t == base) << name << " is in the wrong table";
      EXPECT_EQ(t->cell(row, "name"), "`" + name + "`");
      EXPECT_EQ(t->cell(row, "physical cause"), e->cause) << name;
      EXPECT_EQ(t->cell(row, doesColumn), e->does) << name;
      const std::string params = t->cell(row, "parameters");
      if (e->params.empty()) EXPECT_EQ(params.rfind("none", 0), 0u) << name << ": " << params;
      for (const auto& key : e->jsonKeys()) EXPECT_NE(params.find("`" + key + "`"), std::string::npos) << name << "." << key;
    }
  }
  for (const auto& e : Vocabulary::instance().effects())
    if (!e.plugin) EXPECT_TRUE(contains(described, e.name)) << e.name << " is not described in docs/effects.md";
}

// The number a docs cell holds ("-1e5", "0.2"), the whole cell.
double cellNumber(const std::string& cell) {
  size_t used = 0;
  double v = std::nan("");
  try {
    v = std::stod(cell, &used);
  } catch (const std::exception&) {
    ADD_FAILURE() << "not a number: \"" << cell << "\"";
  }
  EXPECT_EQ(used, cell.size()) << "not a number alone: \"" << cell << "\"";
  return v;
}

// What the parameter table says a parameter left out gets.
std::string defaultCell(const Param& p) {
  switch (p.byDefault) {
    case Default::kRequired: return "required";
    case Default::kValue: return "";  // a number, compared as one
    case Default::kPrincipalPointX: return "the principal point's x";
    case Default::kPrincipalPointY: return "the principal point's y";
    case Default::kFromLens: return "the lens's focus distance (a scene)";
  }
  return "?";
}

// docs/effects.md's parameter table is the vocabulary's, row by row and field
// by field: every built-in effect's parameters in order (an effect with none
// has one row, "none"), and nothing else.
TEST(EffectVocabulary, TheDocsParameterTableIsTheVocabularys) {
  const auto tables = test::markdownTables(test::readText(test::sourceDir() / "docs" / "effects.md"));
  const test::MarkdownTable* t = nullptr;
  for (const auto& x : tables)
    if (x.section == "Every parameter") t = &x;
  ASSERT_NE(t, nullptr) << "docs/effects.md has no table under \"## Every parameter\"";
  for (const char* column : {"effect", "parameter", "JSON", "unit", "bounds", "neutral", "default", "scope", "stage",
                             "meaning"})
    EXPECT_GE(t->column(column), 0) << column;
  size_t row = 0;
  for (const auto& e : Vocabulary::instance().effects()) {
    if (e.plugin) continue;
    const size_t rows = std::max<size_t>(1, e.params.size());
    for (size_t k = 0; k < rows; ++k, ++row) {
      ASSERT_LT(row, t->rows.size()) << "the table ends before " << e.name;
      const auto& r = t->rows[row];
      const std::string at = "row " + std::to_string(row + 1) + " (" + e.name + ")";
      EXPECT_EQ(t->cell(r, "effect"), "`" + e.name + "`") << at;
      EXPECT_EQ(t->cell(r, "scope"), scopeName(e.scope)) << at;
      EXPECT_EQ(t->cell(r, "stage"), stageName(e.stage)) << at;
      if (e.params.empty()) {
        EXPECT_EQ(t->cell(r, "parameter"), "none") << at;
        continue;
      }
      const Param& p = e.params[k];
      EXPECT_EQ(t->cell(r, "parameter"), "`" + p.name + "`") << at;
      EXPECT_EQ(t->cell(r, "JSON"), "`" + p.json + (p.jsonIndex >= 0 ? "[" + std::to_string(p.jsonIndex) + "]" : "") + "`")
          << at << " " << p.name;
      EXPECT_EQ(t->cell(r, "unit"), p.unit.empty() ? "-" : p.unit) << at << " " << p.name;
      const std::string bounds = t->cell(r, "bounds");
      const size_t dots = bounds.find("..", 1);
      ASSERT_NE(dots, std::string::npos) << at << " " << p.name << ": bounds \"" << bounds << "\"";
      EXPECT_EQ(cellNumber(bounds.substr(0, dots)), p.lower) << at << " " << p.name;
      EXPECT_EQ(cellNumber(bounds.substr(dots + 2)), p.upper) << at << " " << p.name;
      EXPECT_EQ(cellNumber(t->cell(r, "neutral")), p.neutral) << at << " " << p.name;
      if (p.byDefault == Default::kValue)
        EXPECT_EQ(cellNumber(t->cell(r, "default")), p.fallback) << at << " " << p.name;
      else
        EXPECT_EQ(t->cell(r, "default"), defaultCell(p)) << at << " " << p.name;
      EXPECT_EQ(t->cell(r, "meaning"), p.meaning) << at << " " << p.name;
    }
  }
  EXPECT_EQ(row, t->rows.size()) << "the table has rows beyond the vocabulary's parameters";
}

// The contract's two colour effects are documented; hw_sim renders them (it
// describes them itself) but the model side claims neither: not in the
// vocabulary, the model's registry or the configuration, so diagnose never
// offers them and the docs say so.
TEST(EffectVocabulary, TheColourEffectsAreRenderedButNotClaimedByTheModel) {
  const std::string doc = test::readText(test::sourceDir() / "docs" / "effects.md");
  const auto tables = test::markdownTables(doc);
  std::vector<std::string> colour;
  for (const auto& t : tables)
    if (t.section == "Colour cameras (version 1 adds these two)")
      for (const auto& row : t.rows) colour.push_back(test::withoutBackticks(t.cell(row, "name")));
  EXPECT_EQ(colour, (std::vector<std::string>{"chromatic_aberration", "white_balance"}));
  EXPECT_NE(test::oneLine(doc).find("In this build `simulate` renders both effects"), std::string::npos);
  EXPECT_NE(test::oneLine(doc).find("Neither is in the vocabulary's table yet"), std::string::npos);
  for (const auto& name : colour) {
    EXPECT_EQ(Vocabulary::instance().find(name), nullptr) << name;
    EXPECT_FALSE(estimation::model::EffectRegistry::instance().make(name).hasValue()) << name;
    EXPECT_TRUE(contains(hwsim::knownEffectNames(), name)) << name;
    EXPECT_FALSE(contains(knownEffectNames(), name)) << name;
  }
}

// `blurmatch diagnose --help` prints the table: each effect's name, scope,
// stage, cause and what it does, and each parameter's unit, bounds and meaning.
TEST(EffectVocabulary, TheHelpTextDescribesEveryEffect) {
  const std::string all = describeAll();
  for (const auto& e : Vocabulary::instance().effects()) {
    const std::string one = describe(e);
    EXPECT_NE(all.find(one), std::string::npos) << e.name;
    EXPECT_EQ(one.rfind(e.name + " (", 0), 0u) << one;
    EXPECT_NE(one.find(e.cause), std::string::npos) << e.name;
    EXPECT_NE(one.find(e.does), std::string::npos) << e.name;
    EXPECT_NE(one.find(scopeName(e.scope)), std::string::npos) << e.name;
    for (const auto& p : e.params) {
      EXPECT_NE(one.find(p.meaning), std::string::npos) << e.name << "." << p.name;
      if (!p.unit.empty()) EXPECT_NE(one.find(" " + p.unit + ","), std::string::npos) << e.name << "." << p.name;
    }
  }
  const EffectSpec* gamma = Vocabulary::instance().find("response_curve");
  ASSERT_NE(gamma, nullptr);
  EXPECT_NE(describe(*gamma).find("gamma: 0.2..5, neutral 1: "), std::string::npos) << describe(*gamma);
  const EffectSpec* lens = Vocabulary::instance().find("lens_distortion");
  ASSERT_NE(lens, nullptr);
  EXPECT_NE(describe(*lens).find("coeffs[4] (k3): -10..10, neutral 0: radial, r^6"), std::string::npos)
      << describe(*lens);
}

}  // namespace
}  // namespace blurmatch::vocab

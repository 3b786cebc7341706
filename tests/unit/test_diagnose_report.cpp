// The HTML report's error ladder: every step is drawn, also when the model has
// only its base step (a line of one point draws nothing on its own), and a
// single step sits in the middle of its plot.
#include <cmath>
#include <string>

#include <gtest/gtest.h>

#include "report/diagnosis_report.h"

namespace blurmatch::estimation::diagnose {
namespace {

// The SVG of the section headed `title`, up to the next heading.
std::string section(const std::string& page, const std::string& title) {
  const size_t a = page.find("<h2>" + title + "</h2>");
  if (a == std::string::npos) return "";
  const size_t b = page.find("<h2>", a + 4);
  return page.substr(a, b == std::string::npos ? std::string::npos : b - a);
}

size_t count(const std::string& s, const std::string& what) {
  size_t n = 0;
  for (size_t at = s.find(what); at != std::string::npos; at = s.find(what, at + 1)) ++n;
  return n;
}

TEST(DiagnoseReport, TheErrorLadderMarksEveryStep) {
  for (size_t steps : {1u, 3u}) {
    DiagnoseResult r;
    for (size_t k = 0; k < steps; ++k) r.ladder.push_back({k == 0 ? "base" : "+step", {}, 3.0 - k, 1.0});
    const std::string ladder = section(htmlReport(r, "t"), "Error ladder");
    ASSERT_FALSE(ladder.empty());
    EXPECT_EQ(count(ladder, "<circle"), steps) << ladder;
  }
}

// The number after `key='` in s (from `from`), NaN if absent.
double attribute(const std::string& s, const std::string& key, size_t from = 0) {
  const size_t a = s.find(key + "='", from);
  return a == std::string::npos ? std::nan("") : std::stod(s.substr(a + key.size() + 2));
}

TEST(DiagnoseReport, AOnePointLadderSitsMidPlot) {
  DiagnoseResult r;
  r.ladder.push_back({"base", {}, 18.3, 2.0});
  const std::string ladder = section(htmlReport(r, "t"), "Error ladder");
  const size_t rect = ladder.find("<rect"), circle = ladder.find("<circle");
  ASSERT_NE(rect, std::string::npos);
  ASSERT_NE(circle, std::string::npos);
  const double x = attribute(ladder, "x", rect), y = attribute(ladder, "y", rect);
  const double w = attribute(ladder, "width", rect), h = attribute(ladder, "height", rect);
  EXPECT_NEAR(attribute(ladder, "cx", circle), x + w / 2, 1.0) << ladder;
  EXPECT_NEAR(attribute(ladder, "cy", circle), y + h / 2, 1.0) << ladder;
}

}  // namespace
}  // namespace blurmatch::estimation::diagnose

namespace blurmatch::estimation::diagnose {
namespace {

// The share of the excess chi2 a candidate removes, in words that cannot look
// contradictory beside its delta BIC.
// A high structure score whose effect the candidates reject is explained where
// it appears, not left to read as a contradiction.
TEST(DiagnoseReport, AHighScoreTheCandidatesRejectIsExplained) {
  DiagnoseResult r;
  r.model = {"defocus", "motion", "pixel_aperture", "photometry"};
  r.analysis.scores.sideCurvature = 9.0;    // suggests lens_distortion ...
  r.analysis.scores.levelVariation = 12.0;  // suggests vignetting, which is named
  r.analysis.scores.tailExcess = 1.0;       // nothing there
  CandidateResult lens;
  lens.effect = "lens_distortion", lens.deltaBic = 40.0, lens.excessRemoved = 0.01;
  CandidateResult vig;
  vig.effect = "vignetting", vig.deltaBic = -5000, vig.excessRemoved = 0.97;
  r.candidates = {vig, lens};
  r.verdict.missingEffect = "vignetting";
  const std::string table = section(htmlReport(r, "t"), "Structure in the residuals");
  ASSERT_FALSE(table.empty());
  EXPECT_NE(table.find("lens_distortion does not explain it (delta BIC 40"), std::string::npos) << table;
  EXPECT_NE(table.find("agrees with the verdict"), std::string::npos) << table;
  EXPECT_NE(table.find("no structure beyond a complete model"), std::string::npos) << table;
}

TEST(DiagnoseWording, TheExcessRemovedNeverReadsAsAContradiction) {
  CandidateResult c;
  c.excessRemoved = 0.621;
  c.deltaBic = -300;
  EXPECT_EQ(describeExcessRemoved(c), "removes 62.1 % of the excess chi2");
  c.excessRemoved = 1.002;
  EXPECT_EQ(describeExcessRemoved(c), "removes all of the excess chi2 (100.2 %: it fits a little noise too)");
  c.excessRemoved = 0;
  c.deltaBic = -120;
  EXPECT_NE(describeExcessRemoved(c).find("its gain is in the noise it predicts"), std::string::npos);
  c.deltaBic = 11;
  EXPECT_EQ(describeExcessRemoved(c), "removes none of the excess chi2 (it does not help here)");
}

// The trial's two contradictions: "removes none of the excess (the model's chi2
// had no excess ...)" beside a model at chi2/dof 24, and "removes 1238 %".
TEST(DiagnoseWording, NoExcessOnlyWithinTheNoiseBoundAndNoPercentageBeyondAll) {
  CandidateResult c;
  c.excessRemoved = 0, c.deltaBic = 11;
  const std::string at24 = describeExcessRemoved(c, 24.2, 70000);
  EXPECT_EQ(at24, "removes none of the excess chi2 (it does not help here)");
  EXPECT_EQ(at24.find("no excess"), std::string::npos);
  EXPECT_EQ(excessRemovedCell(c, 24.2, 70000), "none");
  // A model within what the noise explains for its pixels has nothing to remove.
  const std::string within = describeExcessRemoved(c, 1.005, 70000);
  EXPECT_NE(within.find("there was no excess chi2 to remove (the model's chi2/dof 1.005 is within what the noise "
                        "explains, 1.0"),
            std::string::npos)
      << within;
  EXPECT_EQ(excessRemovedCell(c, 1.005, 70000), "no excess");
  c.excessRemoved = 12.38, c.deltaBic = -3000;
  const std::string beyond = describeExcessRemoved(c, 1.2, 70000);
  EXPECT_EQ(beyond.find("1238"), std::string::npos) << beyond;
  EXPECT_EQ(beyond.rfind("removes all of the excess chi2", 0), 0u) << beyond;
  EXPECT_EQ(excessRemovedCell(c, 1.2, 70000), "all");
  c.excessRemoved = 1.002;
  EXPECT_EQ(excessRemovedCell(c, 1.2, 70000), "all (100 %)");
  c.excessRemoved = 0.621;
  EXPECT_EQ(excessRemovedCell(c, 1.2, 70000), "62.1 %");
}

// A high horizontal asymmetry beside a verdict that names a vocabulary effect
// and leaves nothing unexplained is not "outside the vocabulary"; it is where
// the residuals stay unexplained.
TEST(DiagnoseReport, TheStructureTableSaysOutsideTheVocabularyOnlyForUnexplainedResiduals) {
  DiagnoseResult r;
  r.analysis.scores.horizontalAsymmetry = 8.0;
  CandidateResult vig;
  vig.effect = "vignetting", vig.deltaBic = -5000, vig.excessRemoved = 0.97;
  r.candidates = {vig};
  r.verdict.missingEffect = "vignetting";
  std::string table = section(htmlReport(r, "t"), "Structure in the residuals");
  ASSERT_FALSE(table.empty());
  EXPECT_EQ(table.find("outside the vocabulary"), std::string::npos) << table;
  EXPECT_NE(table.find("left by the missing vignetting"), std::string::npos) << table;
  r.verdict.missingEffect.reset();
  table = section(htmlReport(r, "t"), "Structure in the residuals");
  EXPECT_EQ(table.find("outside the vocabulary"), std::string::npos) << table;
  r.verdict.unexplained = true;
  table = section(htmlReport(r, "t"), "Structure in the residuals");
  EXPECT_NE(table.find("structure outside the vocabulary"), std::string::npos) << table;
}

// Text from files (a frame's message quotes its path; the title is the session
// folder) reaches the page with its markup and its control characters escaped:
// an escape sequence is shown as text, not passed to whoever cats the file.
TEST(DiagnoseReport, TextFromFilesIsEscapedInThePage) {
  DiagnoseResult r;
  FrameDiagnosis f;
  f.index = 3;
  f.status = "fit_failed";
  f.message = "frames/\x1b[2J<b>x</b>\xc2\x9b.png: no such file";
  r.frames.push_back(f);
  const std::string page = htmlReport(r, "/data/\x1b]0;title\x07s");
  EXPECT_EQ(page.find('\x1b'), std::string::npos);
  EXPECT_EQ(page.find('\x07'), std::string::npos);
  EXPECT_EQ(page.find("\xc2\x9b"), std::string::npos);
  EXPECT_EQ(page.find("<b>x</b>"), std::string::npos);
  EXPECT_NE(page.find("frames/\\x1b[2J&lt;b&gt;x&lt;/b&gt;\\u009b.png"), std::string::npos) << section(page, "Frames");
  EXPECT_NE(page.find("/data/\\x1b]0;title\\x07s"), std::string::npos);
}

}  // namespace
}  // namespace blurmatch::estimation::diagnose

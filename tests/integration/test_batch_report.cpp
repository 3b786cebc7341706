// The batch's trend report as a lab would read it: a simulated rig whose focus
// drifts (r growing 0.05 px a day over 30 daily sessions) and whose response
// curve changes on day 17 (gamma 1.8 from then on). The drift is a trend of
// +0.05 px a day, the change is marked at day 17 with the effect diagnose named;
// checked in the HTML and in headless Chromium's DOM.
#include <cstdlib>
#include <filesystem>
#include <regex>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/integration/batch_support.h"
#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

using test::runBlurmatch;
using test::TempDir;
namespace fs = std::filesystem;

const std::string kRigScene = test::tinyBatchScene("rig2");

constexpr int kDays = 30;
constexpr int kChangeDay = 17;

TEST(BatchReport, FocusDriftAndAResponseChangeAsALabSeesThem) {
  TempDir dir("blurmatch-batch-report");
  test::writeText(dir / "rig2.yaml", kRigScene);
  std::string manifest = "steps: [estimate, diagnose]\ndiagnose: {candidate_frames: 1}\nscenes:\n";
  char buf[400];
  for (int d = 0; d < kDays; ++d) {
    std::snprintf(buf, sizeof buf,
                  "  - {scene: rig2.yaml, name: day%02d, rig: rig2, camera: cam0, set: {seed: %d, timing.start_ns: "
                  "%lld, \"frames[*].r_px\": %.2f%s}}\n",
                  d, 100 + d, 1765000000000000000LL + d * 86400LL * 1000000000LL, 1.0 + 0.05 * d,
                  d >= kChangeDay ? ", effects.response_curve.gamma: 1.8" : "");
    manifest += buf;
  }
  test::writeText(dir / "m.yaml", manifest);
  const auto r = runBlurmatch({"batch", (dir / "m.yaml").string(), "--out", (dir / "out").string(), "--jobs", "2"});
  ASSERT_EQ(r.exitCode, 0) << r.out << r.err;

  const auto summary = nlohmann::json::parse(test::readText(dir / "out" / "summary.json"));
  ASSERT_EQ(summary["ok"], kDays);
  for (const auto& row : summary["rows"]) {
    const int day = std::stoi(row["id"].get<std::string>().substr(3, 2));
    if (day < kChangeDay) {
      EXPECT_TRUE(row["named_effect"].is_null()) << row.dump();
      EXPECT_NEAR(row["r_median_px"].get<double>(), 1.0 + 0.05 * day, 0.05) << row.dump();
    } else {
      EXPECT_EQ(row["named_effect"], "response_curve") << row.dump();
      EXPECT_NEAR(row["fitted"]["response_curve.gamma"].get<double>(), 1.8, 0.15) << row.dump();
    }
  }

  const fs::path html = dir / "out" / "report" / "index.html";
  const std::string page = test::readText(html);
  EXPECT_EQ(page.find("http://"), page.find("http://www.w3.org/2000/svg"));  // nothing from the network
  EXPECT_EQ(page.find("https://"), std::string::npos);
  EXPECT_EQ(page.find("<script"), std::string::npos);
  // The drift: r's trend per day.
  std::smatch m;
  ASSERT_TRUE(std::regex_search(page, m, std::regex("id='trend-rig2-cam0-r'>([-+0-9.]+)<"))) << page.substr(0, 3000);
  EXPECT_NEAR(std::stod(m[1]), 0.05, 0.01) << m[1];
  // The change: the session where the named effect changed, with what it changed to.
  ASSERT_TRUE(std::regex_search(page, m, std::regex("id='changes-rig2-cam0-named'>([^<]*)<"))) << page.substr(0, 3000);
  EXPECT_NE(std::string(m[1]).find("day17-000"), std::string::npos) << m[1];
  EXPECT_NE(std::string(m[1]).find("none &rarr; response_curve"), std::string::npos) << m[1];
  // chi2/dof steps there too, and the drift itself is not a change.
  ASSERT_TRUE(std::regex_search(page, m, std::regex("id='changes-rig2-cam0-chi2'>([^<]*)<")));
  EXPECT_NE(std::string(m[1]).find("day17-000"), std::string::npos) << m[1];
  ASSERT_TRUE(std::regex_search(page, m, std::regex("id='changes-rig2-cam0-r_iqr'>([^<]*)<")));
  EXPECT_EQ(std::string(m[1]).find("day0"), std::string::npos) << m[1];

  if (std::system("command -v chromium > /dev/null 2>&1") != 0) GTEST_SKIP() << "chromium is not installed: the DOM check is skipped";
  TempDir profile("blurmatch-chromium");
  const auto dom = test::runProgram({"chromium", "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                                     "--no-first-run", "--disable-background-networking", "--disable-component-update",
                                     "--disable-sync", "--user-data-dir=" + profile.path().string(), "--dump-dom",
                                     "file://" + fs::absolute(html).string()});
  ASSERT_EQ(dom.exitCode, 0) << dom.err;
  EXPECT_NE(dom.out.find("id=\"group-rig2-cam0\""), std::string::npos) << dom.out.substr(0, 2000);
  EXPECT_NE(dom.out.find("none → response_curve"), std::string::npos) << dom.out.substr(0, 2000);
  // Plots drawn: one per quantity, the changed session marked in the chi2/dof plot.
  const size_t chi2 = dom.out.find("id=\"plot-rig2-cam0-chi2\"");
  ASSERT_NE(chi2, std::string::npos);
  const std::string chi2Plot = dom.out.substr(chi2, dom.out.find("</figure>", chi2) - chi2);
  EXPECT_NE(chi2Plot.find("class=\"point changed\" data-item=\"day17-000\""), std::string::npos) << chi2Plot.substr(0, 3000);
  EXPECT_NE(dom.out.find("id=\"plot-rig2-cam0-fit_response_curve_gamma\""), std::string::npos);
}

}  // namespace
}  // namespace blurmatch

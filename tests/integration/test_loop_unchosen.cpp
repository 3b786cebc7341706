// The model loop on cameras nobody chose: sessions from hw_sim (brute force, no
// code shared with the model) with effects the loop's own tests did not pick:
//  - an extra Gaussian of 0.9 px on nearly sharp frames (r 0.1 to 0.8 px),
//    where a quadrature over the Gaussian alone fitted sigma 3 % low and r's
//    intervals held the truth in no frame; with the model's own uncertainty
//    carried into r (r and the Gaussian trade off there), they hold it;
//  - the default scene with a response curve and a vignetting centred far from
//    the principal point, whose second step went unnamed from a start at the
//    principal point.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <regex>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

namespace fs = std::filesystem;
using test::readText;
using test::TempDir;
using test::writeText;

constexpr const char* kSharpGaussian = R"(name: sharp_gauss
seed: 4242
camera: {width: 640, height: 480, fx: 800.0, fy: 800.0, cx: 319.5, cy: 239.5, bit_depth: 8}
marker: {size_m: 0.10, id: 7}
effects: {gaussian_blur: {sigma_px: 0.9}}
frames:
  - {r_px: 0.1, l_px: 0.0, theta_rad: 0.0, rvec: [3.1416, 0, 0],    tvec: [0.00, 0.00, 0.60], exposure_us: 8000}
  - {r_px: 0.2, l_px: 0.3, theta_rad: 0.5, rvec: [3.1416, 0, 0.2],  tvec: [0.01, 0.00, 0.60], exposure_us: 8000}
  - {r_px: 0.3, l_px: 0.0, theta_rad: 0.0, rvec: [3.0, -0.2, 0.0],  tvec: [0.02, 0.01, 0.65], exposure_us: 8000}
  - {r_px: 0.4, l_px: 0.5, theta_rad: 1.2, rvec: [3.1, 0, 0.5],     tvec: [-0.03, 0.0, 0.62], exposure_us: 8000}
  - {r_px: 0.5, l_px: 0.0, theta_rad: 0.0, rvec: [3.1416, 0.1, 0],  tvec: [0.00, 0.02, 0.60], exposure_us: 8000}
  - {r_px: 0.6, l_px: 0.4, theta_rad: 2.0, rvec: [2.9, 0.1, 0.0],   tvec: [0.02, -0.02, 0.62], exposure_us: 8000}
  - {r_px: 0.7, l_px: 0.0, theta_rad: 0.0, rvec: [3.0, -0.25, 0.1], tvec: [0.01, 0.00, 0.60], exposure_us: 8000}
  - {r_px: 0.8, l_px: 0.2, theta_rad: 0.3, rvec: [3.1, 0.3, 0.2],   tvec: [0.00, 0.01, 0.63], exposure_us: 8000}
)";

TEST(LoopOnUnchosenCameras, AnExtraGaussianOnSharpFramesIsFittedWithoutBias) {
  TempDir tmp("blurmatch-loop-gauss");
  writeText(tmp / "scene.yaml", kSharpGaussian);
  auto sim = test::runBlurmatch({"simulate", "--scene", (tmp / "scene.yaml").string(), "--out", (tmp / "s").string()});
  ASSERT_EQ(sim.exitCode, 0) << sim.err;
  auto d = test::runBlurmatch({"diagnose", (tmp / "s").string(), "--effects", "+gaussian_blur", "--no-candidates",
                               "--json", (tmp / "d.json").string(), "--save-model", (tmp / "m.yaml").string()});
  ASSERT_EQ(d.exitCode, 0) << d.err;
  const auto j = nlohmann::json::parse(readText(tmp / "d.json"));
  ASSERT_TRUE(j["params"].contains("gaussian_blur")) << d.out;
  const double sigma = j["params"]["gaussian_blur"]["sigma_px"].get<double>();
  const double sd = j["params"]["gaussian_blur"]["sigma_px_sigma"].get<double>();
  ASSERT_GT(sd, 0) << d.out;
  // Within 1 % of the truth and within 4 of its own sigmas (it was 0.866 +- 0.0023, 15 sigmas low).
  EXPECT_NEAR(sigma, 0.9, 0.009) << d.out;
  EXPECT_LT(std::abs(sigma - 0.9) / sd, 4.0) << sigma << " +- " << sd;
  // With the model, r and l come back to the defocus and motion alone.
  auto e = test::runBlurmatch({"estimate", (tmp / "s").string(), "--model", (tmp / "m.yaml").string(), "--json",
                               (tmp / "e.json").string()});
  ASSERT_EQ(e.exitCode, 0) << e.err;
  const auto est = nlohmann::json::parse(readText(tmp / "e.json"));
  std::vector<std::string> truth;
  {
    std::string t = readText(tmp / "s/truth.jsonl");
    for (size_t at = 0, nl; (nl = t.find('\n', at)) != std::string::npos; at = nl + 1) truth.push_back(t.substr(at, nl - at));
  }
  ASSERT_EQ(est["frames"].size(), truth.size());
  EXPECT_CONTAINS(e.err, "its uncertainty is carried into r, l and theta (gaussian_blur.sigma_px +- ");
  std::vector<double> errR;
  int rHeld = 0;
  std::string misses;
  for (size_t i = 0; i < truth.size(); ++i) {
    const auto t = nlohmann::json::parse(truth[i]);
    const auto& f = est["frames"][i];
    ASSERT_EQ(f.value("status", ""), "ok") << f.dump();
    const double tr = t["r_px"].get<double>();
    errR.push_back(std::abs(f["psf"]["r_px"].get<double>() - tr));
    // r's 95 % interval, with the model's share (sd_model, and the shift one
    // sigma of sigma_px gives r: r and the Gaussian trade off).
    const auto& iv = f["psf"]["interval95"]["r_px"];
    ASSERT_TRUE(iv.is_array()) << f.dump();
    const bool held = iv[0].get<double>() <= tr && tr <= iv[1].get<double>();
    rHeld += held ? 1 : 0;
    if (!held) misses += " frame " + std::to_string(i) + " r " + std::to_string(tr) + " not in " + iv.dump() + ";";
    ASSERT_TRUE(f["psf"].contains("sd_model")) << f.dump();
    EXPECT_GT(f["psf"]["sd_model"]["r_px"].get<double>(), 0.0) << f.dump();
    ASSERT_EQ(f["psf"]["model_shifts"].size(), 1u) << f.dump();
    EXPECT_EQ(f["psf"]["model_shifts"][0]["parameter"], "gaussian_blur.sigma_px");
    // More Gaussian, less disk.
    EXPECT_LT(f["psf"]["model_shifts"][0]["r_px"].get<double>(), 0.0) << f.dump();
  }
  std::sort(errR.begin(), errR.end());
  EXPECT_LT(errR[errR.size() / 2], 0.06) << "median |r error| with the model";
  // The model's 0.2 % uncertainty in sigma moves r by a few hundredths of a
  // pixel where r is small (sd_model 0.01 to 0.17 px here). r's intervals
  // held the truth in none of the 8 frames before the session fit's Gaussian
  // was fixed; now in 6: the two misses (r 0.3 and 0.7, tilted, without
  // motion, where the fit puts 0.25 to 0.39 px of motion and r low) are the
  // same with the true sigma 0.9 in the model, so they are the frame fit's
  // own, not the model's uncertainty (docs/camera-model.md).
  EXPECT_GE(rHeld, 6) << misses;

  // A model file without the sigmas (written before they were kept): the old
  // intervals, no share of the model, and a note saying so.
  std::string text = readText(tmp / "m.yaml");
  text = std::regex_replace(text, std::regex(", sigma_px_sigma: [^,}]+"), "");
  ASSERT_EQ(text.find("sigma_px_sigma"), std::string::npos) << text;
  writeText(tmp / "m-old.yaml", text);
  auto old = test::runBlurmatch({"estimate", (tmp / "s").string(), "--model", (tmp / "m-old.yaml").string(), "--json",
                                 (tmp / "e-old.json").string()});
  ASSERT_EQ(old.exitCode, 0) << old.err;
  EXPECT_CONTAINS(old.err, "no sigma for gaussian_blur.sigma_px");
  const auto estOld = nlohmann::json::parse(readText(tmp / "e-old.json"));
  ASSERT_EQ(estOld["frames"].size(), est["frames"].size());
  for (size_t i = 0; i < est["frames"].size(); ++i) {
    const auto& a = estOld["frames"][i]["psf"];
    const auto& b = est["frames"][i]["psf"];
    EXPECT_FALSE(a.contains("sd_model")) << a.dump();
    EXPECT_EQ(a["r_px"].get<double>(), b["r_px"].get<double>()) << "the estimate itself does not change";
    // The model's share only widens the interval.
    EXPECT_LE(b["interval95"]["r_px"][0].get<double>(), a["interval95"]["r_px"][0].get<double>());
    EXPECT_GE(b["interval95"]["r_px"][1].get<double>(), a["interval95"]["r_px"][1].get<double>());
  }
}

TEST(LoopOnUnchosenCameras, AnOffCentreVignettingBehindAResponseCurveIsNamedInTheSecondStep) {
  TempDir tmp("blurmatch-loop-vign");
  std::string scene = readText(test::sourceDir() / "config/scenes/default.yaml");
  const size_t at = scene.find("timing:");
  ASSERT_NE(at, std::string::npos);
  scene.insert(at, "effects: {response_curve: {gamma: 2.0}, vignetting: {k1: -0.4, cx: 460, cy: 330}}\n");
  writeText(tmp / "scene.yaml", scene);
  auto sim = test::runBlurmatch({"simulate", "--scene", (tmp / "scene.yaml").string(), "--out", (tmp / "s").string()});
  ASSERT_EQ(sim.exitCode, 0) << sim.err;
  auto first = test::runBlurmatch({"diagnose", (tmp / "s").string()});
  ASSERT_EQ(first.exitCode, 0) << first.err;
  EXPECT_CONTAINS(first.out, "verdict: missing effect response_curve");
  auto second = test::runBlurmatch({"diagnose", (tmp / "s").string(), "--effects", "+response_curve"});
  ASSERT_EQ(second.exitCode, 0) << second.err;
  EXPECT_CONTAINS(second.out, "verdict: missing effect vignetting");
  auto third = test::runBlurmatch({"diagnose", (tmp / "s").string(), "--effects", "+response_curve,+vignetting",
                                   "--no-candidates", "--json", (tmp / "d.json").string()});
  ASSERT_EQ(third.exitCode, 0) << third.err;
  const auto j = nlohmann::json::parse(readText(tmp / "d.json"));
  EXPECT_LT(j["chi2_dof"].get<double>(), 1.05) << third.out;
}

}  // namespace
}  // namespace blurmatch

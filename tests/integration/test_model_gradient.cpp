// A camera whose focus plane is in front of a tilted marker (defocus_gradient:
// r varies with the depth across the marker): hw_sim renders it by brute force
// (each source pixel's kernel of its own radius; no code shared with the
// estimator), `diagnose --effects +defocus_gradient --save-model` learns the
// focus, and `estimate --model` fits each profile's r as r_centre times the
// model's scale at its edge point's depth. Without the gradient applied (as
// estimate did before, and does with no model) the uneven widths leak into l
// (a frame without motion reads l 0.35 px); with it r and l come back.
#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

namespace fs = std::filesystem;
using test::runBlurmatch;
using test::TempDir;

// Tilted by 25 to 32 degrees at 0.58 to 0.64 m, the lens focused at 0.565 m:
// r changes by about a third across the disk.
const char* kScene = R"(name: gradient_loop
seed: 5151
camera: {width: 640, height: 480, fx: 800.0, fy: 800.0, cx: 319.5, cy: 239.5, distortion: [0, 0, 0, 0, 0], bit_depth: 8}
marker: {size_m: 0.10, id: 7, ink_albedo: 0.05, paper_albedo: 0.85, background_albedo: 0.30}
illumination: {paper_electrons: 6000, reference_exposure_us: 8000}
noise: {enabled: true, full_well_e: 10000, read_noise_e: 5.0}
effects: {defocus_gradient: {focus_m: 0.565}}
frames:
  - {r_px: 2.0, l_px: 0.5, theta_rad: 0.3, rvec: [2.6, 0.0, 0.1], tvec: [-0.04, -0.03, 0.60], exposure_us: 8000}
  - {r_px: 2.5, l_px: 1.0, theta_rad: 1.0, rvec: [3.1, 0.5, 0.3], tvec: [0.04, -0.03, 0.62], exposure_us: 8000}
  - {r_px: 1.5, l_px: 2.0, theta_rad: 2.0, rvec: [2.7, -0.3, 0.0], tvec: [0.04, 0.03, 0.58], exposure_us: 8000}
  - {r_px: 3.0, l_px: 1.5, theta_rad: 0.6, rvec: [3.0, -0.5, 0.6], tvec: [-0.04, 0.03, 0.64], exposure_us: 8000}
  - {r_px: 2.0, l_px: 2.5, theta_rad: 2.6, rvec: [2.65, 0.3, 1.0], tvec: [0.0, 0.0, 0.60], exposure_us: 8000}
  - {r_px: 2.5, l_px: 0.8, theta_rad: 2.9, rvec: [2.75, 0.35, -0.3], tvec: [0.02, -0.02, 0.62], exposure_us: 8000}
)";

struct Errors {
  double meanR = 0, meanL = 0, worstL = 0;
  int frames = 0;
};

Errors errors(const fs::path& estimate, const fs::path& session) {
  const auto e = nlohmann::json::parse(test::readText(estimate));
  std::vector<nlohmann::json> truth;
  std::istringstream lines(test::readText(session / "truth.jsonl"));
  for (std::string line; std::getline(lines, line);)
    if (!line.empty()) truth.push_back(nlohmann::json::parse(line));
  Errors out;
  for (const auto& f : e["frames"]) {
    EXPECT_EQ(f["status"], "ok") << f.dump();
    if (f["status"] != "ok") continue;
    const auto& t = truth.at(f["index"].get<size_t>());
    const double er = std::abs(f["psf"]["r_px"].get<double>() - t["r_px"].get<double>());
    const double el = std::abs(f["psf"]["l_px"].get<double>() - t["l_px"].get<double>());
    out.meanR += er, out.meanL += el, out.worstL = std::max(out.worstL, el);
    ++out.frames;
  }
  if (out.frames) out.meanR /= out.frames, out.meanL /= out.frames;
  return out;
}

TEST(ModelGradient, EstimateAppliesTheFocusPlaneAcrossATiltedMarker) {
  TempDir dir("model-gradient");
  test::writeText(dir / "scene.yaml", kScene);
  const std::string s = (dir / "s").string(), m = (dir / "camera.yaml").string();
  auto r = runBlurmatch({"simulate", "--scene", (dir / "scene.yaml").string(), "--out", s});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  r = runBlurmatch({"estimate", s, "--json", (dir / "plain.json").string()});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  r = runBlurmatch({"diagnose", s, "--effects", "+defocus_gradient", "--no-candidates", "--save-model", m});
  ASSERT_EQ(r.exitCode, 0) << r.out << r.err;
  const std::string model = test::readText(m);
  ASSERT_NE(model.find("defocus_gradient"), std::string::npos) << model;
  r = runBlurmatch({"estimate", s, "--model", m, "--json", (dir / "model.json").string()});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_NE(r.err.find("defocus_gradient focus_m"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("not applied"), std::string::npos) << r.err;
  const Errors plain = errors(dir / "plain.json", s), withModel = errors(dir / "model.json", s);
  std::printf("defocus_gradient on a tilted marker: mean |error| r %.4f -> %.4f px, l %.4f -> %.4f px (worst l %.3f -> "
              "%.3f px)\n",
              plain.meanR, withModel.meanR, plain.meanL, withModel.meanL, plain.worstL, withModel.worstL);
  ASSERT_EQ(plain.frames, 6);
  ASSERT_EQ(withModel.frames, 6);
  // Without the gradient the widths' spread across the disk is read as motion.
  EXPECT_GT(plain.worstL, 0.15);
  EXPECT_LT(withModel.meanL, 0.5 * plain.meanL);
  EXPECT_LT(withModel.worstL, 0.1);
  EXPECT_LT(withModel.meanR, plain.meanR);
}

// Where the gradient cannot be applied (the paper family fits one width per
// profile, not a PSF), each frame's message says so: it is never dropped silently.
TEST(ModelGradient, WhereItCannotBeAppliedEachFrameSaysSo) {
  TempDir dir("model-gradient-nodepth");
  std::string scene = kScene;
  // Two frames are enough here.
  scene = scene.substr(0, scene.find("  - {r_px: 1.5"));
  test::writeText(dir / "scene.yaml", scene);
  const std::string s = (dir / "s").string();
  auto r = runBlurmatch({"simulate", "--scene", (dir / "scene.yaml").string(), "--out", s});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  r = runBlurmatch({"diagnose", s, "--effects", "+defocus_gradient", "--no-candidates", "--save-model",
                    (dir / "camera.yaml").string()});
  ASSERT_EQ(r.exitCode, 0) << r.out << r.err;
  r = runBlurmatch({"estimate", s, "--model", (dir / "camera.yaml").string(), "--psf", "paper", "--json", "-"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const auto e = nlohmann::json::parse(r.out);
  ASSERT_EQ(e["frames"].size(), 2u);
  for (const auto& f : e["frames"])
    EXPECT_NE(f["message"].get<std::string>().find("defocus_gradient not applied"), std::string::npos) << f.dump();
  // composite estimates with the gradient and draws the twin with the centre's
  // r: each composited frame says so (stderr and composite.json).
  r = runBlurmatch({"composite", s, "--model", (dir / "camera.yaml").string(), "--object", "twin", "--cpu", "--out",
                    (dir / "c").string()});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_NE(r.err.find("defocus_gradient: the object is drawn with r at the marker centre"), std::string::npos) << r.err;
  const auto index = nlohmann::json::parse(test::readText(dir / "c" / "composite.json"));
  int noted = 0;
  for (const auto& f : index["frames"])
    if (f.value("result", "") == "composited") {
      ++noted;
      EXPECT_NE(f.value("note", "").find("defocus_gradient"), std::string::npos) << f.dump();
    }
  EXPECT_EQ(noted, 2);
}

}  // namespace
}  // namespace blurmatch

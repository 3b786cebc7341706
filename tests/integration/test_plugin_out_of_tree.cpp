// A user's own effect without rebuilding blurmatch, as a
// user does it: `cmake --install` puts blurmatch, the effect headers and the
// CMake package in a prefix; a project outside the source tree builds the
// tutorial's sensor_crosstalk as a shared library with find_package(blurmatch);
// the installed blurmatch loads it with --plugin and fits it. The plugin is
// examples/sensor_crosstalk_plugin/, copied out of the tree. A plugin built
// against another blurmatch, and a library that is no plugin, are refused with
// a message saying why. docs/tutorial-add-an-effect.md walks through this file.
//
// The toy effect (tests/integration/plugin_toy/, one file: a model side and a
// simulator side) is an effect no file of blurmatch names: the installed
// blurmatch renders it with `simulate --plugin`, `diagnose --plugin` names it as
// the missing effect and fits it back, `--save-model` keeps it, and `estimate
// --plugin --model` and `composite --plugin --model` apply its taps: the
// estimate comes back to the clean camera's accuracy, against hw_sim's truth.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "session/session.h"
#include "tests/support/accuracy.h"
#include "tests/support/plugin_support.h"
#include "tests/support/scenes.h"
#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

namespace fs = std::filesystem;
using test::buildPlugin;
using test::runProgram;
using test::TempDir;

// A library that says it was built against another blurmatch (its tag, as
// BLURMATCH_PLUGIN_EFFECT writes it), with a constructor that must never run.
constexpr const char* kOtherVersion = R"(#include <cstdio>
extern "C" __attribute__((visibility("default"), used)) const char blurmatch_plugin_tag[] =
    "blurmatch-plugin-built-against:0.0.1/effect-abi-1";
extern "C" const char* blurmatch_plugin_built_against() { return "0.0.1/effect-abi-1"; }
extern "C" bool blurmatch_plugin_register() { return true; }
__attribute__((constructor)) static void ran() { std::fputs("THE PLUGIN'S CONSTRUCTOR RAN\n", stderr); }
)";

// The crosstalk scene: three frames with the example's effect in them.
std::string scene() { return test::crosstalkScene("crosstalk", "{sensor_crosstalk: {fraction: 0.3}}"); }

// The model loop's scene (tests/support/scenes.h) with `effects` hidden in it.
std::string loopScene(const std::string& effects) { return test::modelLoopScene("taps_loop", effects); }

using test::Accuracy;

// An estimate JSON against the session's truth.jsonl: median |r error|, |l error|
// (tests/support/accuracy.h).
Accuracy accuracy(const fs::path& estimate, const fs::path& session) {
  return test::truthAccuracy(estimate, session, /*withDistance=*/false);
}

// The bounds of expectBackToTheCleanCamera. Measured (docs/tutorial-add-an-effect.md,
// section 6), the median errors with the model are 0.47 (r) and 0.68 (l) of the clean
// camera's for vertical_crosstalk, 1.26 and 1.08 for sensor_crosstalk: undoing a leak of 0.3
// amplifies white noise's sigma by up to 1 / sqrt(1 - 2 f) = 1.58, which the blur and the
// profiles' averaging along the edge mostly remove; an 8-frame median moves by tens of
// percent with the noise. Without the model the errors are 8.6 and 15.6 times those with it.
constexpr double kBackToCleanFactor = 1.5, kWithoutModelFactor = 3.0;

std::ostream& operator<<(std::ostream& o, const Accuracy& a) {
  return o << "median |r err| " << a.medianR << " px, |l err| " << a.medianL << " px (" << a.frames << " frames)";
}

// blurmatch installed once for the suite, as a user installs it.
class PluginOutOfTree : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    installDir_ = std::make_unique<TempDir>("blurmatch-plugin-prefix");
    test::installBlurmatch(prefix());
  }
  static void TearDownTestSuite() { installDir_.reset(); }
  static fs::path prefix() { return installDir_->path() / "prefix"; }
  static std::unique_ptr<TempDir> installDir_;
};
std::unique_ptr<TempDir> PluginOutOfTree::installDir_;

// The model loop with a plugin's effect: the loop scene with `name` hidden in
// it (fraction 0.3) and without. `diagnose --plugin P --effects +name
// --save-model M` on the first; then `estimate --plugin P --model M` on it
// comes back to the accuracy of a plain estimate of the second (the clean
// camera), where a plain estimate of the first is clearly worse. Returns the
// session and M.
std::pair<std::string, std::string> expectBackToTheCleanCamera(const std::string& blurmatch, const std::string& plugin,
                                                               const fs::path& dir, const std::string& name) {
  const std::string effects = "{" + name + ": {fraction: 0.3}}";
  test::writeText(dir / (name + "-hidden.yaml"), loopScene(effects));
  test::writeText(dir / (name + "-clean.yaml"), loopScene("{}"));
  const fs::path hidden = dir / (name + "-hidden"), clean = dir / (name + "-clean");
  const std::string model = (dir / (name + "-camera.yaml")).string();
  test::mustRun({blurmatch, "simulate", "--scene", (dir / (name + "-hidden.yaml")).string(), "--out", hidden.string(),
        "--plugin", plugin});
  test::mustRun({blurmatch, "simulate", "--scene", (dir / (name + "-clean.yaml")).string(), "--out", clean.string()});
  auto r = test::mustRun({blurmatch, "diagnose", hidden.string(), "--plugin", plugin, "--effects", "+" + name,
                 "--no-candidates", "--save-model", model});
  std::cout << r.out;
  EXPECT_NE(test::readText(model).find("  " + name + ": {fraction: "), std::string::npos) << test::readText(model);
  test::mustRun({blurmatch, "estimate", clean.string(), "--json", (dir / (name + "-clean.json")).string()});
  test::mustRun({blurmatch, "estimate", hidden.string(), "--json", (dir / (name + "-plain.json")).string()});
  r = test::mustRun({blurmatch, "estimate", hidden.string(), "--plugin", plugin, "--model", model, "--json",
            (dir / (name + "-model.json")).string()});
  EXPECT_NE(r.err.find("camera model " + model + ": " + name + " fraction "), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("not applied"), std::string::npos) << r.err;
  const Accuracy cleanAcc = accuracy(dir / (name + "-clean.json"), clean);
  const Accuracy plain = accuracy(dir / (name + "-plain.json"), hidden);
  const Accuracy with = accuracy(dir / (name + "-model.json"), hidden);
  std::cout << name << ": clean camera " << cleanAcc << "; " << effects << " without the model " << plain
            << "; with it " << with << "\n";
  EXPECT_EQ(cleanAcc.frames, 8);
  EXPECT_EQ(plain.frames, 8);
  EXPECT_EQ(with.frames, 8);
  // Back to the clean camera's accuracy ...
  EXPECT_LE(with.medianR, kBackToCleanFactor * cleanAcc.medianR) << name;
  EXPECT_LE(with.medianL, kBackToCleanFactor * cleanAcc.medianL) << name;
  // ... where without the model the hidden mix costs clearly more.
  EXPECT_GE(std::max(plain.medianR, plain.medianL), kWithoutModelFactor * std::max(with.medianR, with.medianL)) << name;
  return {hidden.string(), model};
}

TEST_F(PluginOutOfTree, BuiltAgainstTheInstalledPackageAndLoadedWithPlugin) {
  TempDir dir("blurmatch-plugin");
  const fs::path prefix = PluginOutOfTree::prefix();
  const std::string blurmatch = (prefix / "bin" / "blurmatch").string();
  ASSERT_TRUE(fs::exists(blurmatch));
  ASSERT_TRUE(fs::exists(prefix / "lib/cmake/blurmatch/blurmatchConfig.cmake"));
  ASSERT_TRUE(fs::exists(prefix / "include/blurmatch/estimation/model/plugin.h"));
  ASSERT_TRUE(fs::exists(prefix / "include/blurmatch/hw_sim/effects/sim_effect.h"));

  // The example as a user takes it: the folder copied out of the tree.
  const std::string plugin =
      buildPlugin(test::sourceDir() / "examples" / "sensor_crosstalk_plugin", dir.path(), prefix, "sensor_crosstalk.so");
  ASSERT_TRUE(fs::exists(plugin));

  test::writeText(dir / "scene.yaml", scene());
  const std::string s = (dir / "s").string();
  // hw_sim renders its own sensor_crosstalk; the example has no simulator side, which simulate says.
  auto sim = test::mustRun({blurmatch, "simulate", "--scene", (dir / "scene.yaml").string(), "--out", s, "--plugin", plugin});
  EXPECT_NE(sim.err.find("has no simulator side"), std::string::npos) << sim.err;

  // Without the plugin the effect is not known.
  auto r = runProgram({blurmatch, "diagnose", s, "--effects", "+sensor_crosstalk", "--no-candidates"});
  EXPECT_EQ(r.exitCode, 2) << r.out << r.err;
  EXPECT_NE(r.err.find("sensor_crosstalk"), std::string::npos) << r.err;

  // With it, it is fitted and the error falls.
  r = test::mustRun({blurmatch, "diagnose", s, "--plugin", plugin, "--json", (dir / "before.json").string(), "--no-candidates"});
  const std::string m = (dir / "camera.yaml").string();
  r = test::mustRun({blurmatch, "diagnose", s, "--plugin", plugin, "--effects", "+sensor_crosstalk", "--no-candidates",
            "--json", (dir / "after.json").string(), "--save-model", m});
  std::cout << r.out;
  const auto before = nlohmann::json::parse(test::readText(dir / "before.json"));
  const auto after = nlohmann::json::parse(test::readText(dir / "after.json"));
  const double f = after["params"]["sensor_crosstalk"]["fraction"].get<double>();
  std::cout << "plugin sensor_crosstalk: fraction " << f << " (hw_sim rendered 0.3); chi2/dof "
            << before["chi2_dof"] << " -> " << after["chi2_dof"] << "\n";
  EXPECT_NEAR(f, 0.3, 0.05);
  EXPECT_LE(after["chi2_dof"].get<double>(), 1.1);
  EXPECT_LT(after["chi2_dof"].get<double>(), before["chi2_dof"].get<double>());
  // The other verbs take it too.
  test::mustRun({blurmatch, "estimate", s, "--plugin", plugin, "--json", (dir / "e.json").string()});
  test::mustRun({blurmatch, "composite", s, "--plugin", plugin, "--object", "twin", "--cpu", "--out", (dir / "c").string()});
  // The camera model keeps the plugin's effect, and the verbs apply it through
  // its hooks like a built-in one: its taps are undone by the estimate, and
  // the estimate comes back to the clean camera's accuracy.
  EXPECT_NE(test::readText(m).find("sensor_crosstalk"), std::string::npos) << test::readText(m);
  r = test::mustRun({blurmatch, "estimate", s, "--plugin", plugin, "--model", m, "--json", (dir / "em.json").string()});
  EXPECT_NE(r.err.find("camera model " + m + ": sensor_crosstalk fraction "), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("not applied"), std::string::npos) << r.err;
  expectBackToTheCleanCamera(blurmatch, plugin, dir.path(), "sensor_crosstalk");
  r = runProgram({blurmatch, "estimate", s, "--model", m, "--json", (dir / "em2.json").string()});
  EXPECT_EQ(r.exitCode, 2) << "without the plugin its effect is unknown: " << r.err;
  EXPECT_NE(r.err.find("sensor_crosstalk"), std::string::npos) << r.err;

  // Built against another blurmatch: refused, saying which.
  test::writeText(dir / "other.cpp", kOtherVersion);
  test::mustRun({"c++", "-shared", "-fPIC", "-o", (dir / "other.so").string(), (dir / "other.cpp").string()});
  r = runProgram({blurmatch, "diagnose", s, "--plugin", (dir / "other.so").string()});
  EXPECT_EQ(r.exitCode, 2);
  EXPECT_NE(r.err.find("built against blurmatch 0.0.1/effect-abi-1, this is blurmatch "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("rebuild the plugin"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("CONSTRUCTOR RAN"), std::string::npos) << "the version is checked before its code runs: " << r.err;
  // A shared library that is no plugin, and a file that is no library.
  test::writeText(dir / "none.cpp", "extern \"C\" int nothing() { return 0; }\n");
  test::mustRun({"c++", "-shared", "-fPIC", "-o", (dir / "none.so").string(), (dir / "none.cpp").string()});
  r = runProgram({blurmatch, "estimate", s, "--plugin", (dir / "none.so").string()});
  EXPECT_EQ(r.exitCode, 2);
  EXPECT_NE(r.err.find("not a blurmatch plugin"), std::string::npos) << r.err;
  r = runProgram({blurmatch, "estimate", s, "--plugin", (dir / "scene.yaml").string()});
  EXPECT_EQ(r.exitCode, 2);
  EXPECT_NE(r.err.find("cannot be loaded as a plugin"), std::string::npos) << r.err;
}

// The toy's scene: the crosstalk scene's frames with charge leaking down instead.
std::string toyScene(double fraction) {
  return test::crosstalkScene("crosstalk", "{vertical_crosstalk: {fraction: " + std::to_string(fraction) + "}}");
}

TEST_F(PluginOutOfTree, ToyEffectWithBothSidesIsRenderedNamedAndFitted) {
  TempDir dir("blurmatch-toy");
  const std::string blurmatch = (prefix() / "bin" / "blurmatch").string();
  const std::string plugin = buildPlugin(test::sourceDir() / "tests" / "integration" / "plugin_toy", dir.path(),
                                         prefix(), "vertical_crosstalk.so");
  ASSERT_TRUE(fs::exists(plugin));
  test::writeText(dir / "toy.yaml", toyScene(0.3));
  test::writeText(dir / "neutral.yaml", toyScene(0.0));

  // Without the plugin hw_sim does not know the effect, and says so naming it.
  auto r = runProgram({blurmatch, "simulate", "--scene", (dir / "toy.yaml").string(), "--out", (dir / "no").string()});
  EXPECT_EQ(r.exitCode, 2) << r.out << r.err;
  EXPECT_NE(r.err.find("effects.vertical_crosstalk: unknown effect"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "no"));

  // simulate --plugin renders it: truth.jsonl records it, and the frames differ
  // from the same scene at the effect's neutral value only by the leak.
  const std::string s = (dir / "s").string(), n = (dir / "n").string();
  test::mustRun({blurmatch, "simulate", "--scene", (dir / "toy.yaml").string(), "--out", s, "--plugin", plugin});
  test::mustRun({blurmatch, "simulate", "--scene", (dir / "neutral.yaml").string(), "--out", n, "--plugin", plugin,
        "--no-noise"});
  std::ifstream truth(dir / "s" / "truth.jsonl");
  std::string line;
  ASSERT_TRUE(std::getline(truth, line));
  const auto t0 = nlohmann::json::parse(line);
  EXPECT_DOUBLE_EQ(t0["effects"]["vertical_crosstalk"]["fraction"].get<double>(), 0.3) << line;
  test::mustRun({blurmatch, "simulate", "--scene", (dir / "toy.yaml").string(), "--out", (dir / "m").string(), "--plugin",
        plugin, "--no-noise"});
  auto firstFrame = [](const fs::path& session) {
    auto reader = session::SessionReader::open(session);
    EXPECT_TRUE(reader.hasValue()) << session;
    if (!reader || reader->frames().empty()) return cv::Mat();
    auto img = reader->loadImage(reader->frames().front());
    return img ? *img : cv::Mat();
  };
  const cv::Mat leak = firstFrame(dir / "m"), none = firstFrame(dir / "n");
  // truth.jsonl carries the plugin's effect generically: a replay with the
  // plugin re-renders the frame bit for bit.
  test::mustRun({blurmatch, "simulate", "--replay", (dir / "m").string(), "--out", (dir / "again").string(), "--plugin",
        plugin, "--no-noise"});
  const cv::Mat again = firstFrame(dir / "again");
  ASSERT_FALSE(again.empty());
  EXPECT_EQ(cv::countNonZero(again != leak), 0) << "the replay differs";
  ASSERT_FALSE(leak.empty());
  ASSERT_FALSE(none.empty());
  // The leak changes the pixels near the marker's edges (the model side,
  // with its own formula, then fits the fraction back below).
  cv::Mat diff;
  cv::absdiff(leak, none, diff);
  EXPECT_GT(cv::countNonZero(diff), 500);

  // diagnose --plugin names it as the missing effect; its fit brings the
  // fraction back and chi2/dof within the noise's bound.
  r = test::mustRun({blurmatch, "diagnose", s, "--plugin", plugin, "--json", (dir / "named.json").string()});
  std::cout << r.out;
  const auto named = nlohmann::json::parse(test::readText(dir / "named.json"));
  ASSERT_TRUE(named["verdict"]["missing_effect"].is_string()) << named["verdict"].dump();
  EXPECT_EQ(named["verdict"]["missing_effect"].get<std::string>(), "vertical_crosstalk") << named["verdict"].dump();
  ASSERT_TRUE(named["candidates"].is_array() && !named["candidates"].empty()) << named.dump();
  const auto& best = named["candidates"][0];
  ASSERT_EQ(best["effect"], "vertical_crosstalk") << best.dump();
  const double f = best["params"]["fraction"].get<double>();
  std::cout << "toy vertical_crosstalk: named " << named["verdict"]["missing_effect"] << "; chi2/dof "
            << named["chi2_dof"] << " -> " << best["chi2_dof_after"] << ", fraction " << f
            << " (hw_sim rendered 0.3)\n";
  EXPECT_NEAR(f, 0.3, 0.05);
  EXPECT_LE(best["chi2_dof_after"].get<double>(), 1.1);
  EXPECT_LT(best["chi2_dof_after"].get<double>(), named["chi2_dof"].get<double>());

  // The verdict's next step, as a user takes it (on the loop's 8 frames of the
  // same camera): the effect added, the model saved. estimate and composite
  // then apply its taps like a built-in effect's.
  EXPECT_NE(r.out.find("next: blurmatch diagnose " + s + " --effects +vertical_crosstalk --save-model"),
            std::string::npos)
      << r.out;
  const auto [hidden, m] = expectBackToTheCleanCamera(blurmatch, plugin, dir.path(), "vertical_crosstalk");
  r = runProgram({blurmatch, "estimate", hidden, "--model", m, "--json", (dir / "nop.json").string()});
  EXPECT_EQ(r.exitCode, 2) << "without the plugin its effect is unknown: " << r.err;
  EXPECT_NE(r.err.find("vertical_crosstalk"), std::string::npos) << r.err;
  r = test::mustRun({blurmatch, "composite", hidden, "--plugin", plugin, "--model", m, "--object", "twin", "--cpu", "--out",
            (dir / "c").string()});
  std::cout << r.out << r.err;
  EXPECT_NE(r.out.find("composited 8 of 8 frames"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(", vertical_crosstalk fraction "), std::string::npos) << r.out;
  EXPECT_EQ((r.out + r.err).find("not applied"), std::string::npos) << r.out << r.err;
  // A leak the verbs cannot undo is refused, naming the effect and its parameter.
  std::string half = test::readText(m);
  const size_t at = half.find("vertical_crosstalk: {fraction: ") + std::string("vertical_crosstalk: {fraction: ").size();
  half.replace(at, half.find(',', at) - at, "0.5");
  test::writeText(dir / "half.yaml", half);
  r = runProgram({blurmatch, "estimate", hidden, "--plugin", plugin, "--model", (dir / "half.yaml").string()});
  EXPECT_EQ(r.exitCode, 2) << r.out << r.err;
  EXPECT_NE(r.err.find("effects.vertical_crosstalk.fraction 0.5: its taps cannot be undone"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace blurmatch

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
// the missing effect and fits it back.
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "session/session.h"
#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

namespace fs = std::filesystem;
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

std::string scene() {
  return R"(name: crosstalk
seed: 4100
camera: {width: 640, height: 480, fx: 800.0, fy: 800.0, cx: 319.5, cy: 239.5, bit_depth: 8}
marker: {size_m: 0.10, id: 7}
illumination: {paper_electrons: 6000, reference_exposure_us: 8000}
noise: {enabled: true, full_well_e: 10000, read_noise_e: 5.0}
effects: {sensor_crosstalk: {fraction: 0.3}}
frames:
  - {r_px: 1.5, l_px: 1.0, theta_rad: 0.6, rvec: [3.0, 0.2, 0.3], tvec: [0.07, -0.05, 0.65], exposure_us: 8000}
  - {r_px: 2.0, l_px: 2.0, theta_rad: 1.2, rvec: [3.1, -0.2, 0.0], tvec: [-0.05, 0.04, 0.62], exposure_us: 8000}
  - {r_px: 2.5, l_px: 0.5, theta_rad: 2.0, rvec: [3.0, 0.1, 0.6], tvec: [0.0, 0.0, 0.66], exposure_us: 8000}
)";
}

test::CommandResult must(const std::vector<std::string>& argv) {
  auto r = runProgram(argv);
  EXPECT_EQ(r.exitCode, 0) << argv[0] << " " << (argv.size() > 1 ? argv[1] : "") << "\n" << r.out << r.err;
  return r;
}

// blurmatch installed once for the suite, as a user installs it.
class PluginOutOfTree : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    installDir_ = std::make_unique<TempDir>("blurmatch-plugin-prefix");
    must({"cmake", "--install", BLURMATCH_BUILD_DIR, "--prefix", prefix().string()});
  }
  static void TearDownTestSuite() { installDir_.reset(); }
  static fs::path prefix() { return installDir_->path() / "prefix"; }
  static std::unique_ptr<TempDir> installDir_;
};
std::unique_ptr<TempDir> PluginOutOfTree::installDir_;

// A plugin folder copied out of the tree and built against the installed package.
std::string buildPlugin(const fs::path& folder, const fs::path& dir, const fs::path& prefix, const std::string& so) {
  const fs::path src = dir / "src", build = dir / "build";
  fs::create_directories(dir);
  fs::copy(folder, src, fs::copy_options::recursive);
  must({"cmake", "-S", src.string(), "-B", build.string(), "-DCMAKE_BUILD_TYPE=Release",
        "-DCMAKE_PREFIX_PATH=" + prefix.string()});
  must({"cmake", "--build", build.string()});
  return (build / so).string();
}

TEST_F(PluginOutOfTree, BuiltAgainstTheInstalledPackageAndLoadedWithPlugin) {
  TempDir dir("blurmatch-plugin");
  const fs::path prefix = PluginOutOfTree::prefix(), src = dir / "src", build = dir / "build";
  const std::string blurmatch = (prefix / "bin" / "blurmatch").string();
  ASSERT_TRUE(fs::exists(blurmatch));
  ASSERT_TRUE(fs::exists(prefix / "lib/cmake/blurmatch/blurmatchConfig.cmake"));
  ASSERT_TRUE(fs::exists(prefix / "include/blurmatch/estimation/model/plugin.h"));
  ASSERT_TRUE(fs::exists(prefix / "include/blurmatch/hw_sim/effects/sim_effect.h"));

  // The example as a user takes it: the folder copied out of the tree.
  fs::copy(test::sourceDir() / "examples" / "sensor_crosstalk_plugin", src, fs::copy_options::recursive);
  must({"cmake", "-S", src.string(), "-B", build.string(), "-DCMAKE_BUILD_TYPE=Release",
        "-DCMAKE_PREFIX_PATH=" + prefix.string()});
  must({"cmake", "--build", build.string()});
  const std::string plugin = (build / "sensor_crosstalk.so").string();
  ASSERT_TRUE(fs::exists(plugin));

  test::writeText(dir / "scene.yaml", scene());
  const std::string s = (dir / "s").string();
  // hw_sim renders its own sensor_crosstalk; the example has no simulator side, which simulate says.
  auto sim = must({blurmatch, "simulate", "--scene", (dir / "scene.yaml").string(), "--out", s, "--plugin", plugin});
  EXPECT_NE(sim.err.find("has no simulator side"), std::string::npos) << sim.err;

  // Without the plugin the effect is not known.
  auto r = runProgram({blurmatch, "diagnose", s, "--effects", "+sensor_crosstalk", "--no-candidates"});
  EXPECT_EQ(r.exitCode, 2) << r.out << r.err;
  EXPECT_NE(r.err.find("sensor_crosstalk"), std::string::npos) << r.err;

  // With it, it is fitted and the error falls.
  r = must({blurmatch, "diagnose", s, "--plugin", plugin, "--json", (dir / "before.json").string(), "--no-candidates"});
  r = must({blurmatch, "diagnose", s, "--plugin", plugin, "--effects", "+sensor_crosstalk", "--no-candidates",
            "--json", (dir / "after.json").string()});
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
  must({blurmatch, "estimate", s, "--plugin", plugin, "--json", (dir / "e.json").string()});
  must({blurmatch, "composite", s, "--plugin", plugin, "--object", "twin", "--cpu", "--out", (dir / "c").string()});

  // Built against another blurmatch: refused, saying which.
  test::writeText(dir / "other.cpp", kOtherVersion);
  must({"c++", "-shared", "-fPIC", "-o", (dir / "other.so").string(), (dir / "other.cpp").string()});
  r = runProgram({blurmatch, "diagnose", s, "--plugin", (dir / "other.so").string()});
  EXPECT_EQ(r.exitCode, 2);
  EXPECT_NE(r.err.find("built against blurmatch 0.0.1/effect-abi-1, this is blurmatch "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("rebuild the plugin"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("CONSTRUCTOR RAN"), std::string::npos) << "the version is checked before its code runs: " << r.err;
  // A shared library that is no plugin, and a file that is no library.
  test::writeText(dir / "none.cpp", "extern \"C\" int nothing() { return 0; }\n");
  must({"c++", "-shared", "-fPIC", "-o", (dir / "none.so").string(), (dir / "none.cpp").string()});
  r = runProgram({blurmatch, "estimate", s, "--plugin", (dir / "none.so").string()});
  EXPECT_EQ(r.exitCode, 2);
  EXPECT_NE(r.err.find("not a blurmatch plugin"), std::string::npos) << r.err;
  r = runProgram({blurmatch, "estimate", s, "--plugin", (dir / "scene.yaml").string()});
  EXPECT_EQ(r.exitCode, 2);
  EXPECT_NE(r.err.find("cannot be loaded as a plugin"), std::string::npos) << r.err;
}

// The toy's scene: the crosstalk scene's frames with charge leaking down instead.
std::string toyScene(double fraction) {
  std::string s = scene();
  const std::string from = "effects: {sensor_crosstalk: {fraction: 0.3}}";
  s.replace(s.find(from), from.size(), "effects: {vertical_crosstalk: {fraction: " + std::to_string(fraction) + "}}");
  return s;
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
  must({blurmatch, "simulate", "--scene", (dir / "toy.yaml").string(), "--out", s, "--plugin", plugin});
  must({blurmatch, "simulate", "--scene", (dir / "neutral.yaml").string(), "--out", n, "--plugin", plugin,
        "--no-noise"});
  std::ifstream truth(dir / "s" / "truth.jsonl");
  std::string line;
  ASSERT_TRUE(std::getline(truth, line));
  const auto t0 = nlohmann::json::parse(line);
  EXPECT_DOUBLE_EQ(t0["effects"]["vertical_crosstalk"]["fraction"].get<double>(), 0.3) << line;
  must({blurmatch, "simulate", "--scene", (dir / "toy.yaml").string(), "--out", (dir / "m").string(), "--plugin",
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
  must({blurmatch, "simulate", "--replay", (dir / "m").string(), "--out", (dir / "again").string(), "--plugin",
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
  r = must({blurmatch, "diagnose", s, "--plugin", plugin, "--json", (dir / "named.json").string()});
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
}

}  // namespace
}  // namespace blurmatch

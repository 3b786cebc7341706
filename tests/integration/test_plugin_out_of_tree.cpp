// A user's own effect without rebuilding blurmatch, as a
// user does it: `cmake --install` puts blurmatch, the effect headers and the
// CMake package in a prefix; a project outside the source tree builds the
// tutorial's sensor_crosstalk as a shared library with find_package(blurmatch);
// the installed blurmatch loads it with --plugin and fits it. The plugin is
// examples/sensor_crosstalk_plugin/, copied out of the tree. A plugin built
// against another blurmatch, and a library that is no plugin, are refused with
// a message saying why. docs/tutorial-add-an-effect.md walks through this file.
#include <filesystem>
#include <iostream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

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

TEST(PluginOutOfTree, BuiltAgainstTheInstalledPackageAndLoadedWithPlugin) {
  TempDir dir("blurmatch-plugin");
  const fs::path prefix = dir / "prefix", src = dir / "src", build = dir / "build";
  must({"cmake", "--install", BLURMATCH_BUILD_DIR, "--prefix", prefix.string()});
  const std::string blurmatch = (prefix / "bin" / "blurmatch").string();
  ASSERT_TRUE(fs::exists(blurmatch));
  ASSERT_TRUE(fs::exists(prefix / "lib/cmake/blurmatch/blurmatchConfig.cmake"));
  ASSERT_TRUE(fs::exists(prefix / "include/blurmatch/estimation/model/plugin.h"));

  // The example as a user takes it: the folder copied out of the tree.
  fs::copy(test::sourceDir() / "examples" / "sensor_crosstalk_plugin", src, fs::copy_options::recursive);
  must({"cmake", "-S", src.string(), "-B", build.string(), "-DCMAKE_BUILD_TYPE=Release",
        "-DCMAKE_PREFIX_PATH=" + prefix.string()});
  must({"cmake", "--build", build.string()});
  const std::string plugin = (build / "sensor_crosstalk.so").string();
  ASSERT_TRUE(fs::exists(plugin));

  test::writeText(dir / "scene.yaml", scene());
  const std::string s = (dir / "s").string();
  must({blurmatch, "simulate", "--scene", (dir / "scene.yaml").string(), "--out", s, "--plugin", plugin});

  // Without the plugin the effect is not known.
  auto r = runProgram({blurmatch, "diagnose", s, "--effects", "+sensor_crosstalk", "--no-candidates"});
  EXPECT_EQ(r.exitCode, 2) << r.out << r.err;
  EXPECT_NE(r.err.find("sensor_crosstalk"), std::string::npos) << r.err;

  // With it, it is fitted and the error falls.
  r = must({blurmatch, "diagnose", s, "--plugin", plugin, "--json", (dir / "before.json").string(), "--no-candidates"});
  const std::string m = (dir / "camera.yaml").string();
  r = must({blurmatch, "diagnose", s, "--plugin", plugin, "--effects", "+sensor_crosstalk", "--no-candidates",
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
  must({blurmatch, "estimate", s, "--plugin", plugin, "--json", (dir / "e.json").string()});
  must({blurmatch, "composite", s, "--plugin", plugin, "--object", "twin", "--cpu", "--out", (dir / "c").string()});
  // The camera model keeps the plugin's effect, and the verbs apply it through
  // its hooks like a built-in one: its taps are the one hook no verb applies,
  // and that is said, not dropped.
  EXPECT_NE(test::readText(m).find("sensor_crosstalk"), std::string::npos) << test::readText(m);
  r = must({blurmatch, "estimate", s, "--plugin", plugin, "--model", m, "--json", (dir / "em.json").string()});
  EXPECT_NE(r.err.find("not applied: sensor_crosstalk: its taps"), std::string::npos) << r.err;
  r = runProgram({blurmatch, "estimate", s, "--model", m, "--json", (dir / "em2.json").string()});
  EXPECT_EQ(r.exitCode, 2) << "without the plugin its effect is unknown: " << r.err;
  EXPECT_NE(r.err.find("sensor_crosstalk"), std::string::npos) << r.err;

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

}  // namespace
}  // namespace blurmatch

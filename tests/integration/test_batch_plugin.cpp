// `blurmatch batch` with a user's plugin: the manifest's `plugins:` (and
// `batch --plugin`) reach every verb of every item as --plugin. The toy effect
// (tests/integration/plugin_toy/: charge leaking to the pixel below, which no
// file of blurmatch names) is built against the installed blurmatch, as
// test_plugin_out_of_tree.cpp builds it; a batch item's scene names the effect,
// simulate renders it, diagnose names it as the missing effect. The plugin's
// path and bytes are part of each item's inputs hash: the rerun does nothing,
// another plugin file redoes the item.
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/integration/batch_support.h"
#include "tests/support/plugin_support.h"
#include "tests/support/scenes.h"
#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

namespace fs = std::filesystem;
using test::readJson;
using test::runProgram;
using test::TempDir;

// Three frames of 640x480 with the toy effect at fraction 0.3 (the scene of
// test_plugin_out_of_tree.cpp's toy test).
std::string toyScene() { return test::crosstalkScene("toy", "{vertical_crosstalk: {fraction: 0.3}}"); }

TEST(BatchPlugin, AnItemRunsWithTheUsersPluginAndItsFileIsAnInput) {
  TempDir dir("blurmatch-batch-plugin");
  // blurmatch installed as a user installs it, and the toy built against it.
  const fs::path prefix = dir / "prefix";
  test::installBlurmatch(prefix);
  const std::string blurmatch = (prefix / "bin" / "blurmatch").string();
  const std::string toy =
      test::buildPlugin(test::sourceDir() / "tests" / "integration" / "plugin_toy", dir / "toy", prefix,
                        "vertical_crosstalk.so");
  fs::create_directories(dir / "plugins");
  fs::copy_file(toy, dir / "plugins" / "toy.so");
  ASSERT_TRUE(fs::exists(dir / "plugins" / "toy.so"));

  test::writeText(dir / "toy.yaml", toyScene());
  const std::string manifest =
      "steps: [estimate, diagnose]\n"
      "scenes:\n"
      "  - scene: toy.yaml\n";
  // Without the plugin the scene's effect is unknown: refused before anything runs, naming it.
  test::writeText(dir / "none.yaml", manifest);
  auto r = runProgram({blurmatch, "batch", (dir / "none.yaml").string(), "--out", (dir / "none").string()});
  EXPECT_EQ(r.exitCode, 2) << r.out << r.err;
  EXPECT_NE(r.err.find("vertical_crosstalk"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "none" / "items" / "toy-000"));

  test::writeText(dir / "m.yaml", "plugins: [plugins/toy.so]\n" + manifest);
  const fs::path out = dir / "out";
  r = test::mustRun({blurmatch, "batch", (dir / "m.yaml").string(), "--out", out.string(), "--jobs", "1"});
  const fs::path item = out / "items" / "toy-000";
  const auto rec = readJson(item / "item.json");
  ASSERT_EQ(rec["status"], "ok") << rec.dump(1) << test::readText(item / "log.txt");
  const std::string plugin = fs::absolute(dir / "plugins" / "toy.so").lexically_normal().string();
  EXPECT_EQ(rec["item"]["plugins"], nlohmann::json::array({plugin})) << rec["item"].dump();
  // Every verb of the item was given it.
  const std::string log = test::readText(item / "log.txt");
  for (const char* step : {"== simulate ", "== estimate ", "== diagnose "}) {
    const size_t at = log.find(step);
    ASSERT_NE(at, std::string::npos) << step << "\n" << log;
    const std::string line = log.substr(at, log.find('\n', at) - at);
    EXPECT_NE(line.find("--plugin " + plugin), std::string::npos) << line;
  }
  // simulate rendered the effect (its truth records it) ...
  std::ifstream truth(item / "session" / "truth.jsonl");
  std::string first;
  ASSERT_TRUE(std::getline(truth, first));
  EXPECT_DOUBLE_EQ(nlohmann::json::parse(first)["effects"]["vertical_crosstalk"]["fraction"].get<double>(), 0.3)
      << first;
  // ... and diagnose, with the plugin's effect among its candidates, named it and fitted it back.
  const auto diagnosis = readJson(item / "diagnosis.json");
  ASSERT_TRUE(diagnosis["verdict"]["missing_effect"].is_string()) << diagnosis["verdict"].dump();
  EXPECT_EQ(diagnosis["verdict"]["missing_effect"], "vertical_crosstalk") << diagnosis["verdict"].dump();
  ASSERT_TRUE(diagnosis["candidates"].is_array() && !diagnosis["candidates"].empty());
  EXPECT_EQ(diagnosis["candidates"][0]["effect"], "vertical_crosstalk");
  EXPECT_NEAR(diagnosis["candidates"][0]["params"]["fraction"].get<double>(), 0.3, 0.05);
  const auto summary = readJson(out / "summary.json");
  ASSERT_EQ(summary["rows"].size(), 1u);
  EXPECT_EQ(summary["rows"][0]["named_effect"], "vertical_crosstalk") << summary["rows"][0].dump();

  // The rerun does nothing; the same plugin given on the command line instead
  // is the same input, so nothing either.
  r = test::mustRun({blurmatch, "batch", (dir / "m.yaml").string(), "--out", out.string()});
  EXPECT_NE(r.err.find("1 items: 1 done already, 0 to run"), std::string::npos) << r.err;
  r = test::mustRun({blurmatch, "batch", (dir / "none.yaml").string(), "--out", out.string(), "--plugin",
            (dir / "plugins" / "toy.so").string()});
  EXPECT_NE(r.err.find("1 items: 1 done already, 0 to run"), std::string::npos) << r.err;
  const int64_t finished = readJson(item / "item.json")["finished_ns"].get<int64_t>();
  EXPECT_EQ(readJson(item / "item.json")["finished_ns"].get<int64_t>(), finished);

  // Another build of the plugin (its file's bytes changed, at the same path) redoes the item.
  {
    std::ofstream so(dir / "plugins" / "toy.so", std::ios::binary | std::ios::app);
    so << "another build";
  }
  r = test::mustRun({blurmatch, "batch", (dir / "m.yaml").string(), "--out", out.string(), "--jobs", "1"});
  EXPECT_NE(r.err.find("1 items: 0 done already, 1 to run"), std::string::npos) << r.err;
  const auto again = readJson(item / "item.json");
  EXPECT_EQ(again["status"], "ok") << again.dump(1);
  EXPECT_NE(again["inputs_hash"], rec["inputs_hash"]);
  EXPECT_GT(again["finished_ns"].get<int64_t>(), finished);
  // A plugin that is not there is an error naming the manifest's line.
  test::writeText(dir / "gone.yaml", "plugins: [plugins/gone.so]\n" + manifest);
  r = runProgram({blurmatch, "batch", (dir / "gone.yaml").string(), "--out", (dir / "gone").string()});
  EXPECT_EQ(r.exitCode, 2) << r.out << r.err;
  EXPECT_NE(r.err.find("line 1"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("gone.so"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace blurmatch

// `blurmatch demo`, the README's main command: the whole simulated rig end to
// end into one folder, each product where the summary says it is.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include <nlohmann/json.hpp>

#include "session/session.h"
#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

namespace fs = std::filesystem;

TEST(Demo, RunsTheWholeSimulatedRigAndLeavesEveryProduct) {
  test::TempDir dir;
  const fs::path out = dir / "demo";
  auto r = test::runBlurmatch({"demo", "--out", out.string(), "--frames", "6"});
  ASSERT_EQ(r.exitCode, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("[8/8]"), std::string::npos) << r.out;
  EXPECT_TRUE(fs::exists(out / "marker" / "marker-7.svg"));
  EXPECT_TRUE(fs::exists(out / "marker" / "marker-7.png"));
  // The session that was estimated: the triggered capture where the camera
  // could be served, else the scene rendered straight to a session.
  const bool captured = fs::exists(out / "capture" / "session.json");
  auto s = session::SessionReader::open(captured ? out / "capture" : out / "truth", {true});
  ASSERT_TRUE(s.hasValue()) << s.status().toString();
  EXPECT_GE(s->frames().size(), 6u);
  const auto estimate = nlohmann::json::parse(test::readText(out / "estimate.json"));
  EXPECT_EQ(estimate.at("frames").size(), s->frames().size());
  const auto diagnosis = nlohmann::json::parse(test::readText(out / "diagnosis.json"));
  EXPECT_TRUE(diagnosis.contains("verdict"));
  EXPECT_TRUE(fs::exists(out / "diagnosis" / "index.html"));
  EXPECT_TRUE(fs::exists(out / "composite" / "contact.png"));
  // The colour camera beside it: its session estimated, the coloured cube composited into every frame.
  const auto colour = nlohmann::json::parse(test::readText(out / "colour" / "composite" / "composite.json"));
  EXPECT_EQ(colour.at("composited"), 3) << colour.dump();
  EXPECT_TRUE(fs::exists(out / "colour" / "composite" / "preview" / "000000.png"));
  if (captured) EXPECT_TRUE(fs::exists(out / "live" / "live.jsonl"));
  // The estimator against the simulator's truth, as the demo prints it.
  EXPECT_NE(r.out.find("against truth.jsonl"), std::string::npos) << r.out;
}

}  // namespace
}  // namespace blurmatch

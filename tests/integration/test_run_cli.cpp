// `blurmatch run`: the live rig (acquisition, estimation, compositing at once)
// on the simulated rig, headless and in a window under Xvfb. What it must hold:
// every frame recorded in the session whatever the live view keeps up with, and
// what the live view shows is the estimate of the recorded frame.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <string>

#include <nlohmann/json.hpp>

#include "config/files.h"
#include "estimation/camera_model.h"
#include "estimation/estimator.h"
#include "session/session.h"
#include "tests/integration/test_capture_support.h"
#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

std::vector<nlohmann::json> readJsonLines(const std::filesystem::path& path) {
  std::vector<nlohmann::json> out;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line))
    if (!line.empty()) out.push_back(nlohmann::json::parse(line));
  return out;
}

// "live: shown S of R recorded frames (K skipped for display": S, R, K.
std::array<int64_t, 3> liveCounts(const std::string& out) {
  std::smatch m;
  const std::regex re("live: shown ([0-9]+) of ([0-9]+) recorded frames \\(([0-9]+) skipped");
  if (!std::regex_search(out, m, re)) return {-1, -1, -1};
  return {std::stoll(m[1]), std::stoll(m[2]), std::stoll(m[3])};
}

TEST(RunCli, HeadlessRecordsEveryFrameAndShowsTheRecordedFramesEstimate) {
  const std::string address = "127.0.0.41";
  std::string skip = test::prepareLoopbackAddress(address);
  if (!skip.empty()) GTEST_SKIP() << skip;
  test::TempDir dir;
  const auto out = dir / "live";
  // 25 Hz: faster than the CPU live loop (estimate + composite + PNG) on this
  // machine, so that skipping is exercised; the counts must add up either way.
  auto r = test::runBlurmatch({"run", "--sim", "default", "--address", address, "--rate", "25", "--frames", "40",
                               "--headless", "--out", out.string()});
  ASSERT_EQ(r.exitCode, 0) << r.out << r.err;
  std::printf("%s", r.out.c_str());

  auto s = session::SessionReader::open(out / "session");
  ASSERT_TRUE(s.hasValue()) << s.status().toString();
  ASSERT_EQ(s->frames().size(), 40u);
  int64_t ok = 0;
  std::set<int64_t> okIndices;
  for (size_t i = 0; i < s->frames().size(); ++i) {
    const auto& f = s->frames()[i];
    EXPECT_EQ(f.index, static_cast<int64_t>(i));  // contiguous: nothing silently lost
    // ok, or a delivery status (under load the loopback stream may time a frame out); never an error.
    EXPECT_TRUE(f.status == "ok" || f.status == "missing" || f.status == "timeout" || f.status == "incomplete")
        << f.index << " " << f.status;
    if (f.status == "ok") {
      ++ok;
      okIndices.insert(f.index);
      EXPECT_TRUE(f.file.has_value());
    }
  }
  EXPECT_GE(ok, 20);  // the simulated camera overruns a few triggers under load, never most

  const auto [shown, recorded, skipped] = liveCounts(r.out);
  EXPECT_EQ(recorded, ok) << r.out;
  EXPECT_EQ(shown + skipped, recorded) << r.out;
  EXPECT_GE(shown, 1);

  const auto lines = readJsonLines(out / "live.jsonl");
  ASSERT_EQ(static_cast<int64_t>(lines.size()), shown);
  const estimation::EstimatorOptions opt = [] {
    estimation::EstimatorOptions o;
    o.saturationLevel = 255;
    return o;
  }();
  int checked = 0;
  int64_t previous = -1;
  for (const auto& l : lines) {
    const int64_t index = l.at("index").get<int64_t>();
    EXPECT_GT(index, previous);  // the newest frame each time, in order
    previous = index;
    ASSERT_TRUE(okIndices.count(index)) << "the live view showed frame " << index << ", which is not an ok frame";
    char name[32];
    std::snprintf(name, sizeof name, "%06lld.png", static_cast<long long>(index));
    auto info = readPngInfo(out / "live" / name);
    ASSERT_TRUE(info.hasValue()) << info.status().toString();
    EXPECT_EQ(info->width, s->info().camera.width);
    EXPECT_EQ(info->height, s->info().camera.height);
    EXPECT_EQ(info->channels, 3);
    // What was shown is the estimate of the recorded frame (same code, same pixels).
    if (l.at("status") == "ok" && checked < 3) {
      const auto& rec = s->frames()[static_cast<size_t>(index)];
      auto image = s->loadImage(rec);
      ASSERT_TRUE(image.hasValue());
      const auto& k = *s->info().camera.intrinsics;
      const estimation::CameraModel cam{k.fx, k.fy, k.cx, k.cy, k.distortion};
      auto e = estimation::estimateFrame(*image, &cam, *s->info().marker->sizeM, opt);
      ASSERT_EQ(e.status, "ok") << e.message;
      EXPECT_NEAR(l.at("psf").at("r_px").get<double>(), e.psf.rPx, 1e-9);
      EXPECT_NEAR(l.at("psf").at("l_px").get<double>(), e.psf.lPx, 1e-9);
      EXPECT_TRUE(l.at("composited").get<bool>());
      ++checked;
    }
  }
  EXPECT_GE(checked, 1);
}

TEST(RunCli, WindowModeRunsUnderXvfb) {
  const char* display = std::getenv("DISPLAY");
  if (!display || !*display) GTEST_SKIP() << "no X display (the suite runs under xvfb-run)";
  const std::string address = "127.0.0.42";
  std::string skip = test::prepareLoopbackAddress(address);
  if (!skip.empty()) GTEST_SKIP() << skip;
  test::TempDir dir;
  auto r = test::runBlurmatch({"run", "--sim", "default", "--address", address, "--frames", "12", "--out",
                               (dir / "live").string()});
  ASSERT_EQ(r.exitCode, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("live: window"), std::string::npos) << r.out;
  const auto [shown, recorded, skipped] = liveCounts(r.out);
  EXPECT_GE(shown, 1) << r.out;
  EXPECT_EQ(shown + skipped, recorded) << r.out;
  EXPECT_EQ(static_cast<int64_t>(readJsonLines(dir / "live" / "live.jsonl").size()), shown);
  EXPECT_FALSE(std::filesystem::exists(dir / "live" / "live")) << "window mode writes no PNGs";
}

TEST(RunCli, WithoutADisplayTheWindowModeSaysToUseHeadlessAndRecordsNothing) {
  test::TempDir dir;
  auto r = test::runProgram({"env", "-u", "DISPLAY", BLURMATCH_BINARY, "run", "--sim", "default", "--frames", "3",
                             "--out", (dir / "live").string()});
  EXPECT_EQ(r.exitCode, 1) << r.err;
  EXPECT_NE(r.err.find("--headless"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "live" / "session"));
}

TEST(RunCli, BadUsageIsExitTwo) {
  auto none = test::runBlurmatch({"run", "--headless", "--frames", "3"});
  EXPECT_EQ(none.exitCode, 2);
  EXPECT_NE(none.err.find("--rig RIG.yaml or --sim SCENE"), std::string::npos) << none.err;
  test::TempDir dir;
  test::writeText(dir / "rig.yaml", "camera:\n  device_id: X\n");
  auto both = test::runBlurmatch({"run", "--rig", (dir / "rig.yaml").string(), "--rate", "20", "--headless"});
  EXPECT_EQ(both.exitCode, 2);
  EXPECT_NE(both.err.find("--address and --rate are for --sim"), std::string::npos) << both.err;
  auto scene = test::runBlurmatch({"run", "--sim", (dir / "nope.yaml").string(), "--headless"});
  EXPECT_EQ(scene.exitCode, 2);
  EXPECT_NE(scene.err.find("nope.yaml"), std::string::npos) << scene.err;
}

}  // namespace
}  // namespace blurmatch

// No exception leaves a verb, and each is turned into a Status where it arises
//: a frame's failure (out of memory while decoding, fitting,
// drawing or writing it) is that frame's status and the session goes on; a
// failure of whole-session work (a diagnose stage) ends the verb with exit 1 and
// a message naming the session and the stage. The failures are injected with
// BLURMATCH_FAILPOINTS (config/failpoint.h) at the places where a library's
// exception would come from.
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "session/session.h"
#include "tests/integration/test_capture_support.h"
#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

namespace fs = std::filesystem;
using test::TempDir;

test::CommandResult withFailpoint(const std::string& points, const std::vector<std::string>& args) {
  std::vector<std::string> argv{"env", "BLURMATCH_FAILPOINTS=" + points, BLURMATCH_BINARY};
  argv.insert(argv.end(), args.begin(), args.end());
  return test::runProgram(argv);
}

std::vector<std::string> splitLines(const std::string& text) {
  std::vector<std::string> lines;
  size_t start = 0;
  while (start < text.size()) {
    size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    lines.push_back(text.substr(start, end - start));
    start = end + 1;
  }
  return lines;
}

// The CSV's status column (the fourth) of each frame line.
std::vector<std::string> csvStatuses(const std::string& csv) {
  std::vector<std::string> statuses;
  const auto lines = splitLines(csv);
  for (size_t i = 1; i < lines.size(); ++i) {
    size_t a = 0;
    for (int k = 0; k < 3; ++k) a = lines[i].find(',', a) + 1;
    statuses.push_back(lines[i].substr(a, lines[i].find(',', a) - a));
  }
  return statuses;
}

class ExceptionsWhereTheyArise : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir("blurmatch-failpoints");
    // The default scene: 12 frames of 640x480 with truth (frame 10 saturated).
    auto r = test::runBlurmatch({"simulate", "--out", (*dir_ / "s").string(), "--jobs", "2"});
    ASSERT_EQ(r.exitCode, 0) << r.err;
    auto clean = test::runBlurmatch({"estimate", (*dir_ / "s").string(), "--jobs", "1", "--csv", "-"});
    ASSERT_EQ(clean.exitCode, 0) << clean.err;
    cleanStatuses_ = new std::vector<std::string>(csvStatuses(clean.out));
    ASSERT_EQ(cleanStatuses_->size(), 12u);
  }
  static void TearDownTestSuite() {
    delete dir_;
    delete cleanStatuses_;
  }
  static std::string session() { return (*dir_ / "s").string(); }
  static TempDir* dir_;
  static std::vector<std::string>* cleanStatuses_;
};
TempDir* ExceptionsWhereTheyArise::dir_ = nullptr;
std::vector<std::string>* ExceptionsWhereTheyArise::cleanStatuses_ = nullptr;

TEST_F(ExceptionsWhereTheyArise, OutOfMemoryInOneFramesFitIsThatFramesStatus) {
  auto r = withFailpoint("estimate.frame@3", {"estimate", session(), "--jobs", "1", "--csv", "-"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const auto statuses = csvStatuses(r.out);
  ASSERT_EQ(statuses.size(), 12u) << r.out;
  for (size_t i = 0; i < statuses.size(); ++i)
    EXPECT_EQ(statuses[i], i == 2 ? "fit_failed" : (*cleanStatuses_)[i]) << "frame " << i;
  EXPECT_NE(splitLines(r.out)[3].find("out of memory"), std::string::npos) << splitLines(r.out)[3];
  EXPECT_NE(r.err.find("1 fit_failed"), std::string::npos) << r.err;
}

TEST_F(ExceptionsWhereTheyArise, ALibraryErrorWhileDecodingAFrameNamesTheFrameAndTheRestAreEstimated) {
  auto r = withFailpoint("session.load_image@2=error", {"estimate", session(), "--jobs", "1", "--csv", "-"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const auto statuses = csvStatuses(r.out);
  ASSERT_EQ(statuses.size(), 12u) << r.out;
  for (size_t i = 0; i < statuses.size(); ++i)
    EXPECT_EQ(statuses[i], i == 1 ? "unreadable" : (*cleanStatuses_)[i]) << "frame " << i;
  const std::string line = splitLines(r.out)[2];
  EXPECT_NE(line.find("frames.jsonl: frame 1 (frames/000001.png)"), std::string::npos) << line;
  EXPECT_NE(line.find("failure injected at session.load_image"), std::string::npos) << line;
}

TEST_F(ExceptionsWhereTheyArise, OutOfMemoryWhileDrawingOneFrameCopiesItThroughWithTheReason) {
  const fs::path out = *dir_ / "composite";
  auto r = withFailpoint("composite.frame@2", {"composite", session(), "--object", "twin", "--cpu", "--samples", "4",
                                                "--out", out.string()});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const auto index = nlohmann::json::parse(test::readText(out / "composite.json"));
  ASSERT_FALSE(index.contains("incomplete")) << index.dump();
  ASSERT_EQ(index["frames"].size(), 12u);
  const auto& second = index["frames"][1];
  EXPECT_EQ(second["result"], "copied");
  EXPECT_NE(second["why"].get<std::string>().find("out of memory"), std::string::npos) << second.dump();
  int composited = 0;
  for (const auto& f : index["frames"]) composited += f["result"] == "composited";
  // Frame 10 is saturated (copied with its estimate's status); the other ten composited.
  EXPECT_EQ(composited, 10) << index.dump();
  EXPECT_TRUE(fs::exists(out / "contact.png"));
}

TEST_F(ExceptionsWhereTheyArise, DiagnoseGivesAFrameThatFailedItsStatusAndGoesOn) {
  const fs::path json = *dir_ / "diag-frame.json";
  auto r = withFailpoint("diagnose.select_pixels@1", {"diagnose", session(), "--no-candidates", "--json", json.string()});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const auto d = nlohmann::json::parse(test::readText(json));
  int failed = 0;
  for (const auto& f : d["frames"])
    if (f["status"] == "fit_failed") {
      ++failed;
      EXPECT_EQ(f["message"], "selecting its pixels: out of memory") << f.dump();
    }
  EXPECT_EQ(failed, 1) << d["frames"].dump();
  EXPECT_TRUE(d.contains("verdict"));
}

TEST_F(ExceptionsWhereTheyArise, AFailedDiagnoseStageEndsTheVerbNamingTheSessionAndTheStage) {
  for (const std::string stage : {"model_fit", "residual_analysis", "candidates"}) {
    const fs::path json = *dir_ / ("diag-" + stage + ".json");
    auto r = withFailpoint("diagnose." + stage, {"diagnose", session(), "--json", json.string()});
    EXPECT_EQ(r.exitCode, 1) << stage << ": " << r.err;
    EXPECT_NE(r.err.find(session() + ": diagnose stage '" + stage + "': out of memory"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(json)) << stage;
  }
}

TEST_F(ExceptionsWhereTheyArise, SimulateFailingPartWayMarksItsSessionIncompleteWithTheReason) {
  for (const std::string point : {"simulate.render_frame@4", "session.write_frame@4"}) {
    const fs::path out = *dir_ / ("sim-" + point.substr(0, point.find('@')));
    auto r = withFailpoint(point, {"simulate", "--out", out.string()});
    EXPECT_EQ(r.exitCode, 1) << point << ": " << r.err;
    EXPECT_NE(r.err.find("frame 3"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("out of memory"), std::string::npos) << r.err;
    auto info = test::runBlurmatch({"info", out.string()});
    EXPECT_EQ(info.exitCode, 2) << info.out;
    EXPECT_NE(info.out.find("simulate failed after 3 of 12 frames"), std::string::npos) << info.out;
    auto reader = session::SessionReader::open(out);
    ASSERT_TRUE(reader.hasValue()) << reader.status().message();
    ASSERT_EQ(reader->frames().size(), 3u);
    for (const auto& f : reader->frames()) EXPECT_TRUE(reader->loadImage(f).hasValue()) << "frame " << f.index;
  }
}

TEST(ExceptionsWhereTheyAriseInCapture, AFrameThatCannotBeWrittenStopsTheCaptureWithAValidSession) {
  const std::string address = "127.0.0.36";
  std::string skip = test::prepareLoopbackAddress(address);
  if (!skip.empty()) GTEST_SKIP() << skip;
  test::Child sim({BLURMATCH_BINARY, "sim-camera", "--pattern", "320x240", "--address", address, "--serial", "SIMF36",
                   "--prerender-exposure", "2000"});
  ASSERT_TRUE(sim.started());
  ASSERT_TRUE(test::waitForCamera(address, 10));
  TempDir dir;
  auto r = withFailpoint("session.write_frame@6", {"capture", "--camera", "Blurmatch-SimCam-SIMF36", "--frames", "20",
                                                   "--out", (dir / "s").string()});
  EXPECT_EQ(r.exitCode, 1) << r.err;
  EXPECT_NE(r.err.find("frame 5 not written"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("out of memory"), std::string::npos) << r.err;
  auto s = session::SessionReader::open(dir / "s");
  ASSERT_TRUE(s.hasValue()) << s.status().message();
  ASSERT_EQ(s->frames().size(), 5u);
  for (size_t i = 0; i < s->frames().size(); ++i) {
    const auto& f = s->frames()[i];
    EXPECT_EQ(f.index, static_cast<int64_t>(i));
    if (f.status == "ok") EXPECT_TRUE(s->loadImage(f).hasValue()) << "line " << i;
  }
}

// `run`: the live view's failure stops the live view, never the capture (whose
// thread an escaping exception would end in std::terminate); the frames the
// live view could not take are still recorded.
TEST(ExceptionsWhereTheyAriseInRun, AFailureOfTheLiveViewStopsItAndTheCaptureRecordsEveryFrame) {
  const std::string address = "127.0.0.37";
  std::string skip = test::prepareLoopbackAddress(address);
  if (!skip.empty()) GTEST_SKIP() << skip;
  for (const std::string point : {"run.live_frame@2", "capture.frame_callback@3"}) {
    TempDir dir;
    auto r = withFailpoint(point, {"run", "--sim", "default", "--address", address, "--rate", "10", "--frames", "12",
                                   "--headless", "--out", (dir / "live").string()});
    EXPECT_EQ(r.exitCode, 0) << point << ": " << r.out << r.err;
    EXPECT_NE(r.err.find("out of memory"), std::string::npos) << point << ": " << r.err;
    EXPECT_NE(r.err.find("the capture goes on"), std::string::npos) << point << ": " << r.err;
    auto s = session::SessionReader::open(dir / "live" / "session");
    ASSERT_TRUE(s.hasValue()) << s.status().message();
    EXPECT_EQ(s->frames().size(), 12u) << point;
    int ok = 0;
    for (const auto& f : s->frames()) ok += f.status == "ok";
    EXPECT_GE(ok, 8) << point;  // under load the loopback stream may lose one or two, never the failure's doing
  }
}

}  // namespace
}  // namespace blurmatch

// `blurmatch info SESSION [--json]`: the summary of a valid session, and exit
// code 2 with the file and line named for an invalid one.
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "config/files.h"
#include "session/session.h"
#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

namespace fs = std::filesystem;
using session::FrameRecord;
using session::SessionInfo;
using session::SessionWriter;
using session::TruthRecord;
using test::runBlurmatch;
using test::TempDir;
using test::writeText;

SessionInfo info(bool calibrated, int bitDepth = 8) {
  SessionInfo i;
  i.source = "hw_sim:info-test";
  i.camera.width = 32;
  i.camera.height = 24;
  i.camera.bitDepth = bitDepth;
  i.camera.pixelFormat = bitDepth == 8 ? "Mono8" : "Mono12";
  if (calibrated) {
    session::Intrinsics in;
    in.fx = 1100;
    in.fy = 1100;
    in.cx = 15.5;
    in.cy = 11.5;
    i.camera.intrinsics = in;
    session::MarkerInfo m;
    m.sizeM = 0.1;
    m.id = 7;
    i.marker = m;
  }
  return i;
}

// Five frames at 25 fps: 3 ok, 1 incomplete (with its image), 1 missing; two truth lines.
fs::path writeSession(const fs::path& dir, bool calibrated) {
  auto writer = SessionWriter::create(dir, info(calibrated));
  EXPECT_TRUE(writer) << writer.status().toString();
  if (!writer) return dir;
  cv::Mat image(24, 32, CV_8UC1, cv::Scalar(128));
  const double exposures[] = {4000, 8000, 8000, 12000, 8000};
  for (int i = 0; i < 5; ++i) {
    FrameRecord f;
    f.index = i;
    f.timestampNs = 1700000000000000000LL + i * 40000000LL;
    f.exposureUs = exposures[i];
    f.status = i == 3 ? "incomplete" : i == 4 ? "missing" : "ok";
    EXPECT_TRUE((*writer)->writeFrame(f, i == 4 ? nullptr : &image));
    if (i < 2) {
      TruthRecord t;
      t.index = i;
      EXPECT_TRUE((*writer)->writeTruth(t));
    }
  }
  EXPECT_TRUE((*writer)->close());
  return dir;
}

TEST(InfoVerb, SummaryOfACalibratedSession) {
  TempDir tmp;
  fs::path dir = writeSession(tmp / "s", true);
  auto r = runBlurmatch({"info", dir.string()});
  EXPECT_EQ(r.exitCode, 0) << r.err;
  EXPECT_CONTAINS(r.out, dir.string() + ": valid blurmatch.session/1 session");
  EXPECT_CONTAINS(r.out, "source     hw_sim:info-test");
  EXPECT_CONTAINS(r.out, "camera     32 x 24, Mono8, 8-bit");
  EXPECT_CONTAINS(r.out, "intrinsics fx 1100, fy 1100, cx 15.5, cy 11.5 px; no distortion");
  EXPECT_CONTAINS(r.out, "marker     100 mm, id 7");
  EXPECT_CONTAINS(r.out, "frames     5 frames: 3 ok, 1 incomplete, 1 missing (index 0 to 4)");
  EXPECT_CONTAINS(r.out, "exposure   min 4000 us, median 8000 us, max 12000 us");
  EXPECT_CONTAINS(r.out, "time span  0.16 s");
  EXPECT_CONTAINS(r.out, "mean 25 fps");
  EXPECT_CONTAINS(r.out, "truth      2 lines");
  EXPECT_CONTAINS(r.out, "warnings   none");
  EXPECT_EQ(r.err, "");
}

TEST(InfoVerb, UncalibratedSessionSaysNoPose) {
  TempDir tmp;
  fs::path dir = writeSession(tmp / "s", false);
  auto r = runBlurmatch({"info", dir.string()});
  EXPECT_EQ(r.exitCode, 0) << r.err;
  EXPECT_CONTAINS(r.out, "intrinsics uncalibrated (no pose)");
  EXPECT_CONTAINS(r.out, "marker     none configured");
}

TEST(InfoVerb, JsonSummary) {
  TempDir tmp;
  fs::path dir = writeSession(tmp / "s", true);
  auto r = runBlurmatch({"info", dir.string(), "--json"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  nlohmann::json j = nlohmann::json::parse(r.out, nullptr, false);
  ASSERT_FALSE(j.is_discarded()) << r.out;
  EXPECT_EQ(j["valid"], true);
  EXPECT_EQ(j["session"], dir.string());
  EXPECT_EQ(j["camera"]["width"], 32);
  EXPECT_EQ(j["camera"]["intrinsics"]["fx"], 1100.0);
  EXPECT_EQ(j["marker"]["id"], 7);
  EXPECT_EQ(j["frames"]["total"], 5);
  EXPECT_EQ(j["frames"]["by_status"]["ok"], 3);
  EXPECT_EQ(j["frames"]["by_status"]["incomplete"], 1);
  EXPECT_EQ(j["frames"]["by_status"]["missing"], 1);
  EXPECT_EQ(j["exposure_us"]["median"], 8000.0);
  EXPECT_NEAR(j["time"]["mean_fps"].get<double>(), 25.0, 1e-9);
  EXPECT_EQ(j["truth"]["present"], true);
  EXPECT_EQ(j["truth"]["lines"], 2);
  EXPECT_TRUE(j["warnings"].empty());
}

TEST(InfoVerb, EmptySession) {
  TempDir tmp;
  {
    auto writer = SessionWriter::create(tmp / "s", info(false));
    ASSERT_TRUE(writer);
    ASSERT_TRUE((*writer)->close());
  }
  auto r = runBlurmatch({"info", (tmp / "s").string()});
  EXPECT_EQ(r.exitCode, 0) << r.err;
  EXPECT_CONTAINS(r.out, "frames     no frames");
}

TEST(InfoVerb, AWriterThatDidNotFinishLeavesTheSessionMarkedIncomplete) {
  TempDir tmp;
  {
    auto writer = SessionWriter::create(tmp / "s", info(false));
    ASSERT_TRUE(writer);
    cv::Mat image(24, 32, CV_8UC1, cv::Scalar(128));
    FrameRecord f;
    ASSERT_TRUE((*writer)->writeFrame(f, &image));
    // destroyed without close(): the work stopped
  }
  auto r = runBlurmatch({"info", (tmp / "s").string()});
  EXPECT_EQ(r.exitCode, 2) << r.out;
  EXPECT_CONTAINS(r.out, "INCOMPLETE blurmatch.session/1 session");
  EXPECT_CONTAINS(r.out, "incomplete the writer stopped before it finished");
  EXPECT_CONTAINS(r.out, "frames     1 frame: 1 ok");
  auto j = runBlurmatch({"info", (tmp / "s").string(), "--json"});
  auto parsed = nlohmann::json::parse(j.out);
  EXPECT_EQ(parsed["complete"], false);
  EXPECT_EQ(parsed["valid"], true);
}

TEST(InfoVerb, CutLastLineIsAWarningNotAnError) {
  TempDir tmp;
  fs::path dir = writeSession(tmp / "s", true);
  std::string lines = test::readText(dir / "frames.jsonl");
  writeText(dir / "frames.jsonl", lines + R"({"index": 5, "file": "fra)");
  auto r = runBlurmatch({"info", dir.string()});
  EXPECT_EQ(r.exitCode, 0) << r.err;
  EXPECT_CONTAINS(r.out, "warnings   1");
  EXPECT_CONTAINS(r.out, (dir / "frames.jsonl").string() + " line 6: cut short");
}

TEST(InfoVerb, NotASessionFolder) {
  TempDir tmp;
  auto r = runBlurmatch({"info", tmp.path().string()});
  EXPECT_EQ(r.exitCode, 2);
  EXPECT_EQ(r.err, "blurmatch info: error: " + (tmp / "session.json").string() + ": missing: not a session folder\n");
  EXPECT_EQ(r.out, "");
  auto none = runBlurmatch({"info", (tmp / "nothing").string()});
  EXPECT_EQ(none.exitCode, 2);
  EXPECT_CONTAINS(none.err, (tmp / "nothing").string() + ": no such folder");
}

TEST(InfoVerb, BadLineNamesFileAndLine) {
  TempDir tmp;
  fs::path dir = writeSession(tmp / "s", true);
  std::string lines = test::readText(dir / "frames.jsonl");
  size_t second = lines.find('\n') + 1;
  size_t third = lines.find('\n', second) + 1;
  lines.replace(third, lines.find('\n', third) - third, R"({"index": 2, "status": ok})");
  writeText(dir / "frames.jsonl", lines);
  auto r = runBlurmatch({"info", dir.string()});
  EXPECT_EQ(r.exitCode, 2);
  EXPECT_CONTAINS(r.out, "with problems: 0 frame(s) unreadable, 1 bad line(s) in frames.jsonl");
  EXPECT_CONTAINS(r.out, (dir / "frames.jsonl").string() + " line 3: not JSON: ");
  EXPECT_CONTAINS(r.out, "column 24");
}

TEST(InfoVerb, WrongTypeInSessionJson) {
  TempDir tmp;
  fs::path dir = writeSession(tmp / "s", true);
  writeText(dir / "session.json",
            R"({"format": "blurmatch.session/1", "camera": {"width": "abc", "height": 24, "bit_depth": 8}})");
  auto r = runBlurmatch({"info", dir.string(), "--json"});
  EXPECT_EQ(r.exitCode, 2);
  EXPECT_CONTAINS(r.err, (dir / "session.json").string() + ": camera.width: expected an integer from 1 to 32768, got \"abc\"");
  EXPECT_EQ(r.out, "");
}

TEST(InfoVerb, UnknownFormatVersion) {
  TempDir tmp;
  fs::path dir = writeSession(tmp / "s", true);
  writeText(dir / "session.json",
            R"({"format": "blurmatch.session/2", "camera": {"width": 32, "height": 24, "bit_depth": 8}})");
  auto r = runBlurmatch({"info", dir.string()});
  EXPECT_EQ(r.exitCode, 2);
  EXPECT_CONTAINS(r.err, "format \"blurmatch.session/2\" is not known (this build reads blurmatch.session/1)");
}

TEST(InfoVerb, BitDepthAboveThePng) {
  TempDir tmp;
  fs::path dir = writeSession(tmp / "s", true);
  SessionInfo twelve = info(true, 12);
  writeText(dir / "session.json", session::toJson(twelve).dump());
  auto r = runBlurmatch({"info", dir.string()});
  EXPECT_EQ(r.exitCode, 2);
  // Every frame is checked and listed, not only the first.
  EXPECT_CONTAINS(r.out, "unreadable 4 frame(s)");
  EXPECT_CONTAINS(r.out, "frame 0: " + (dir / "frames/000000.png").string());
  EXPECT_CONTAINS(r.out, "frame 3: " + (dir / "frames/000003.png").string());
  EXPECT_CONTAINS(r.out, "8-bit PNG but session.json says bit_depth 12");
}

TEST(InfoVerb, MissingImageNamesFileAndLine) {
  TempDir tmp;
  fs::path dir = writeSession(tmp / "s", true);
  fs::remove(dir / "frames/000002.png");
  auto r = runBlurmatch({"info", dir.string()});
  EXPECT_EQ(r.exitCode, 2);
  EXPECT_CONTAINS(r.out, "frame 2: " + (dir / "frames/000002.png").string() + ": no such file");
  EXPECT_CONTAINS(r.out, (dir / "frames.jsonl").string() + " line 3");
}

TEST(InfoVerb, SessionJsonThatIsAFolderIsRefused) {
  TempDir tmp;
  fs::path dir = writeSession(tmp / "s", true);
  fs::remove(dir / "session.json");
  fs::create_directory(dir / "session.json");
  auto r = runBlurmatch({"info", dir.string()});
  EXPECT_EQ(r.exitCode, 2);
  EXPECT_CONTAINS(r.err, (dir / "session.json").string() + ": not a regular file (a folder)");
}

TEST(InfoVerb, MissingArgumentIsUsageError) {
  auto r = runBlurmatch({"info"});
  EXPECT_EQ(r.exitCode, 2);
  EXPECT_CONTAINS(r.err, "SESSION");
}

}  // namespace
}  // namespace blurmatch

// Hostile and broken input: every case gives a clear error (exit 2
// for bad input) or a per-frame status, reads nothing outside the session, never
// crashes or hangs, and stays under 1 GB. Each verb runs under a 1 GiB address
// space limit and a kill timer, so a blow-up or a hang fails the test rather than
// the machine.
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <tuple>
#include <limits>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "config/files.h"
#include "tests/integration/test_capture_support.h"
#include "tests/support/scenes.h"
#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

namespace fs = std::filesystem;
using test::CommandResult;
using test::readText;
using test::TempDir;
using test::writeText;

const std::string kScene = test::smallScene("hostile", 7, 2);

// blurmatch under a 1 GiB address space and a 60 s kill timer.
CommandResult bounded(const std::vector<std::string>& args) {
  std::vector<std::string> argv{"prlimit", "--as=1073741824", "--", "timeout", "-s", "KILL", "60", BLURMATCH_BINARY};
  argv.insert(argv.end(), args.begin(), args.end());
  return test::runProgram(argv);
}

std::string replaceFirst(std::string text, const std::string& from, const std::string& to) {
  size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

class HostileInput : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    base_ = new TempDir("blurmatch-hostile");
    test::simulateSession(base_->path() / "scene.yaml", kScene, base_->path() / "session");
  }
  static void TearDownTestSuite() {
    delete base_;
    base_ = nullptr;
  }
  // A fresh copy of the valid session, and an "outside" folder beside it.
  fs::path session() {
    const fs::path dir = tmp_ / "s";
    if (!fs::exists(dir)) fs::copy(base_->path() / "session", dir, fs::copy_options::recursive);
    return dir;
  }
  fs::path outsideSecret() {
    const fs::path secret = tmp_ / "outside" / "secret.png";
    if (!fs::exists(secret)) {
      fs::create_directories(secret.parent_path());
      cv::Mat white(240, 320, CV_8UC1, cv::Scalar(255));
      EXPECT_TRUE(writePngGray(secret, white));
    }
    return secret;
  }
  void editLine(const fs::path& file, int line, const std::string& from, const std::string& to) {
    std::string text = readText(file);
    size_t start = 0;
    for (int i = 1; i < line; ++i) start = text.find('\n', start) + 1;
    size_t end = text.find('\n', start);
    std::string l = text.substr(start, end - start);
    text.replace(start, end - start, replaceFirst(l, from, to));
    writeText(file, text);
  }
  // The status and message of frame `index` in `blurmatch estimate S --json -`.
  std::pair<std::string, std::string> estimateStatus(const fs::path& dir, int64_t index, CommandResult* run = nullptr) {
    auto r = bounded({"estimate", dir.string(), "--json", "-"});
    if (run) *run = r;
    EXPECT_EQ(r.exitCode, 0) << r.err;
    auto j = nlohmann::json::parse(r.out, nullptr, false);
    if (j.is_discarded()) return {"", ""};
    for (const auto& f : j["frames"])
      if (f["index"] == index) return {f.value("status", ""), f.value("message", "")};
    return {"(absent)", ""};
  }
  static TempDir* base_;
  TempDir tmp_{"blurmatch-hostile-case"};
};
TempDir* HostileInput::base_ = nullptr;

// --- 1. Files stay inside the session ---------------------------------------

TEST_F(HostileInput, AFrameFileThatClimbsOutOfTheSessionIsRefusedByEveryVerb) {
  const fs::path dir = session();
  outsideSecret();
  editLine(dir / "frames.jsonl", 1, "frames/000000.png", "../outside/secret.png");
  auto info = bounded({"info", dir.string()});
  EXPECT_EQ(info.exitCode, 2);
  EXPECT_CONTAINS(info.out, "\"../outside/secret.png\" leaves the session folder");
  auto [status, message] = estimateStatus(dir, 0);
  EXPECT_EQ(status, "unreadable");
  EXPECT_CONTAINS(message, "leaves the session folder");
  EXPECT_EQ(estimateStatus(dir, 1).first, "ok");
  // composite never copies the outside image into its output.
  const fs::path out = tmp_ / "composite";
  auto c = bounded({"composite", dir.string(), "--object", "cube", "--cpu", "--out", out.string()});
  EXPECT_EQ(c.exitCode, 0) << c.err;
  EXPECT_CONTAINS(c.err, "leaves the session folder");
  EXPECT_FALSE(fs::exists(out / "frames/000000.png"));
  EXPECT_TRUE(fs::exists(out / "frames/000001.png"));
  auto index = nlohmann::json::parse(readText(out / "composite.json"));
  EXPECT_EQ(index["frames"][0]["result"], "skipped");
  EXPECT_NE(index["frames"][0]["why"].get<std::string>().find("leaves the session folder"), std::string::npos);
}

TEST_F(HostileInput, AbsolutePathsNulBytesAndLinksOutAreRefused) {
  const fs::path secret = outsideSecret();
  {
    const fs::path dir = session();
    editLine(dir / "frames.jsonl", 1, "frames/000000.png", "../../../../../etc/passwd");
    EXPECT_CONTAINS(bounded({"info", dir.string()}).out, "leaves the session folder");
    fs::remove_all(dir);
  }
  {
    const fs::path dir = session();
    editLine(dir / "frames.jsonl", 1, "frames/000000.png", "frames/000000.png\\u0000.txt");
    auto r = bounded({"info", dir.string()});
    EXPECT_EQ(r.exitCode, 2);
    EXPECT_CONTAINS(r.out, "the path contains a NUL byte");
    fs::remove_all(dir);
  }
  {
    const fs::path dir = session();
    fs::remove(dir / "frames/000000.png");
    fs::create_symlink(secret, dir / "frames/000000.png");
    auto r = bounded({"info", dir.string()});
    EXPECT_EQ(r.exitCode, 2);
    EXPECT_CONTAINS(r.out, "is a link to " + fs::canonical(secret).string() + ", outside the session folder");
    EXPECT_EQ(estimateStatus(dir, 0).first, "unreadable");
    fs::remove_all(dir);
  }
  {
    // A folder linked out of the session is as far out as a file.
    const fs::path dir = session();
    fs::rename(dir / "frames", tmp_ / "outside" / "frames");
    fs::create_directory_symlink(tmp_ / "outside" / "frames", dir / "frames");
    EXPECT_CONTAINS(bounded({"info", dir.string()}).out, "outside the session folder");
  }
}

TEST_F(HostileInput, CompositeOutputsNeverCollide) {
  const fs::path dir = session();
  fs::create_directories(dir / "a");
  fs::create_directories(dir / "b");
  fs::rename(dir / "frames/000000.png", dir / "a/x.png");
  fs::rename(dir / "frames/000001.png", dir / "b/x.png");
  editLine(dir / "frames.jsonl", 1, "frames/000000.png", "a/x.png");
  editLine(dir / "frames.jsonl", 2, "frames/000001.png", "b/x.png");
  const fs::path out = tmp_ / "composite";
  auto c = bounded({"composite", dir.string(), "--object", "cube", "--cpu", "--blur", "none", "--out", out.string()});
  ASSERT_EQ(c.exitCode, 0) << c.err;
  auto first = readPngGray(out / "frames/000000.png"), second = readPngGray(out / "frames/000001.png");
  ASSERT_TRUE(first && second);
  EXPECT_GT(cv::norm(*first, *second, cv::NORM_L1), 0.0) << "two frames, two outputs";
  EXPECT_TRUE(fs::exists(out / "contact.png"));
  // The index says what each frame got, and that the run finished.
  auto index = nlohmann::json::parse(readText(out / "composite.json"));
  EXPECT_FALSE(index.contains("incomplete")) << index.dump();
  ASSERT_EQ(index["frames"].size(), 2u);
  EXPECT_EQ(index["frames"][0]["output"], "frames/000000.png");
  EXPECT_EQ(index["frames"][1]["output"], "frames/000001.png");
}

// --- 2. Bounded by design ---------------------------------------------------

TEST_F(HostileInput, NumbersBeyondADoubleAreAnErrorNamingTheField) {
  {
    const fs::path dir = session();
    std::string info = replaceFirst(readText(dir / "session.json"), "\"fx\": 400.0", "\"fx\": 1e400");
    writeText(dir / "session.json", info);
    for (const char* verb : {"info", "estimate", "diagnose", "composite"}) {
      std::vector<std::string> args{verb, dir.string()};
      if (std::string(verb) == "composite") args.insert(args.end(), {"--object", "cube", "--out", (tmp_ / "o").string()});
      auto r = bounded(args);
      EXPECT_EQ(r.exitCode, 2) << verb << ": " << r.err;
      EXPECT_CONTAINS(r.err, "session.json: camera.fx: the number 1e400 is outside a double's range");
    }
    fs::remove_all(dir);
  }
  {
    const fs::path dir = session();
    editLine(dir / "truth.jsonl", 1, "\"r_px\":1.0", "\"r_px\":1e400");
    auto r = bounded({"estimate", dir.string()});
    EXPECT_EQ(r.exitCode, 2);
    EXPECT_CONTAINS(r.err, "truth.jsonl line 1: r_px: the number 1e400 is outside a double's range");
    fs::remove_all(dir);
  }
  {
    // frames.jsonl: one bad line costs its frame, named; the other frame is estimated.
    const fs::path dir = session();
    editLine(dir / "frames.jsonl", 1, "\"exposure_us\":8000.0", "\"exposure_us\":1e400");
    CommandResult run;
    EXPECT_EQ(estimateStatus(dir, 1, &run).first, "ok");
    EXPECT_CONTAINS(run.err, "frames.jsonl line 1: exposure_us: the number 1e400 is outside a double's range");
    EXPECT_EQ(bounded({"info", dir.string()}).exitCode, 2);
  }
}

TEST_F(HostileInput, DeepNestingDuplicateKeysAndOversizedHeadersAreRefused) {
  {
    const fs::path dir = session();
    writeText(dir / "session.json", "{\"a\":" + std::string(150000, '[') + std::string(150000, ']') + "}");
    auto r = bounded({"info", dir.string()});
    EXPECT_EQ(r.exitCode, 2);
    EXPECT_CONTAINS(r.err, "session.json: nested deeper than 64 levels");
    fs::remove_all(dir);
  }
  {
    const fs::path dir = session();
    writeText(dir / "session.json", replaceFirst(readText(dir / "session.json"), "\"fx\": 400.0,",
                                                 "\"fx\": 400.0, \"fx\": 900.0,"));
    auto r = bounded({"estimate", dir.string()});
    EXPECT_EQ(r.exitCode, 2);
    EXPECT_CONTAINS(r.err, "session.json: key \"camera.fx\" appears twice in one object");
    fs::remove_all(dir);
  }
  {
    // A width of 2^31 is named as written, not wrapped to a negative number.
    const fs::path dir = session();
    writeText(dir / "session.json", replaceFirst(readText(dir / "session.json"), "\"width\": 320", "\"width\": 2147483648"));
    auto r = bounded({"info", dir.string()});
    EXPECT_EQ(r.exitCode, 2);
    EXPECT_CONTAINS(r.err, "camera.width: 2147483648 is out of range [1, 32768]");
    fs::remove_all(dir);
  }
  {
    // A small PNG whose header claims 60000x60000 is refused before it is decoded.
    const fs::path dir = session();
    std::string png = readText(dir / "frames/000000.png");
    const unsigned char side[4] = {0x00, 0x00, 0xEA, 0x60};  // 60000, big-endian
    png.replace(16, 4, reinterpret_cast<const char*>(side), 4);
    png.replace(20, 4, reinterpret_cast<const char*>(side), 4);
    writeText(dir / "frames/000000.png", png);
    auto r = bounded({"info", dir.string()});
    EXPECT_EQ(r.exitCode, 2);
    EXPECT_CONTAINS(r.out, "the PNG header says 60000x60000");
    EXPECT_EQ(estimateStatus(dir, 0).first, "unreadable");
  }
}

TEST_F(HostileInput, DevicesAndFifosAreRefusedWithoutBlocking) {
  for (const char* name : {"session.json", "frames.jsonl", "truth.jsonl"}) {
    const fs::path dir = session();
    fs::remove(dir / name);
    fs::create_symlink("/dev/zero", dir / name);
    auto r = bounded({"estimate", dir.string()});
    EXPECT_EQ(r.exitCode, 2) << name << ": " << r.err;
    EXPECT_CONTAINS(r.err, std::string(name) + ": not a regular file (a character device)");
    fs::remove(dir / name);
    ASSERT_EQ(::mkfifo((dir / name).c_str(), 0600), 0);
    r = bounded({"info", dir.string()});
    EXPECT_EQ(r.exitCode, 2) << name << ": " << r.err;
    EXPECT_CONTAINS(r.err, std::string(name) + ": not a regular file (a FIFO)");
    fs::remove_all(dir);
  }
  const fs::path dir = session();
  fs::remove(dir / "frames/000001.png");
  ASSERT_EQ(::mkfifo((dir / "frames/000001.png").c_str(), 0600), 0);
  auto [status, message] = estimateStatus(dir, 1);
  EXPECT_EQ(status, "unreadable");
  EXPECT_CONTAINS(message, "not a regular file (a FIFO)");
}

TEST_F(HostileInput, YamlBombsDocumentsAndEmptyScenesAreRefusedAtOnce) {
  std::string bomb = "name: bomb\na0: &a0 [x, x, x, x, x, x, x, x, x, x]\n";
  for (int i = 1; i < 9; ++i) {
    bomb += "a" + std::to_string(i) + ": &a" + std::to_string(i) + " [";
    for (int k = 0; k < 10; ++k) bomb += (k ? ", *a" : "*a") + std::to_string(i - 1);
    bomb += "]\n";
  }
  const std::vector<std::pair<std::string, std::string>> cases = {
      {bomb + "frames: [*a8]\n", "its aliases (*name) expand to more than 100000 nodes; refused before they are expanded"},
      {std::string(kScene) + "---\nname: second\n", "line 8: a second YAML document"},
      {"", "the file is empty"},
      {"# only a comment\n", "the file is empty"},
      {"name: x\nname: y\n", "line 2: key \"name\" appears twice in one mapping (first at line 1)"},
      {"frames: " + std::string(100000, '[') + "\n", "nested deeper than 64 levels"},
      {replaceFirst(kScene, "width: 320, height: 240", "width: 8192, height: 8192"), "MiB to render"},
      {replaceFirst(kScene, "width: 320, height: 240", "width: 16384, height: 16384"), "a frame is at most 64 Mpx"},
      {replaceFirst(kScene, "r_px: 1.0", "r_px: 1e308"), "frames[0].r_px: must be <= 50"},
  };
  for (const auto& [yaml, needle] : cases) {
    writeText(tmp_ / "scene.yaml", yaml);
    auto r = bounded({"simulate", "--scene", (tmp_ / "scene.yaml").string(), "--out", (tmp_ / "out").string(),
                      "--overwrite"});
    EXPECT_EQ(r.exitCode, 2) << needle << ": " << r.err;
    EXPECT_CONTAINS(r.err, needle);
    EXPECT_EQ(r.err.find("line 0"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(tmp_ / "out" / "session.json")) << "refused before anything is written: " << needle;
  }
  // config check reads scenes' neighbours the same way: a bomb in a rig file.
  writeText(tmp_ / "rig.yaml", bomb);
  auto r = bounded({"config", "check", (tmp_ / "rig.yaml").string()});
  EXPECT_EQ(r.exitCode, 2);
  EXPECT_CONTAINS(r.err, "refused before they are expanded");
}

TEST_F(HostileInput, ConfigCheckReadsTheCalibrationItNames) {
  writeText(tmp_ / "rig.yaml", "camera:\n  calibration: /etc/passwd\n");
  auto passwd = bounded({"config", "check", (tmp_ / "rig.yaml").string()});
  EXPECT_EQ(passwd.exitCode, 2) << passwd.err;
  EXPECT_CONTAINS(passwd.err, "rig.yaml line 2: rig.camera.calibration: /etc/passwd");
  writeText(tmp_ / "rig.yaml", "camera:\n  calibration: /dev/zero\n");
  auto zero = bounded({"config", "check", (tmp_ / "rig.yaml").string()});
  EXPECT_EQ(zero.exitCode, 2);
  EXPECT_CONTAINS(zero.err, "/dev/zero is not a regular file");
}

TEST_F(HostileInput, AnObjBeyondTheTriangleCapIsRefused) {
  std::string obj;
  for (int i = 0; i < 3000; ++i) obj += "v " + std::to_string(i) + " 0 0\nv " + std::to_string(i) + " 1 0\nv " +
                                        std::to_string(i) + " 0 1\n";
  for (int i = 0; i < 3000; ++i)
    obj += "f " + std::to_string(3 * i + 1) + " " + std::to_string(3 * i + 2) + " " + std::to_string(3 * i + 3) + "\n";
  writeText(tmp_ / "big.obj", obj);
  auto r = bounded({"composite", session().string(), "--object", (tmp_ / "big.obj").string(), "--out",
                    (tmp_ / "o").string()});
  EXPECT_EQ(r.exitCode, 2) << r.err;
  EXPECT_CONTAINS(r.err, "more than 1024 triangles");
}

TEST_F(HostileInput, MarkerSizesOutOfAnyPrinterAreRefused) {
  for (const char* out : {"m.svg", "m.png"}) {
    auto r = bounded({"marker", "--id", "7", "--size-mm", "1e308", "--out", (tmp_ / out).string()});
    EXPECT_EQ(r.exitCode, 2);
    EXPECT_CONTAINS(r.err, "--size-mm 1e+308 is out of range [1, 10000]");
  }
}

// --- 4. Say what happened ---------------------------------------------------

TEST_F(HostileInput, CorruptPngsAndValuesAboveTheBitDepthAreFoundByInfo) {
  {
    const fs::path dir = session();
    const std::string png = readText(dir / "frames/000001.png");
    writeText(dir / "frames/000001.png", png.substr(0, png.size() / 2));  // the header is intact
    auto r = bounded({"info", dir.string()});
    EXPECT_EQ(r.exitCode, 2);
    EXPECT_CONTAINS(r.out, "frame 1: " + (dir / "frames/000001.png").string() + ": corrupt PNG");
    EXPECT_EQ(estimateStatus(dir, 1).first, "unreadable");
    fs::remove_all(dir);
  }
  {
    // 16-bit data with values above the declared 10 bits.
    const fs::path dir = session();
    std::string info = readText(dir / "session.json");
    info = replaceFirst(replaceFirst(info, "\"bit_depth\": 8", "\"bit_depth\": 10"), "\"Mono8\"", "\"Mono10\"");
    writeText(dir / "session.json", info);
    for (int i = 0; i < 2; ++i) {
      cv::Mat v(240, 320, CV_16UC1, cv::Scalar(i == 0 ? 4000 : 1000));
      ASSERT_TRUE(writePngGray(dir / ("frames/00000" + std::to_string(i) + ".png"), v));
    }
    auto r = bounded({"info", dir.string()});
    EXPECT_EQ(r.exitCode, 2);
    EXPECT_CONTAINS(r.out, "unreadable 1 frame(s)");
    EXPECT_CONTAINS(r.out, "holds values up to 4000, beyond bit_depth 10 (max 1023)");
  }
}

TEST_F(HostileInput, ACutLastLineIsSaidByEveryVerb) {
  const fs::path dir = session();
  std::string lines = readText(dir / "frames.jsonl");
  writeText(dir / "frames.jsonl", lines.substr(0, lines.size() - 20));
  auto e = bounded({"estimate", dir.string()});
  EXPECT_EQ(e.exitCode, 0) << e.err;
  EXPECT_CONTAINS(e.err, "frames.jsonl line 2: cut short");
  auto d = bounded({"diagnose", dir.string(), "--no-candidates"});
  EXPECT_CONTAINS(d.err, "frames.jsonl line 2: cut short");
}

TEST_F(HostileInput, AnInterruptedSimulateLeavesASessionMarkedIncomplete) {
  // simulate killed part way (SIGKILL: no handler runs): session.json says so.
  std::string scene = "name: long\ncamera: {width: 640, height: 480, fx: 800, fy: 800, bit_depth: 8}\n"
                      "marker: {size_m: 0.1, id: 7}\nframes:\n";
  for (int i = 0; i < 200; ++i) scene += "  - {r_px: 2.0, l_px: 3.0, rvec: [3.1416, 0, 0], tvec: [0, 0, 0.6]}\n";
  writeText(tmp_ / "long.yaml", scene);
  auto r = test::runProgram({"timeout", "-s", "KILL", "1.5", BLURMATCH_BINARY, "simulate", "--scene",
                             (tmp_ / "long.yaml").string(), "--out", (tmp_ / "killed").string(), "--jobs", "1"});
  ASSERT_EQ(r.exitCode, 137) << "the simulation should still be running when killed: " << r.err;
  auto info = bounded({"info", (tmp_ / "killed").string()});
  EXPECT_EQ(info.exitCode, 2);
  EXPECT_CONTAINS(info.out, "INCOMPLETE blurmatch.session/1 session");
  auto e = bounded({"estimate", (tmp_ / "killed").string()});
  EXPECT_CONTAINS(e.err, "the session is incomplete");
}

TEST_F(HostileInput, AKilledCompositeLeavesItsIndexMarkedIncomplete) {
  // The default scene's 12 frames of 640x480, composited on the CPU at 16 samples a
  // pixel: seconds of work, killed (SIGKILL: no handler runs) after the first frames.
  auto sim = test::runBlurmatch({"simulate", "--out", (tmp_ / "twelve").string(), "--jobs", "2"});
  ASSERT_EQ(sim.exitCode, 0) << sim.err;
  const fs::path out = tmp_ / "composite";
  test::Child composite({BLURMATCH_BINARY, "composite", (tmp_ / "twelve").string(), "--object", "twin", "--cpu",
                         "--samples", "16", "--out", out.string()});
  ASSERT_TRUE(composite.started());
  // Killed as soon as its first frame is written, long before its twelfth.
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (!fs::exists(out / "frames/000000.png") && std::chrono::steady_clock::now() < until)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  composite.kill(SIGKILL);
  ASSERT_TRUE(fs::exists(out / "frames/000000.png"));
  ASSERT_FALSE(fs::exists(out / "contact.png")) << "composite finished before it was killed";
  auto index = nlohmann::json::parse(readText(out / "composite.json"));
  EXPECT_TRUE(index.contains("incomplete")) << index.dump();
  EXPECT_FALSE(index.contains("frames")) << "the index of a run that did not finish lists nothing as done";
}

TEST_F(HostileInput, AReplayRendersOnlyWhatASceneCould) {
  const fs::path dir = session();
  writeText(dir / "session.json", replaceFirst(readText(dir / "session.json"), "\"full_well_e\": 10000.0",
                                               "\"full_well_e\": -5.0"));
  auto r = bounded({"simulate", "--replay", dir.string(), "--out", (tmp_ / "replay").string()});
  EXPECT_EQ(r.exitCode, 2) << r.err;
  EXPECT_CONTAINS(r.err, "session.json: hw_sim: noise.full_well_e: must be >= 1");
}

TEST_F(HostileInput, AnImplausibleCalibrationGivesAFrameStatusNotAPose) {
  const fs::path dir = session();
  std::string info = readText(dir / "session.json");
  info = replaceFirst(replaceFirst(info, "\"fx\": 400.0", "\"fx\": 2.0"), "\"fy\": 400.0", "\"fy\": 2.0");
  writeText(dir / "session.json", info);
  auto [status, message] = estimateStatus(dir, 0);
  EXPECT_EQ(status, "implausible_pose");
  EXPECT_CONTAINS(message, "focal lengths");
}

// --- 5. The same validation everywhere; text from files is data -------------

// Every frames.jsonl line through `change` (a JSON object each).
template <typename F>
void editFrames(const fs::path& dir, F change) {
  std::string out;
  std::string text = readText(dir / "frames.jsonl");
  size_t start = 0;
  for (int64_t i = 0; start < text.size(); ++i) {
    const size_t end = text.find('\n', start);
    auto j = nlohmann::json::parse(text.substr(start, end - start));
    change(i, j);
    out += j.dump() + "\n";
    start = end == std::string::npos ? text.size() : end + 1;
  }
  writeText(dir / "frames.jsonl", out);
}

TEST_F(HostileInput, DataBeyondTheDeclaredBitDepthIsNamedByInfoAndEstimate) {
  for (int bits : {4, 1}) {
    const fs::path dir = session();
    writeText(dir / "session.json",
              replaceFirst(readText(dir / "session.json"), "\"bit_depth\": 8", "\"bit_depth\": " + std::to_string(bits)));
    auto r = bounded({"info", dir.string()});
    EXPECT_EQ(r.exitCode, 2) << r.out;
    const std::string depth = "beyond bit_depth " + std::to_string(bits) + " (max " + std::to_string((1 << bits) - 1) + ")";
    EXPECT_CONTAINS(r.out, "frames 0..1 hold values up to ");  // the summary
    EXPECT_CONTAINS(r.out, depth);
    EXPECT_CONTAINS(r.out, "frame 1: " + (dir / "frames/000001.png").string() + " (" + (dir / "frames.jsonl").string() +
                               " line 2): holds values up to ");
    auto [status, message] = estimateStatus(dir, 0);
    EXPECT_EQ(status, "beyond_bit_depth") << message;
    EXPECT_CONTAINS(message, depth);
    fs::remove_all(dir);
  }
}

TEST_F(HostileInput, TimestampsThatRunBackwardsOrSpanTheWholeClockAreSaid) {
  {
    const fs::path dir = session();
    editFrames(dir, [](int64_t i, nlohmann::json& j) { j["timestamp_ns"] = int64_t(2'000'000'000) - i * 1'000'000'000; });
    auto r = bounded({"info", dir.string()});
    EXPECT_EQ(r.exitCode, 0) << r.out << r.err;  // a warning: the frames are all there
    EXPECT_CONTAINS(r.out, "timestamp_ns runs backwards 1 time (first at frame 1)");
    EXPECT_EQ(r.out.find("warnings   none"), std::string::npos) << r.out;
    EXPECT_EQ(r.out.find("-1 s"), std::string::npos) << r.out;
    EXPECT_EQ(r.out.find("fps"), std::string::npos) << r.out;
    fs::remove_all(dir);
  }
  {
    const fs::path dir = session();
    editFrames(dir, [](int64_t i, nlohmann::json& j) {
      j["timestamp_ns"] = i == 0 ? std::numeric_limits<int64_t>::min() : std::numeric_limits<int64_t>::max();
    });
    auto r = bounded({"info", dir.string()});
    EXPECT_CONTAINS(r.out, "more than ten years");
    EXPECT_EQ(r.out.find("fps"), std::string::npos) << r.out;
    EXPECT_EQ(r.out.find("warnings   none"), std::string::npos) << r.out;
    auto j = bounded({"info", dir.string(), "--json"});
    auto summary = nlohmann::json::parse(j.out, nullptr, false);
    ASSERT_FALSE(summary.is_discarded()) << j.out;
    EXPECT_TRUE(summary["time"]["mean_fps"].is_null());
    EXPECT_TRUE(summary["time"]["span_s"].is_null());
    fs::remove_all(dir);
  }
}

TEST_F(HostileInput, DiagnoseMotionExposureSaysWhatIsWrongWithTheTimesAndExposures) {
  {
    const fs::path dir = session();
    editFrames(dir, [](int64_t, nlohmann::json& j) { j["timestamp_ns"] = 1'700'000'000'000'000'000; });
    auto r = bounded({"diagnose", dir.string(), "--motion", "exposure", "--no-candidates"});
    EXPECT_EQ(r.exitCode, 2) << r.err;
    EXPECT_CONTAINS(r.err, "timestamp_ns is the same in all 2 frames");
    fs::remove_all(dir);
  }
  {
    const fs::path dir = session();
    editFrames(dir, [](int64_t, nlohmann::json& j) { j["exposure_us"] = 0.0; });
    auto r = bounded({"diagnose", dir.string(), "--motion", "exposure", "--no-candidates"});
    EXPECT_EQ(r.exitCode, 2) << r.err;
    EXPECT_CONTAINS(r.err, "exposure_us is 0 in every frame that gives it (2 of 2)");
    EXPECT_EQ(r.err.find("no exposure_us or timestamp_ns"), std::string::npos) << r.err;
    fs::remove_all(dir);
  }
}

TEST_F(HostileInput, AbsurdIntrinsicsOrMarkerSizeAreNamedAndThePsfIsStillEstimated) {
  for (const auto& [from, to, field] :
       {std::tuple<std::string, std::string, std::string>{"\"fx\": 400.0", "\"fx\": 1e-300", "camera.fx"},
        {"\"fx\": 400.0", "\"fx\": 1e308", "camera.fx"},
        {"\"cx\": 159.5", "\"cx\": -5000", "camera.cx"},
        {"\"size_m\": 0.1", "\"size_m\": 1e308", "marker.size_m"}}) {
    const fs::path dir = session();
    writeText(dir / "session.json", replaceFirst(readText(dir / "session.json"), from, to));
    CommandResult run;
    auto [status, message] = estimateStatus(dir, 0, &run);
    EXPECT_NE(status, "fit_failed") << to << ": " << message;
    EXPECT_CONTAINS(run.err, field);
    EXPECT_CONTAINS(run.err, "the PSF is estimated, the pose is not");
    auto j = nlohmann::json::parse(run.out, nullptr, false);
    ASSERT_FALSE(j.is_discarded());
    EXPECT_TRUE(j["frames"][0]["psf"]["r_px"].is_number()) << to << ": " << j["frames"][0].dump();
    auto info = bounded({"info", dir.string()});
    EXPECT_EQ(info.exitCode, 2) << to;
    EXPECT_CONTAINS(info.out, field);
    fs::remove_all(dir);
  }
}

TEST_F(HostileInput, TerminalEscapesInFilesArePrintedAsText) {
  const fs::path dir = session();
  std::string info = readText(dir / "session.json");
  const size_t at = info.find("\"source\": \"");
  ASSERT_NE(at, std::string::npos);
  info.insert(at + 11, "\\u001b]0;owned\\u0007\\u001b[2J");
  writeText(dir / "session.json", info);
  editFrames(dir, [](int64_t i, nlohmann::json& j) {
    if (i == 1) j["file"] = "frames/\x1b[31mred\xc2\x9b.png";
  });
  auto r = bounded({"info", dir.string()});
  EXPECT_EQ(r.exitCode, 2);
  EXPECT_EQ(r.out.find('\x1b'), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("\xc2\x9b"), std::string::npos) << r.out;
  EXPECT_CONTAINS(r.out, "\\x1b]0;owned\\x07\\x1b[2J");
  EXPECT_CONTAINS(r.out, "frames/\\x1b[31mred\\u009b.png");
  auto j = bounded({"info", dir.string(), "--json"});
  EXPECT_EQ(j.out.find('\x1b'), std::string::npos);
  auto e = bounded({"estimate", dir.string()});
  EXPECT_EQ(e.err.find('\x1b'), std::string::npos) << e.err;
  EXPECT_EQ(e.out.find('\x1b'), std::string::npos) << e.out;
  // A rig whose camera names and device IDs hold escape sequences.
  const fs::path rig = tmp_ / "rig";
  fs::create_directories(rig);
  fs::copy(base_->path() / "session", rig / "cam", fs::copy_options::recursive);
  writeText(rig / "rig.json", R"({"format": "blurmatch.rig/1", "cameras": [{"name": "cam",
    "device_id": "dev\u001b[2J", "session": "cam"}], "triggers": []})");
  auto g = bounded({"info", rig.string()});
  EXPECT_EQ(g.out.find('\x1b'), std::string::npos) << g.out;
  EXPECT_CONTAINS(g.out, "camera cam (dev\\x1b[2J)");
  // A camera name becomes part of file names (est.<name>.json): one with escapes is refused, and said as text.
  writeText(rig / "rig.json", R"({"format": "blurmatch.rig/1", "cameras": [{"name": "\u001b[31mcam\u001b[0m",
    "device_id": "dev", "session": "cam"}], "triggers": []})");
  auto n = bounded({"info", rig.string()});
  EXPECT_EQ(n.exitCode, 2) << n.out << n.err;
  EXPECT_EQ(n.out.find('\x1b'), std::string::npos) << n.out;
  EXPECT_EQ(n.err.find('\x1b'), std::string::npos) << n.err;
  EXPECT_CONTAINS(n.out + n.err, "cameras[0].name");
}

// --- Second round: linear parsers, every line end -----------------------------

std::string allLineEnds(std::string text, const std::string& ending) {
  for (size_t at = text.find('\n'); at != std::string::npos; at = text.find('\n', at + ending.size()))
    text.replace(at, 1, ending);
  return text;
}

// `[{},{},...]` of about `bytes`: 1.4 million objects in 4 MiB.
std::string emptyObjects(size_t bytes) {
  std::string text = "[";
  while (text.size() + 4 < bytes) text += "{},";
  text.back() = ']';
  return text;
}

TEST_F(HostileInput, CrOnlyAndCrLfSessionsAreReadWholeByInfo) {
  // CR-only frames.jsonl was one "cut" line: every frame dropped, and info said valid.
  for (const std::string ending : {"\r", "\r\n"}) {
    const fs::path dir = tmp_ / ("s" + std::to_string(ending.size()));
    fs::copy(session(), dir, fs::copy_options::recursive);
    for (const char* name : {"frames.jsonl", "truth.jsonl"})
      writeText(dir / name, "\xEF\xBB\xBF" + allLineEnds(readText(dir / name), ending));
    auto r = bounded({"info", dir.string(), "--json"});
    EXPECT_EQ(r.exitCode, 0) << r.out << r.err;
    auto j = nlohmann::json::parse(r.out, nullptr, false);
    ASSERT_FALSE(j.is_discarded()) << r.out;
    EXPECT_EQ(j["valid"], true);
    EXPECT_EQ(j["frames"]["total"], 2);
    EXPECT_EQ(j["warnings"], nlohmann::json::array());
  }
}

TEST_F(HostileInput, MillionsOfEmptyObjectsAreReadOrRefusedAtOnce) {
  // 1.4 million `{}` in 4 MiB: the old parser took minutes (quadratic); each is
  // refused here, for the memory its DOM would take, within the 60 s timer.
  const fs::path dir = session();
  const std::string objects = emptyObjects(4 * 1024 * 1024 - 4096);
  std::string info = readText(dir / "session.json");
  const std::string original = info;
  info.insert(info.rfind('}'), ", \"x\": " + objects);
  writeText(dir / "session.json", info);
  auto r = bounded({"info", dir.string()});
  EXPECT_EQ(r.exitCode, 2) << r.err;
  EXPECT_CONTAINS(r.err, (dir / "session.json").string() + ": its JSON values would take more than");

  // A frames.jsonl line of them costs that frame: info lists the line and says invalid.
  writeText(dir / "session.json", original);
  std::string frames = readText(dir / "frames.jsonl");
  const std::string firstLine = frames.substr(0, frames.find('\n'));
  frames.replace(0, firstLine.size(), firstLine.substr(0, firstLine.size() - 1) + ", \"x\": " + objects + "}");
  writeText(dir / "frames.jsonl", frames);
  r = bounded({"info", dir.string()});
  EXPECT_EQ(r.exitCode, 2) << r.err;
  EXPECT_CONTAINS(r.out, (dir / "frames.jsonl").string() + " line 1: its JSON values would take more than");

  // And composite --estimate with a file of them.
  writeText(tmp_ / "estimate.json", "{\"psf_family\": \"exact\", \"frames\": " + objects + "}");
  r = bounded({"composite", session().string(), "--object", "twin", "--estimate", (tmp_ / "estimate.json").string(), "--out",
               (tmp_ / "o").string(), "--cpu"});
  EXPECT_EQ(r.exitCode, 2) << r.err;
  EXPECT_CONTAINS(r.err, (tmp_ / "estimate.json").string() + ": its JSON values would take more than");
}

TEST_F(HostileInput, AReplayOfHundredsOfThousandsOfLinesReachesItsChecksAtOnce) {
  // 300,000 truth and frame lines: the replay's matching was quadratic, before any
  // check. The last truth line has no exposure anywhere: refused by name, at once.
  const fs::path dir = session();
  std::string frames, truth;
  for (int i = 0; i < 300'000; ++i) {
    const std::string n = std::to_string(i);
    if (i + 1 < 300'000) frames += "{\"index\":" + n + ",\"status\":\"missing\",\"exposure_us\":8000}\n";
    truth += "{\"index\":" + n + ",\"r_px\":1,\"l_px\":0.5,\"theta_rad\":0,\"rvec\":[3.1416,0,0],\"tvec\":[0,0,0.6]}\n";
  }
  writeText(dir / "frames.jsonl", frames);
  writeText(dir / "truth.jsonl", truth);
  auto r = bounded({"simulate", "--replay", dir.string(), "--out", (tmp_ / "replay").string()});
  EXPECT_EQ(r.exitCode, 2) << r.err;
  EXPECT_CONTAINS(r.err, "truth.jsonl frame 299999: no exposure_us in frames.jsonl or truth.jsonl");
}

}  // namespace
}  // namespace blurmatch

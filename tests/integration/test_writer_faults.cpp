// Faults while writing, for the verbs that write and have
// no test of their own here yet: simulate, estimate, composite and diagnose
// (capture and run: test_capture_cli.cpp, test_session_kill.cpp). A full disk
// (RLIMIT_FSIZE, as prlimit sets it: a write past the limit fails with EFBIG,
// as on a full disk), SIGTERM and SIGINT (Ctrl-C) part way: every output is
// either complete or marked incomplete, never silently partial, and no
// temporary file is left beside it.
#include <chrono>
#include <csignal>
#include <filesystem>
#include <functional>
#include <string>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "session/camera_model_file.h"
#include "tests/integration/test_capture_support.h"
#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

namespace fs = std::filesystem;
using test::runProgram;
using test::TempDir;

// No "NAME.tmp<pid>-<hex>" is left in `dir` (writeFileAtomic's temporaries).
void expectNoTemporaries(const fs::path& dir) {
  if (!fs::exists(dir)) return;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << "left behind: " << e.path();
}

// `verb args` under a file-size limit of `bytes` (SIGXFSZ ignored, as the shell's trap leaves it across exec).
test::CommandResult withFullDisk(size_t bytes, const std::vector<std::string>& args) {
  std::string cmd = "trap '' XFSZ; exec prlimit --fsize=" + std::to_string(bytes) + " " + BLURMATCH_BINARY;
  for (const auto& a : args) cmd += " '" + a + "'";
  return runProgram({"sh", "-c", cmd});
}

// Runs `args`, sends `sig` once `ready()` holds (or after `delay`), and waits.
int interrupted(const std::vector<std::string>& args, int sig, const std::function<bool()>& ready,
                std::chrono::milliseconds delay = std::chrono::milliseconds(0)) {
  std::vector<std::string> argv{BLURMATCH_BINARY};
  argv.insert(argv.end(), args.begin(), args.end());
  test::Child child(argv);
  EXPECT_TRUE(child.started());
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (!ready() && std::chrono::steady_clock::now() < until) std::this_thread::sleep_for(std::chrono::milliseconds(2));
  std::this_thread::sleep_for(delay);
  return child.kill(sig);
}

class WriterFaults : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir("blurmatch-writer-faults");
    // The default scene: 12 frames of 640x480 with truth.
    auto r = test::runBlurmatch({"simulate", "--out", (*dir_ / "s").string(), "--jobs", "2"});
    ASSERT_EQ(r.exitCode, 0) << r.err;
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  void SetUp() override {
    if (!test::programExists("prlimit")) GTEST_SKIP() << "prlimit (util-linux) not installed";
  }
  static fs::path session() { return *dir_ / "s"; }
  static fs::path tmp(const std::string& name) { return *dir_ / name; }
  static TempDir* dir_;
};
TempDir* WriterFaults::dir_ = nullptr;

std::string longScene() {
  std::string scene = "name: long\ncamera: {width: 640, height: 480, fx: 800, fy: 800, bit_depth: 8}\n"
                      "marker: {size_m: 0.1, id: 7}\nframes:\n";
  for (int i = 0; i < 200; ++i) scene += "  - {r_px: 2.0, l_px: 3.0, rvec: [3.1416, 0, 0], tvec: [0, 0, 0.6]}\n";
  return scene;
}

TEST_F(WriterFaults, SimulateOnAFullDiskFailsAndItsSessionSaysIncomplete) {
  const fs::path out = tmp("sim-full");
  auto r = withFullDisk(20000, {"simulate", "--out", out.string()});  // a frame's PNG is larger
  EXPECT_EQ(r.exitCode, 1) << r.err;
  EXPECT_NE(r.err.find(out.string()), std::string::npos) << "names what it could not write: " << r.err;
  auto info = test::runBlurmatch({"info", out.string()});
  EXPECT_EQ(info.exitCode, 2) << info.out;
  EXPECT_NE(info.out.find("INCOMPLETE"), std::string::npos) << info.out;
  expectNoTemporaries(out);
}

TEST_F(WriterFaults, SimulateStoppedBySigtermOrCtrlCLeavesItsSessionMarkedIncomplete) {
  test::writeText(tmp("long.yaml"), longScene());
  for (int sig : {SIGTERM, SIGINT}) {
    const fs::path out = tmp("sim-signal-" + std::to_string(sig));
    const int status = interrupted({"simulate", "--scene", tmp("long.yaml").string(), "--out", out.string()}, sig,
                                   [&] { return fs::exists(out / "frames" / "000002.png"); });
    EXPECT_NE(status, 0) << "signal " << sig;
    auto info = test::runBlurmatch({"info", out.string()});
    EXPECT_EQ(info.exitCode, 2) << info.out;
    EXPECT_NE(info.out.find("INCOMPLETE"), std::string::npos) << "signal " << sig << ": " << info.out;
  }
}

TEST_F(WriterFaults, EstimateOnAFullDiskWritesNoPartialFile) {
  const fs::path json = tmp("est-full.json"), csv = tmp("est-full.csv");
  auto r = withFullDisk(4000, {"estimate", session().string(), "--json", json.string(), "--csv", csv.string()});
  EXPECT_EQ(r.exitCode, 1) << r.err;
  EXPECT_NE(r.err.find("est-full"), std::string::npos) << r.err;
  for (const auto& f : {json, csv})
    if (fs::exists(f)) EXPECT_LE(fs::file_size(f), 4000u);  // only what fitted whole
  if (fs::exists(json)) EXPECT_NO_THROW({ const auto parsed = nlohmann::json::parse(test::readText(json)); (void)parsed; });
  expectNoTemporaries(dir_->path());
}

TEST_F(WriterFaults, EstimateStoppedBySigtermLeavesNothingOrAWholeFile) {
  for (int sig : {SIGTERM, SIGINT}) {
    const fs::path json = tmp("est-signal-" + std::to_string(sig) + ".json");
    (void)interrupted({"estimate", session().string(), "--jobs", "1", "--json", json.string()}, sig, [] { return true; },
                      std::chrono::milliseconds(40));
    if (fs::exists(json)) {
      const auto j = nlohmann::json::parse(test::readText(json));
      EXPECT_EQ(j["frames"].size(), 12u) << "a file that exists is the whole estimate";
    }
  }
  expectNoTemporaries(dir_->path());
}

TEST_F(WriterFaults, CompositeOnAFullDiskFailsAndItsIndexSaysIncomplete) {
  const fs::path out = tmp("comp-full");
  auto r = withFullDisk(60000, {"composite", session().string(), "--object", "twin", "--cpu", "--out", out.string()});
  EXPECT_EQ(r.exitCode, 1) << r.err;
  ASSERT_TRUE(fs::exists(out / "composite.json"));
  const auto index = nlohmann::json::parse(test::readText(out / "composite.json"));
  EXPECT_TRUE(index.contains("incomplete")) << index.dump();
  expectNoTemporaries(out);
}

TEST_F(WriterFaults, CompositeStoppedBySigtermOrCtrlCLeavesItsIndexMarkedIncomplete) {
  for (int sig : {SIGTERM, SIGINT}) {
    const fs::path out = tmp("comp-signal-" + std::to_string(sig));
    (void)interrupted({"composite", session().string(), "--object", "twin", "--cpu", "--samples", "16", "--out",
                       out.string()},
                      sig, [&] { return fs::exists(out / "frames" / "000000.png"); });
    ASSERT_TRUE(fs::exists(out / "composite.json"));
    const auto index = nlohmann::json::parse(test::readText(out / "composite.json"));
    EXPECT_TRUE(index.contains("incomplete") || (index.contains("frames") && index["frames"].size() == 12u))
        << "signal " << sig << ": " << index.dump();
    EXPECT_FALSE(fs::exists(out / "contact.png") && index.contains("incomplete"));
  }
}

TEST_F(WriterFaults, DiagnoseOnAFullDiskWritesNoPartialReportJsonOrModel) {
  const fs::path json = tmp("diag-full.json"), model = tmp("diag-full.yaml"), report = tmp("diag-full-report");
  auto r = withFullDisk(20000, {"diagnose", session().string(), "--no-candidates", "--json", json.string(),
                                "--save-model", model.string(), "--report", report.string()});
  EXPECT_EQ(r.exitCode, 1) << r.err;
  if (fs::exists(json)) EXPECT_NO_THROW({ const auto parsed = nlohmann::json::parse(test::readText(json)); (void)parsed; });
  if (fs::exists(model)) EXPECT_TRUE(session::readCameraModel(model.string()).hasValue());
  if (fs::exists(report / "index.html")) EXPECT_NE(test::readText(report / "index.html").find("</html>"), std::string::npos);
  EXPECT_FALSE(fs::exists(report / "index.html")) << "the report is larger than the limit: it cannot be whole";
  expectNoTemporaries(dir_->path());
}

TEST_F(WriterFaults, DiagnoseStoppedBySigtermLeavesNothingOrWholeFiles) {
  for (int sig : {SIGTERM, SIGINT}) {
    const fs::path json = tmp("diag-signal-" + std::to_string(sig) + ".json");
    const fs::path model = tmp("diag-signal-" + std::to_string(sig) + ".yaml");
    (void)interrupted({"diagnose", session().string(), "--json", json.string(), "--save-model", model.string()}, sig,
                      [] { return true; }, std::chrono::milliseconds(300));
    if (fs::exists(json)) EXPECT_NO_THROW({ const auto parsed = nlohmann::json::parse(test::readText(json)); (void)parsed; });
    if (fs::exists(model)) EXPECT_TRUE(session::readCameraModel(model.string()).hasValue());
  }
  expectNoTemporaries(dir_->path());
}

}  // namespace
}  // namespace blurmatch

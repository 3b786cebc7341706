// `blurmatch batch --engine slurm` on a one-node cluster started here
// (scripts/slurm-local.sh): the same summary as the local engine field for
// field, a corrupt session failing alone and never resubmitted, an array task
// killed mid-run (scancel) resubmitted with nothing lost or duplicated, and a
// rerun that submits nothing. Skipped, with the reason, where the cluster cannot
// start (not root, no packages); where CI or BLURMATCH_REQUIRE_SLURM is set, that
// is a failure instead.
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/integration/batch_support.h"
#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

using test::runBlurmatch;
using test::runProgram;
using test::TempDir;
namespace fs = std::filesystem;

const std::string kTinyScene = test::tinyBatchScene("tiny");

using test::readJson;

using test::withoutTimings;

bool slurmRequired() { return std::getenv("CI") != nullptr || std::getenv("BLURMATCH_REQUIRE_SLURM") != nullptr; }

class BatchSlurm : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const std::string script = (test::sourceDir() / "scripts" / "slurm-local.sh").string();
    if (::geteuid() != 0) {
      skipReason_ = "not root: scripts/slurm-local.sh starts munged, slurmctld and slurmd as root";
      return;
    }
    const auto r = runProgram({"bash", script, "start"});
    if (r.exitCode == 77) {
      skipReason_ = "scripts/slurm-local.sh cannot start a cluster here: " + r.err;
      return;
    }
    startError_ = r.exitCode == 0 ? "" : "scripts/slurm-local.sh start failed (" + std::to_string(r.exitCode) + "): " + r.out + r.err;
  }
  // The cluster is left running: the suite's tests may run in parallel processes
  // (ctest -j), each starting it (the script serialises starts and returns when
  // it is up); `scripts/slurm-local.sh stop` ends it.
  void SetUp() override {
    if (!skipReason_.empty()) {
      if (slurmRequired()) FAIL() << skipReason_ << " (CI / BLURMATCH_REQUIRE_SLURM is set: it must run)";
      GTEST_SKIP() << skipReason_;
    }
    ASSERT_TRUE(startError_.empty()) << startError_;
  }
  static std::string skipReason_, startError_;
};
std::string BatchSlurm::skipReason_, BatchSlurm::startError_;

TEST_F(BatchSlurm, SameSummaryAsTheLocalEngineAndACorruptSessionFailsAlone) {
  TempDir dir("blurmatch-batch-slurm");
  test::writeText(dir / "tiny.yaml", kTinyScene);
  for (const char* s : {"good", "broken"}) {
    const auto r = runBlurmatch({"simulate", "--scene", (dir / "tiny.yaml").string(), "--out",
                                 (dir / "data" / "rigB" / s).string()});
    ASSERT_EQ(r.exitCode, 0) << r.err;
  }
  test::writeText(dir / "data" / "rigB" / "broken" / "session.json", "{\"format\": \"blurmatch.session/1\", \"camera\": ");
  test::writeText(dir / "m.yaml",
                  "steps: [estimate]\n"
                  "sessions: [{path: data/rigB/*}]\n"
                  "scenes:\n"
                  "  - scene: tiny.yaml\n"
                  "    steps: [estimate, truth]\n"
                  "    grid: {\"frames[*].r_px\": [0.5, 1.0, 1.5, 2.0, 2.5, 3.0], seed: [1, 2, 3]}\n");
  auto local = runBlurmatch({"batch", (dir / "m.yaml").string(), "--out", (dir / "local").string(), "--jobs", "2"});
  EXPECT_EQ(local.exitCode, 1) << local.err;
  auto slurm = runBlurmatch({"batch", (dir / "m.yaml").string(), "--out", (dir / "slurm").string(), "--engine", "slurm",
                             "--slurm-args", "--partition=batch --time=10"});
  EXPECT_EQ(slurm.exitCode, 1) << slurm.out << slurm.err;
  EXPECT_NE(slurm.err.find("20 items (array 0-19)"), std::string::npos) << slurm.err;
  const auto a = withoutTimings(readJson(dir / "local" / "summary.json"));
  const auto b = withoutTimings(readJson(dir / "slurm" / "summary.json"));
  EXPECT_EQ(b["items"], 20);
  EXPECT_EQ(b["ok"], 19);
  ASSERT_EQ(a["rows"].size(), b["rows"].size());
  for (size_t i = 0; i < a["rows"].size(); ++i) EXPECT_EQ(a["rows"][i], b["rows"][i]) << "row " << i;
  // Every record says Slurm ran it, its steps on the one CPU a task gets
  // without --cpus-per-task (SLURM_CPUS_PER_TASK unset).
  for (const auto& e : fs::directory_iterator(dir / "slurm" / "items")) {
    ASSERT_NE(e.path().filename().string()[0], '.') << e.path();
    const auto rec = readJson(e.path() / "item.json");
    EXPECT_EQ(rec["attempt"].get<std::string>().rfind("slurm:", 0), 0u);
    for (const auto& step : rec["steps"])
      if (step["step"] == "estimate") EXPECT_EQ(step["jobs"], 1) << e.path() << ": " << step.dump();
  }
  // The corrupt session failed on its own input: one round, nothing resubmitted.
  const auto jobs = readJson(dir / "slurm" / "slurm" / "jobs.json");
  EXPECT_EQ(jobs.size(), 1u) << jobs.dump();

  // A rerun submits nothing.
  slurm = runBlurmatch({"batch", (dir / "m.yaml").string(), "--out", (dir / "slurm").string(), "--engine", "slurm"});
  EXPECT_NE(slurm.err.find("19 done already, 1 failed on their input before"), std::string::npos) << slurm.err;
  EXPECT_EQ(slurm.err.find("Slurm job"), std::string::npos) << slurm.err;
  EXPECT_EQ(readJson(dir / "slurm" / "slurm" / "jobs.json").size(), 1u);
}

TEST_F(BatchSlurm, AKilledArrayTaskIsResubmittedAndNothingIsLostOrDuplicated) {
  TempDir dir("blurmatch-batch-slurm");
  // Item 2 renders three frames at 64 samples a pixel (seconds of work), the
  // others at 8 to 10 (a tenth of a second): the cancel below must reach the
  // task while it runs, on a loaded machine too (a CI run once saw the task of
  // a one-frame item finish between squeue showing it RUNNING and scancel).
  const std::string frame =
      "  - {r_px: 1.5, l_px: 1.0, theta_rad: 0.6, rvec: [3.39, 0.15, 0.1], tvec: [0.004, -0.002, 0.50], exposure_us: "
      "8000}\n";
  test::writeText(dir / "tiny.yaml", kTinyScene + frame + frame);
  test::writeText(dir / "m.yaml",
                  "steps: [estimate, truth]\n"
                  "scenes:\n"
                  "  - scene: tiny.yaml\n"
                  "    grid: {render.samples_per_px: [8, 9, 64, 10]}\n");
  test::CommandResult result;
  std::thread batch([&] {
    result = runBlurmatch({"batch", (dir / "m.yaml").string(), "--out", (dir / "out").string(), "--engine", "slurm",
                           "--retries", "2"});
  });
  struct Joiner {
    std::thread& t;
    ~Joiner() {
      if (t.joinable()) t.join();
    }
  } joiner{batch};
  // The batch's own job (another test's array may share the queue), then its
  // task 2 once it runs: scancel it mid-run.
  const fs::path jobsFile = dir / "out" / "slurm" / "jobs.json";
  std::string job;
  for (int i = 0; i < 1200 && job.empty(); ++i) {
    if (fs::exists(jobsFile)) {
      try {
        job = readJson(jobsFile)[0]["job"].get<std::string>();
      } catch (const std::exception&) {
      }
    }
    if (job.empty()) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ASSERT_FALSE(job.empty()) << "the batch never submitted its array";
  const std::string task = job + "_2";
  bool running = false;
  for (int i = 0; i < 1200 && !running; ++i) {
    const auto q = runProgram({"squeue", "-h", "-r", "-j", job, "-o", "%i %T"});
    running = q.out.find(task + " RUNNING") != std::string::npos;
    if (!running) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ASSERT_TRUE(running) << "array task " << task << " never ran";
  const auto cancel = runProgram({"scancel", task});
  EXPECT_EQ(cancel.exitCode, 0) << cancel.err;
  batch.join();
  EXPECT_EQ(result.exitCode, 0) << result.out << result.err;
  EXPECT_NE(result.err.find("resubmission 1"), std::string::npos) << result.err;
  const auto jobs = readJson(dir / "out" / "slurm" / "jobs.json");
  ASSERT_EQ(jobs.size(), 2u) << jobs.dump();
  EXPECT_EQ(jobs[1]["items"], nlohmann::json::array({2}));
  const auto summary = readJson(dir / "out" / "summary.json");
  EXPECT_EQ(summary["ok"], 4);
  // Each item once, whole; the killed attempt's temporary folder gone.
  int folders = 0;
  for (const auto& e : fs::directory_iterator(dir / "out" / "items")) {
    EXPECT_NE(e.path().filename().string()[0], '.') << e.path();
    ++folders;
  }
  EXPECT_EQ(folders, 4);
  const auto rec = readJson(dir / "out" / "items" / "tiny-002" / "item.json");
  EXPECT_EQ(rec["attempt"], "slurm:" + jobs[1]["job"].get<std::string>() + "_2");
  EXPECT_EQ(rec["status"], "ok");
}

}  // namespace
}  // namespace blurmatch

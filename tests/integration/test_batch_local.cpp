// `blurmatch batch` on the local engine: 20 simulated items and three sessions,
// one of them corrupt; the rerun that does nothing; a changed input that redoes
// its item alone; `batch report` rebuilding the summary from the items.
#include <sched.h>

#include <chrono>
#include <filesystem>
#include <map>
#include <string>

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

std::map<std::string, int64_t> finishTimes(const fs::path& out) {
  std::map<std::string, int64_t> t;
  for (const auto& e : fs::directory_iterator(out / "items")) {
    if (e.path().filename().string()[0] == '.') continue;
    t[e.path().filename().string()] = readJson(e.path() / "item.json")["finished_ns"].get<int64_t>();
  }
  return t;
}

// The rows without what differs between two runs of the same items (timings).
using test::withoutTimings;

TEST(BatchLocal, TwentyItemsACorruptSessionAndARerunThatDoesNothing) {
  TempDir dir("blurmatch-batch");
  test::writeText(dir / "tiny.yaml", kTinyScene);
  for (const char* s : {"good1", "good2", "broken"}) {
    const auto r = runBlurmatch({"simulate", "--scene", (dir / "tiny.yaml").string(), "--out",
                                 (dir / "data" / "rigA" / s).string()});
    ASSERT_EQ(r.exitCode, 0) << r.err;
  }
  test::writeText(dir / "data" / "rigA" / "broken" / "session.json", "{\"format\": \"blurmatch.session/1\", \"camera\": ");
  test::writeText(dir / "m.yaml",
                  "steps: [estimate]\n"
                  "sessions:\n"
                  "  - path: data/rigA/*\n"
                  "scenes:\n"
                  "  - scene: tiny.yaml\n"
                  "    steps: [estimate, truth]\n"
                  "    grid: {\"frames[*].r_px\": [0.5, 1.0, 1.5, 2.0, 3.0], seed: [1, 2, 3, 4]}\n");
  const fs::path out = dir / "out";
  const auto t0 = std::chrono::steady_clock::now();
  auto r = runBlurmatch({"batch", (dir / "m.yaml").string(), "--out", out.string(), "--jobs", "2"});
  const double firstSecs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(r.exitCode, 1) << r.out << r.err;  // one item failed
  EXPECT_NE(r.err.find("23 items: 0 done already, 23 to run"), std::string::npos) << r.err;
  const auto summary = readJson(out / "summary.json");
  EXPECT_EQ(summary["items"], 23);
  EXPECT_EQ(summary["ok"], 22);
  EXPECT_EQ(summary["failed"], 1);
  int scenes = 0;
  for (const auto& row : summary["rows"]) {
    const std::string id = row["id"];
    if (id.rfind("broken-", 0) == 0) {
      // The corrupt session fails alone, on its input, with the file named.
      EXPECT_EQ(row["status"], "failed");
      EXPECT_EQ(row["failure"], "input");
      EXPECT_EQ(row["failed_step"], "estimate");
      EXPECT_NE(row["message"].get<std::string>().find("session.json"), std::string::npos) << row["message"];
      EXPECT_TRUE(fs::exists(out / "items" / id / "log.txt"));
      continue;
    }
    EXPECT_EQ(row["status"], "ok") << row.dump();
    EXPECT_EQ(row["frames_estimated"], 1) << row.dump();
    if (row["kind"] == "scene") {
      ++scenes;
      // Each simulated item's estimate against the simulator's truth.
      EXPECT_LT(row["r_abs_error_median_px"].get<double>(), 0.15) << row.dump();
      EXPECT_LT(row["l_abs_error_median_px"].get<double>(), 0.2) << row.dump();
    } else {
      EXPECT_EQ(row["rig"], "rigA");
      EXPECT_NEAR(row["r_median_px"].get<double>(), 1.5, 0.15) << row.dump();
      EXPECT_EQ(row["session_start_ns"], 1765000000000000000LL);
    }
  }
  EXPECT_EQ(scenes, 20);
  // The grid's r reaches the estimate: item 0 is r 0.5, item 16 is r 3.0.
  for (const auto& row : summary["rows"]) {
    if (row["id"] == "tiny-000") EXPECT_NEAR(row["r_median_px"].get<double>(), 0.5, 0.15);
    if (row["id"] == "tiny-016") EXPECT_NEAR(row["r_median_px"].get<double>(), 3.0, 0.15);
  }
  // No temporary folder is left.
  for (const auto& e : fs::directory_iterator(out / "items"))
    EXPECT_NE(e.path().filename().string()[0], '.') << e.path();
  const std::string csv = test::readText(out / "summary.csv");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 24);

  // The rerun does no work: every record stays as it was.
  const auto before = finishTimes(out);
  const auto t1 = std::chrono::steady_clock::now();
  r = runBlurmatch({"batch", (dir / "m.yaml").string(), "--out", out.string(), "--jobs", "2"});
  const double rerunSecs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
  EXPECT_EQ(r.exitCode, 1) << r.err;
  EXPECT_NE(r.err.find("22 done already, 1 failed on their input before"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("0 to run"), std::string::npos) << r.err;
  EXPECT_EQ(finishTimes(out), before);
  EXPECT_LT(rerunSecs, firstSecs / 4) << "first " << firstSecs << " s, rerun " << rerunSecs << " s";
  EXPECT_EQ(withoutTimings(readJson(out / "summary.json")), withoutTimings(summary));

  // A changed input redoes its item alone.
  std::string frames = test::readText(dir / "data" / "rigA" / "good2" / "frames.jsonl");
  frames.replace(frames.find("\"index\""), 7, "\"gain_db\": 0.0, \"index\"");
  test::writeText(dir / "data" / "rigA" / "good2" / "frames.jsonl", frames);
  r = runBlurmatch({"batch", (dir / "m.yaml").string(), "--out", out.string(), "--jobs", "2"});
  EXPECT_NE(r.err.find("21 done already, 1 failed on their input before (--retry-failed runs them), 1 to run"),
            std::string::npos)
      << r.err;
  const auto after = finishTimes(out);
  int changed = 0;
  for (const auto& [id, t] : after) {
    if (t != before.at(id)) {
      ++changed;
      EXPECT_EQ(id.rfind("good2-", 0), 0u) << id;
    }
  }
  EXPECT_EQ(changed, 1);

  // The summary, rebuilt from the items alone.
  fs::remove(out / "summary.json");
  fs::remove(out / "report" / "index.html");
  r = runBlurmatch({"batch", "report", out.string()});
  EXPECT_EQ(r.exitCode, 1) << r.err;  // it lists the failed item
  EXPECT_NE(r.out.find("23 items: 22 ok, 1 failed"), std::string::npos) << r.out;
  EXPECT_TRUE(fs::exists(out / "report" / "index.html"));
  auto rebuilt = withoutTimings(readJson(out / "summary.json"));
  auto expected = withoutTimings(summary);
  EXPECT_EQ(rebuilt["rows"].size(), expected["rows"].size());

  r = runBlurmatch({"batch", "status", out.string()});
  EXPECT_EQ(r.exitCode, 0) << r.err;
  EXPECT_NE(r.out.find("23 items: done 22 failed_on_input 1"), std::string::npos) << r.out;
}

// A rig folder gives an item per camera; every step with its options, its
// outputs in the item's folder.
TEST(BatchLocal, EveryStepOnARigFolder) {
  TempDir dir("blurmatch-batch");
  test::writeText(dir / "tiny.yaml", kTinyScene);
  for (const char* cam : {"camA", "camB"}) {
    const auto r = runBlurmatch({"simulate", "--scene", (dir / "tiny.yaml").string(), "--out", (dir / "rigX" / cam).string()});
    ASSERT_EQ(r.exitCode, 0) << r.err;
  }
  test::writeText(dir / "rigX" / "rig.json",
                  "{\"format\": \"blurmatch.rig/1\", \"cameras\": [{\"name\": \"camA\", \"device_id\": \"A\", \"session\": "
                  "\"camA\"}, {\"name\": \"camB\", \"device_id\": \"B\", \"session\": \"camB\"}], \"trigger\": {\"backend\": "
                  "\"sim\", \"rate_hz\": 30}, \"triggers\": [{\"index\": 0, \"frames\": [0, 0]}]}");
  test::writeText(dir / "m.yaml",
                  "steps: [estimate, diagnose, composite]\n"
                  "diagnose: {candidates: off, report: on}\n"
                  "composite: {object: cube}\n"
                  "sessions: [{path: rigX}]\n");
  const auto r = runBlurmatch({"batch", (dir / "m.yaml").string(), "--out", (dir / "out").string(), "--jobs", "2"});
  ASSERT_EQ(r.exitCode, 0) << r.out << r.err;
  const auto summary = readJson(dir / "out" / "summary.json");
  ASSERT_EQ(summary["rows"].size(), 2u);
  for (const auto& row : summary["rows"]) {
    EXPECT_EQ(row["rig"], "rigX");
    EXPECT_TRUE(row["chi2_dof"].is_number()) << row.dump();
    EXPECT_TRUE(row["fitted"].contains("defocus.r_px")) << row.dump();
    const fs::path item = dir / "out" / "items" / row["id"].get<std::string>();
    EXPECT_TRUE(fs::exists(item / "diagnosis" / "index.html")) << item;
    EXPECT_TRUE(fs::exists(item / "composite" / "frames" / "000000.png")) << item;
    const std::string log = test::readText(item / "log.txt");
    EXPECT_NE(log.find("== composite"), std::string::npos) << log;
    EXPECT_NE(log.find("--out composite --estimate estimate.json --object cube --cpu"), std::string::npos) << log;
    EXPECT_NE(log.find("--no-candidates --report diagnosis"), std::string::npos) << log;
  }
  EXPECT_EQ(summary["rows"][0]["camera"], "camA");
  EXPECT_EQ(summary["rows"][1]["camera"], "camB");
}

// The cores this process may run on, as the engine counts them.
int coresHere() {
  cpu_set_t set;
  CPU_ZERO(&set);
  return ::sched_getaffinity(0, sizeof set, &set) == 0 && CPU_COUNT(&set) > 0 ? CPU_COUNT(&set) : 1;
}

// Each step's threads as item.json records them: {"simulate": 2, ...}.
std::map<std::string, int> stepThreads(const fs::path& item) {
  std::map<std::string, int> t;
  const auto rec = readJson(item / "item.json");
  for (const auto& s : rec["steps"])
    if (s.contains("jobs")) t[s["step"].get<std::string>()] = s["jobs"].get<int>();
  return t;
}

// estimate.json without each frame's compute time (the one field that depends on the run).
nlohmann::json withoutComputeTimes(nlohmann::json est) {
  for (auto& f : est["frames"]) f.erase("compute_us");
  return est;
}

// Each item's multi-threaded steps run on max(1, cores / workers) threads
// (--threads, a step's jobs: and a Slurm task's CPUs instead where given), and
// the outputs are the same whatever the threads.
TEST(BatchLocal, ThreadsPerItemFollowTheWorkersAndChangeNoOutput) {
  TempDir dir("blurmatch-batch");
  test::writeText(dir / "tiny.yaml", kTinyScene);
  const std::string manifest =
      "steps: [estimate, truth, diagnose]\n"
      "scenes:\n"
      "  - scene: tiny.yaml\n"
      "    grid: {seed: [1, 2]}\n";
  test::writeText(dir / "m.yaml", manifest);
  auto r = runBlurmatch({"batch", (dir / "m.yaml").string(), "--out", (dir / "two").string(), "--jobs", "2"});
  ASSERT_EQ(r.exitCode, 0) << r.out << r.err;
  const int share = std::max(1, coresHere() / 2);
  for (const char* id : {"tiny-000", "tiny-001"}) {
    const auto t = stepThreads(dir / "two" / "items" / id);
    EXPECT_EQ(t, (std::map<std::string, int>{{"simulate", share}, {"estimate", share}, {"diagnose", share}})) << id;
    const std::string log = test::readText(dir / "two" / "items" / id / "log.txt");
    EXPECT_NE(log.find("== diagnose session --json diagnosis.json --jobs " + std::to_string(share)), std::string::npos)
        << log;
  }
  // Three threads an item instead: the same outputs, byte for byte but for estimate's compute times.
  r = runBlurmatch({"batch", (dir / "m.yaml").string(), "--out", (dir / "three").string(), "--jobs", "1", "--threads",
                    "3"});
  ASSERT_EQ(r.exitCode, 0) << r.out << r.err;
  for (const char* id : {"tiny-000", "tiny-001"}) {
    const fs::path a = dir / "two" / "items" / id, b = dir / "three" / "items" / id;
    EXPECT_EQ(stepThreads(b), (std::map<std::string, int>{{"simulate", 3}, {"estimate", 3}, {"diagnose", 3}})) << id;
    EXPECT_EQ(readJson(a / "item.json")["inputs_hash"], readJson(b / "item.json")["inputs_hash"]) << id;
    EXPECT_EQ(test::readText(a / "diagnosis.json"), test::readText(b / "diagnosis.json")) << id;
    EXPECT_EQ(test::readText(a / "truth.json"), test::readText(b / "truth.json")) << id;
    EXPECT_EQ(withoutComputeTimes(readJson(a / "estimate.json")), withoutComputeTimes(readJson(b / "estimate.json")))
        << id;
    EXPECT_EQ(test::readText(a / "session" / "frames" / "000000.png"),
              test::readText(b / "session" / "frames" / "000000.png"))
        << id;
  }
  EXPECT_EQ(withoutTimings(readJson(dir / "two" / "summary.json")), withoutTimings(readJson(dir / "three" / "summary.json")));
  // Other threads are no other inputs: the first batch's rerun with them does nothing.
  r = runBlurmatch({"batch", (dir / "m.yaml").string(), "--out", (dir / "two").string(), "--threads", "3"});
  EXPECT_NE(r.err.find("2 items: 2 done already, 0 to run"), std::string::npos) << r.err;

  // A step's jobs: in the manifest is that step's count, the others the engine's.
  test::writeText(dir / "m1.yaml", "diagnose: {jobs: 1}\n" + manifest);
  r = runBlurmatch({"batch", (dir / "m1.yaml").string(), "--out", (dir / "one").string(), "--jobs", "1", "--threads", "2"});
  ASSERT_EQ(r.exitCode, 0) << r.out << r.err;
  EXPECT_EQ(stepThreads(dir / "one" / "items" / "tiny-000"),
            (std::map<std::string, int>{{"simulate", 2}, {"estimate", 2}, {"diagnose", 1}}));
  test::writeText(dir / "bad.yaml", "estimate: {jobs: -2}\n" + manifest);
  r = runBlurmatch({"batch", (dir / "bad.yaml").string(), "--out", (dir / "bad").string()});
  EXPECT_EQ(r.exitCode, 2);
  EXPECT_NE(r.err.find("bad.yaml line 1: estimate.jobs: threads from 1 to 256"), std::string::npos) << r.err;

  // An array task (as Slurm starts it) runs on the CPUs Slurm gave it, else on one.
  const std::string exe = BLURMATCH_BINARY;
  r = runProgram({"env", "SLURM_ARRAY_JOB_ID=77", "SLURM_ARRAY_TASK_ID=1", "SLURM_CPUS_PER_TASK=3", exe, "batch",
                  "--item", "1", "--out", (dir / "two").string()});
  ASSERT_EQ(r.exitCode, 0) << r.out << r.err;
  EXPECT_EQ(readJson(dir / "two" / "items" / "tiny-001" / "item.json")["attempt"], "slurm:77_1");
  EXPECT_EQ(stepThreads(dir / "two" / "items" / "tiny-001"),
            (std::map<std::string, int>{{"simulate", 3}, {"estimate", 3}, {"diagnose", 3}}));
  r = runProgram({"env", "-u", "SLURM_CPUS_PER_TASK", "SLURM_ARRAY_JOB_ID=77", "SLURM_ARRAY_TASK_ID=1", exe, "batch",
                  "--item", "1", "--out", (dir / "two").string()});
  ASSERT_EQ(r.exitCode, 0) << r.out << r.err;
  EXPECT_EQ(stepThreads(dir / "two" / "items" / "tiny-001"),
            (std::map<std::string, int>{{"simulate", 1}, {"estimate", 1}, {"diagnose", 1}}));
  EXPECT_EQ(test::readText(dir / "two" / "items" / "tiny-001" / "diagnosis.json"),
            test::readText(dir / "three" / "items" / "tiny-001" / "diagnosis.json"));
}

// The summary keeps each row with a stamp of what it was read from
// (DIR/.summary-rows.json): a rerun reads the records, not the outputs, and an
// output changed since, or a cache that is not one, is read afresh.
TEST(BatchLocal, TheSummaryRowCacheFollowsTheOutputs) {
  TempDir dir("blurmatch-batch");
  test::writeText(dir / "tiny.yaml", kTinyScene);
  test::writeText(dir / "m.yaml", "steps: [estimate, truth]\nscenes:\n  - scene: tiny.yaml\n    grid: {seed: [1, 2]}\n");
  const fs::path out = dir / "out";
  auto r = runBlurmatch({"batch", (dir / "m.yaml").string(), "--out", out.string(), "--jobs", "2"});
  ASSERT_EQ(r.exitCode, 0) << r.out << r.err;
  ASSERT_TRUE(fs::exists(out / ".summary-rows.json"));
  const auto first = readJson(out / "summary.json");
  const std::string firstText = test::readText(out / "summary.json");
  r = runBlurmatch({"batch", (dir / "m.yaml").string(), "--out", out.string()});
  EXPECT_EQ(test::readText(out / "summary.json"), firstText);
  // truth.json changed by hand (another size): its row is read again.
  auto truth = readJson(out / "items" / "tiny-001" / "truth.json");
  truth["r_abs_error_median_px"] = 9.5;
  test::writeText(out / "items" / "tiny-001" / "truth.json", truth.dump(1) + "\n");
  r = runBlurmatch({"batch", "report", out.string()});
  ASSERT_EQ(r.exitCode, 0) << r.out << r.err;
  auto rows = readJson(out / "summary.json")["rows"];
  EXPECT_EQ(rows[1]["r_abs_error_median_px"], 9.5) << rows[1].dump();
  EXPECT_EQ(rows[0], first["rows"][0]);
  // A cache that is not one is no row at all: the summary is rebuilt from the items.
  test::writeText(out / ".summary-rows.json", "{\"format\": \"blurmatch.batch-summary-rows/1\", \"rows\": [1, 2]}");
  fs::remove(out / "summary.json");
  r = runBlurmatch({"batch", "report", out.string()});
  ASSERT_EQ(r.exitCode, 0) << r.out << r.err;
  rows = readJson(out / "summary.json")["rows"];
  EXPECT_EQ(rows[1]["r_abs_error_median_px"], 9.5);
  EXPECT_EQ(rows[0], first["rows"][0]);
}

TEST(BatchLocal, OutputRulesAndBadManifests) {
  TempDir dir("blurmatch-batch");
  test::writeText(dir / "tiny.yaml", kTinyScene);
  auto r = runBlurmatch({"simulate", "--scene", (dir / "tiny.yaml").string(), "--out", (dir / "s").string()});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  test::writeText(dir / "m.yaml", "sessions: [{path: s}]\n");
  // Never inside an input.
  r = runBlurmatch({"batch", (dir / "m.yaml").string(), "--out", (dir / "s" / "out").string()});
  EXPECT_EQ(r.exitCode, 2);
  EXPECT_NE(r.err.find("--out"), std::string::npos) << r.err;
  // Never over a folder that holds something else.
  test::writeText(dir / "other" / "notes.txt", "mine");
  r = runBlurmatch({"batch", (dir / "m.yaml").string(), "--out", (dir / "other").string()});
  EXPECT_EQ(r.exitCode, 2);
  EXPECT_NE(r.err.find("not a batch's"), std::string::npos) << r.err;
  EXPECT_EQ(test::readText(dir / "other" / "notes.txt"), "mine");
  // A manifest's scene that hw_sim refuses, named with the manifest's line.
  test::writeText(dir / "bad.yaml", "scenes:\n  - scene: tiny.yaml\n    set: {camera.width: -3}\n");
  r = runBlurmatch({"batch", (dir / "bad.yaml").string(), "--out", (dir / "o2").string()});
  EXPECT_EQ(r.exitCode, 2);
  EXPECT_NE(r.err.find("bad.yaml line 2"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("camera.width"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "o2"));
}

}  // namespace
}  // namespace blurmatch

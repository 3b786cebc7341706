// When the system refuses to create a thread (its limit on a user's processes,
// `ulimit -u`, or a pids cgroup): the verbs that spread work over threads
// (parallelFor, config/parallel.h) make do with the threads they got, down to
// the caller's alone, and give the same result; where a verb cannot go on
// without a thread it stops with the clear message of apps/main.cpp, never
// "internal error" and never a crash.
//
// Root is exempt from RLIMIT_NPROC, and the tests run as root, so the limit is
// made real in one of two ways, each a test of its own (a test skips, naming
// why, where its way is not available):
//   - a pids cgroup (v2, or v1's pids controller) whose pids.max is the number
//     of tasks the verb may have, the process itself included;
//   - RLIMIT_NPROC (prlimit --nproc) for a user id that has no other process,
//     the verb run as that user (setpriv); its files are in a folder anyone may
//     read and write.
// Before either is used, a probe checks that it really refuses a new task.
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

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

// Four frames of 320x240 with truth: enough for each of up to four threads to
// take one, small enough that every run takes well under a second.
const std::string kScene = test::smallScene("threads", 11, 4);

using Outer = std::function<std::vector<std::string>(const std::vector<std::string>&)>;
const Outer direct = [](const std::vector<std::string>& argv) { return argv; };

std::string shellQuoted(const std::string& s);
std::string joined(const std::vector<std::string>& argv);

// Under a 10 s kill timer, stopped with SIGINT (Ctrl-C) after `seconds`.
Outer interruptedAfter(int seconds) {
  return [seconds](const std::vector<std::string>& argv) {
    std::vector<std::string> out{"timeout", "-s", "INT", "-k", "10", std::to_string(seconds)};
    out.insert(out.end(), argv.begin(), argv.end());
    return out;
  };
}

// On a terminal of its own (util-linux script), its output through it.
const Outer onATerminal = [](const std::vector<std::string>& argv) {
  return std::vector<std::string>{"script", "-qe", "-c", joined(argv), "/dev/null"};
};

// What a run under a task limit gave: the verb's result, and whether the limit
// was seen to refuse a task during it (where the mechanism can tell).
struct LimitedRun {
  CommandResult result;
  std::optional<bool> refusalSeen;  // none where the limit does not count its refusals
};

// A way of running a command with at most N tasks.
class TaskLimit {
 public:
  virtual ~TaskLimit() = default;
  // "" when it can be used here, else why not.
  virtual std::string unavailable() = 0;
  virtual std::string name() const = 0;  // for the names of its runs' files
  // `argv` with at most `tasks` tasks, run as `outer` makes the limited command into
  // one that runs it (under timeout, on a terminal), outside the limit.
  virtual LimitedRun run(int tasks, const std::vector<std::string>& argv, const Outer& outer = direct) = 0;
};

std::string shellQuoted(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

std::string joined(const std::vector<std::string>& argv) {
  std::string cmd;
  for (const auto& a : argv) {
    if (!cmd.empty()) cmd += ' ';
    cmd += shellQuoted(a);
  }
  return cmd;
}

bool writeFile(const fs::path& path, const std::string& text) {
  std::ofstream out(path);
  out << text;
  out.close();
  return static_cast<bool>(out);
}

// The probe: a shell tries to start a program, under a limit of one task
// (itself), where a limit that holds refuses the fork, and of four, where it
// starts (so that the refusal is the limit's, not the mechanism failing).
bool probeRefuses(TaskLimit& limit) {
  const std::vector<std::string> probe{"sh", "-c", "/bin/true && echo started"};
  return limit.run(1, probe).result.out.find("started") == std::string::npos &&
         limit.run(4, probe).result.out.find("started") != std::string::npos;
}

// A pids cgroup of the test's own, made for each run and removed after it.
class CgroupLimit : public TaskLimit {
 public:
  std::string name() const override { return "cgroup"; }
  std::string unavailable() override {
    if (::geteuid() != 0) return "making a cgroup needs root";
    // cgroup v2 (the whole hierarchy at /sys/fs/cgroup, or the unified one beside v1's)
    // where the root's children get the pids controller; else v1's pids hierarchy.
    for (const fs::path root : {fs::path("/sys/fs/cgroup"), fs::path("/sys/fs/cgroup/unified")}) {
      std::error_code ec;
      if (!fs::exists(root / "cgroup.controllers", ec)) continue;
      if (readText(root / "cgroup.controllers").find("pids") == std::string::npos) continue;
      if (readText(root / "cgroup.subtree_control").find("pids") == std::string::npos)
        (void)writeFile(root / "cgroup.subtree_control", "+pids");
      if (readText(root / "cgroup.subtree_control").find("pids") == std::string::npos) continue;
      base_ = root;
      break;
    }
    std::error_code ec;
    if (base_.empty() && fs::exists("/sys/fs/cgroup/pids/cgroup.procs", ec)) base_ = "/sys/fs/cgroup/pids";
    if (base_.empty()) return "no pids cgroup controller (neither v2's nor v1's) here";
    const fs::path dir = makeGroup(1);
    if (dir.empty()) return "cannot make a pids cgroup under " + base_.string();
    removeGroup(dir);
    if (!probeRefuses(*this)) return "a pids cgroup's pids.max does not refuse a new task here";
    return "";
  }

  LimitedRun run(int tasks, const std::vector<std::string>& argv, const Outer& outer = direct) override {
    LimitedRun r;
    const fs::path dir = makeGroup(tasks);
    if (dir.empty()) {
      ADD_FAILURE() << "cannot make a pids cgroup under " << base_;
      return r;
    }
    // The shell moves itself into the group (a builtin: no new task), then becomes the command.
    r.result = test::runProgram(
        outer({"sh", "-c", "echo $$ > " + shellQuoted((dir / "cgroup.procs").string()) + " && exec " + joined(argv)}));
    // pids.events: "max N", the tasks the limit refused.
    const std::string events = readText(dir / "pids.events");
    const size_t at = events.find("max ");
    if (at != std::string::npos) r.refusalSeen = std::atoll(events.c_str() + at + 4) > 0;
    removeGroup(dir);
    return r;
  }

 private:
  fs::path makeGroup(int tasks) {
    static std::atomic<int> serial{0};
    const fs::path dir = base_ / ("blurmatch-test-" + std::to_string(::getpid()) + "-" + std::to_string(serial++));
    std::error_code ec;
    if (!fs::create_directory(dir, ec)) return {};
    if (!writeFile(dir / "pids.max", std::to_string(tasks))) {
      removeGroup(dir);
      return {};
    }
    return dir;
  }
  static void removeGroup(const fs::path& dir) {
    // Its tasks have ended (runProgram waited for them); a cgroup is removed with rmdir.
    ::rmdir(dir.c_str());
  }
  fs::path base_;
};

// RLIMIT_NPROC counts the tasks of the real user id: one no process has (a
// high id with no account) sees only the verb's own.
class NprocLimit : public TaskLimit {
 public:
  std::string name() const override { return "nproc"; }
  std::string unavailable() override {
    if (!test::programExists("prlimit") || !test::programExists("setpriv"))
      return "prlimit or setpriv (util-linux) not installed";
    if (::geteuid() != 0) return "running as another user (setpriv --reuid) needs root";
    if (!probeRefuses(*this)) return "RLIMIT_NPROC does not refuse a new task to an unprivileged user here";
    return "";
  }

  LimitedRun run(int tasks, const std::vector<std::string>& argv, const Outer& outer = direct) override {
    const std::string id = std::to_string(uid_);
    std::vector<std::string> full{"prlimit", "--nproc=" + std::to_string(tasks), "--", "setpriv", "--reuid=" + id,
                                  "--regid=" + id, "--clear-groups", "--"};
    full.insert(full.end(), argv.begin(), argv.end());
    LimitedRun r;
    r.result = test::runProgram(outer(full));
    return r;
  }

 private:
  // Far above any account's id; different for test processes run side by side.
  const uid_t uid_ = static_cast<uid_t>(1'900'000'000 + ::getpid() % 1'000'000);
};

// Estimates without the fields that depend on time (compute time, frames a second).
nlohmann::json withoutTimes(nlohmann::json j) {
  if (j.is_object()) {
    for (auto it = j.begin(); it != j.end();) {
      const std::string& k = it.key();
      if (k.find("time") != std::string::npos || k.find("_us") != std::string::npos ||
          k.find("per_s") != std::string::npos || k == "threads" || k == "jobs")
        it = j.erase(it);
      else
        ++it;
    }
    for (auto& v : j) v = withoutTimes(v);
  } else if (j.is_array()) {
    for (auto& v : j) v = withoutTimes(v);
  }
  return j;
}

class ThreadLimit : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir("blurmatch-thread-limit");
    // The verb under the limit may be another user: it reads the session and writes beside it.
    fs::permissions(dir_->path(), fs::perms::all);
    test::simulateSession(*dir_ / "scene.yaml", kScene, session());
    if (HasFatalFailure()) return;
    // The reference, with every thread it asks for.
    auto e = test::runBlurmatch({"estimate", session().string(), "--jobs", "4", "--json", (*dir_ / "ref.json").string()});
    ASSERT_EQ(e.exitCode, 0) << e.err;
    auto d = test::runBlurmatch(
        {"diagnose", session().string(), "--json", (*dir_ / "ref-diagnosis.json").string()});
    ASSERT_EQ(d.exitCode, 0) << d.err;
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static fs::path session() { return *dir_ / "session"; }
  static fs::path out(const std::string& name) { return *dir_ / name; }
  static nlohmann::json readJson(const fs::path& p) { return nlohmann::json::parse(readText(p)); }

  // estimate --jobs 4 with 1 to 4 tasks (the caller alone up to every thread it
  // asks for), diagnose with 1 and 2, and estimate on a terminal (where it draws
  // its progress line from a thread of its own) with 1: each completes with the
  // result it gives unconstrained.
  void expectSameResultsUnder(TaskLimit& limit) {
    const nlohmann::json ref = withoutTimes(readJson(out("ref.json")));
    const nlohmann::json refDiagnosis = withoutTimes(readJson(out("ref-diagnosis.json")));
    const auto expectCompletes = [&](const LimitedRun& r, const fs::path& json, const nlohmann::json& expected) {
      EXPECT_EQ(r.result.exitCode, 0) << r.result.err << r.result.out;
      EXPECT_EQ((r.result.err + r.result.out).find("internal error"), std::string::npos) << r.result.err;
      if (r.result.exitCode == 0 && fs::exists(json)) {
        EXPECT_EQ(withoutTimes(readJson(json)), expected) << json;
      } else {
        ADD_FAILURE() << "no " << json;
      }
    };
    for (int tasks = 1; tasks <= 4; ++tasks) {
      SCOPED_TRACE("estimate with at most " + std::to_string(tasks) + " tasks");
      const fs::path json = out(limit.name() + "-estimate-" + std::to_string(tasks) + ".json");
      LimitedRun r = limit.run(tasks, {BLURMATCH_BINARY, "estimate", session().string(), "--jobs", "4", "--json",
                                       json.string()});
      expectCompletes(r, json, ref);
      // Alone, it asked for threads and was refused them (where the limit counts refusals).
      if (tasks == 1 && r.refusalSeen) EXPECT_TRUE(*r.refusalSeen);
    }
    for (int tasks = 1; tasks <= 2; ++tasks) {
      SCOPED_TRACE("diagnose with at most " + std::to_string(tasks) + " tasks");
      const fs::path json = out(limit.name() + "-diagnosis-" + std::to_string(tasks) + ".json");
      LimitedRun r = limit.run(tasks, {BLURMATCH_BINARY, "diagnose", session().string(), "--json", json.string()});
      expectCompletes(r, json, refDiagnosis);
      if (tasks == 1 && r.refusalSeen) EXPECT_TRUE(*r.refusalSeen);
    }
    if (!test::programExists("script")) {
      std::printf("estimate on a terminal not tried: script (util-linux) not installed\n");
      return;
    }
    SCOPED_TRACE("estimate on a terminal with 1 task");
    const fs::path json = out(limit.name() + "-estimate-tty.json");
    LimitedRun r = limit.run(
        1, {BLURMATCH_BINARY, "estimate", session().string(), "--jobs", "4", "--json", json.string()}, onATerminal);
    expectCompletes(r, json, ref);
  }

  // sim-camera cannot serve without its threads (GVCP and GVSP at once): with
  // 1, 2, ... tasks it stops at once, exit 1 with the clear message, until it has
  // the tasks it needs and serves (it is still serving when Ctrl-C comes).
  // Each test serves on its own address (ctest -j runs them side by side).
  void expectAClearRefusalUntilItServesUnder(TaskLimit& limit, const std::string& address) {
    if (const std::string why = test::prepareLoopbackAddress(address); !why.empty())
      GTEST_SKIP() << "cannot serve a camera on " << address << ": " << why;
    int refused = 0;
    bool served = false;
    for (int tasks = 1; tasks <= 16 && !served; ++tasks) {
      SCOPED_TRACE("sim-camera with at most " + std::to_string(tasks) + " tasks");
      LimitedRun r = limit.run(tasks,
                               {BLURMATCH_BINARY, "sim-camera", "--pattern", "64x48", "--address", address, "--serial",
                                "THREADS" + std::to_string(tasks)},
                               interruptedAfter(2));
      EXPECT_EQ(r.result.err.find("internal error"), std::string::npos) << r.result.err;
      if (r.result.exitCode == 124) {  // timeout's: it was serving when SIGINT came
        served = true;
        EXPECT_EQ(r.result.err.find("refused"), std::string::npos) << r.result.err;
        break;
      }
      ++refused;
      EXPECT_EQ(r.result.exitCode, 1) << r.result.err;
      EXPECT_CONTAINS(r.result.err, "blurmatch sim-camera: error: the system refused to create a thread");
      EXPECT_CONTAINS(r.result.err, "ulimit -u");
    }
    EXPECT_TRUE(served) << "sim-camera did not serve with 16 tasks";
    EXPECT_GE(refused, 1) << "sim-camera served with one task (the process alone): no refusal was tried";
  }

  static TempDir* dir_;
};
TempDir* ThreadLimit::dir_ = nullptr;

TEST_F(ThreadLimit, EstimateAndDiagnoseMakeDoWithFewerThreadsInAPidsCgroup) {
  CgroupLimit limit;
  if (const std::string why = limit.unavailable(); !why.empty()) GTEST_SKIP() << why;
  expectSameResultsUnder(limit);
}

TEST_F(ThreadLimit, EstimateAndDiagnoseMakeDoWithFewerThreadsUnderUlimitU) {
  NprocLimit limit;
  if (const std::string why = limit.unavailable(); !why.empty()) GTEST_SKIP() << why;
  expectSameResultsUnder(limit);
}

TEST_F(ThreadLimit, SimCameraStopsWithTheClearMessageWithoutItsThreadsInAPidsCgroup) {
  CgroupLimit limit;
  if (const std::string why = limit.unavailable(); !why.empty()) GTEST_SKIP() << why;
  expectAClearRefusalUntilItServesUnder(limit, "127.0.0.171");
}

TEST_F(ThreadLimit, SimCameraStopsWithTheClearMessageWithoutItsThreadsUnderUlimitU) {
  NprocLimit limit;
  if (const std::string why = limit.unavailable(); !why.empty()) GTEST_SKIP() << why;
  expectAClearRefusalUntilItServesUnder(limit, "127.0.0.172");
}

}  // namespace
}  // namespace blurmatch

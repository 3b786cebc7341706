// The local pool and the Slurm job array of `blurmatch batch`.
#include "apps/verb_batch_engine.h"

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <deque>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <thread>

#include "batch/process.h"
#include "config/files.h"
#include "config/limits.h"
#include "config/strict_parse.h"

namespace blurmatch::app {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

std::string readSmallFile(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  std::string t = s.str();
  if (t.size() > 65536) t = "...\n" + t.substr(t.size() - 65536);
  return t;
}

// done / failed / running, the rate and the time left: one line, redrawn.
class BatchProgress {
 public:
  BatchProgress(bool enabled, size_t total) : enabled_(enabled), total_(total), start_(Clock::now()) {}
  void draw(size_t done, size_t failed, size_t running, bool force = false) {
    if (!enabled_) return;
    const auto now = Clock::now();
    if (!force && now - last_ < std::chrono::milliseconds(250)) return;
    last_ = now;
    const double secs = std::chrono::duration<double>(now - start_).count();
    const size_t finished = done + failed;
    const double rate = secs > 0 ? finished / secs : 0;
    std::string left = "?";
    if (rate > 0) {
      const double s = double(total_ - finished) / rate;
      char buf[32];
      if (s < 120) std::snprintf(buf, sizeof buf, "%.0f s", s);
      else if (s < 7200) std::snprintf(buf, sizeof buf, "%.0f min", s / 60);
      else std::snprintf(buf, sizeof buf, "%.1f h", s / 3600);
      left = buf;
    }
    std::fprintf(stderr, "\r\033[Kbatch: %zu/%zu done, %zu failed, %zu running, %.2f items/s, %s left", done, total_,
                 failed, running, rate, left.c_str());
    std::fflush(stderr);
  }
  void end() {
    if (enabled_) std::fprintf(stderr, "\n");
  }

 private:
  bool enabled_;
  size_t total_;
  Clock::time_point start_, last_{};
};

// How an item stands after its process ended: counted as done or failed.
bool itemSucceeded(const fs::path& dir, const batch::Item& item) {
  auto hash = batch::inputsHash(item);
  return hash && batch::itemState(dir, item, *hash) == batch::ItemState::kDone;
}

// True when the item's record is there, for its present inputs, and written by
// the attempt named `attemptPrefix` ("local:<pid>", "slurm:<job>_"): an earlier
// run's record is not this attempt's.
bool recordedBy(const fs::path& dir, const batch::Item& item, const std::string& attemptPrefix, std::string* hashOut) {
  auto hash = batch::inputsHash(item);
  if (hashOut) *hashOut = hash ? *hash : std::string();
  auto rec = batch::readItemRecord(batch::itemDir(dir, item.id));
  if (!rec || rec->attempt.rfind(attemptPrefix, 0) != 0) return false;
  return !hash || rec->inputsHash == *hash;
}

std::string quoteSh(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

std::vector<std::string> splitSpaces(const std::string& s) {
  std::vector<std::string> out;
  std::istringstream in(s);
  std::string w;
  while (in >> w) out.push_back(w);
  return out;
}

// "0-19,25,30-31": Slurm's array index list.
std::string arraySpec(std::vector<size_t> idx) {
  std::sort(idx.begin(), idx.end());
  std::string out;
  for (size_t i = 0; i < idx.size();) {
    size_t j = i;
    while (j + 1 < idx.size() && idx[j + 1] == idx[j] + 1) ++j;
    out += (out.empty() ? "" : ",") + std::to_string(idx[i]) + (j > i ? "-" + std::to_string(idx[j]) : "");
    i = j + 1;
  }
  return out;
}

// The states scontrol gives each task of an array job: task id -> JobState.
std::map<size_t, std::string> arrayTaskStates(const std::string& job) {
  std::map<size_t, std::string> states;
  auto r = batch::runCapture({"scontrol", "show", "job", "-o", job}, false);
  if (!r || r->exitCode != 0) return states;
  std::istringstream lines(r->out);
  std::string line;
  while (std::getline(lines, line)) {
    std::string task, state;
    std::istringstream words(line);
    std::string w;
    while (words >> w) {
      if (w.rfind("ArrayTaskId=", 0) == 0) task = w.substr(12);
      if (w.rfind("JobState=", 0) == 0) state = w.substr(9);
    }
    if (task.empty() || task.find_first_not_of("0123456789") != std::string::npos) continue;
    states[std::stoul(task)] = state;
  }
  return states;
}

// The tasks of `job` still queued or running (squeue), or -1 when squeue fails.
long tasksInQueue(const std::string& job) {
  auto r = batch::runCapture({"squeue", "-h", "-r", "-j", job, "-o", "%i"}, false);
  if (!r) return -1;
  if (r->exitCode != 0) {
    // squeue refuses a job id it no longer knows: none left.
    return r->out.find("Invalid job id") != std::string::npos || r->out.empty() ? 0 : -1;
  }
  long n = 0;
  std::istringstream lines(r->out);
  std::string line;
  while (std::getline(lines, line))
    if (!line.empty()) ++n;
  return n;
}

const std::set<std::string>& retryableStates() {
  static const std::set<std::string> s = {"NODE_FAIL", "PREEMPTED", "TIMEOUT",   "CANCELLED",
                                          "BOOT_FAIL", "DEADLINE",  "OUT_OF_MEMORY", "REQUEUED"};
  return s;
}

Status appendJobRecord(const fs::path& dir, const std::string& job, int round, const std::vector<size_t>& items) {
  const fs::path p = dir / "slurm" / "jobs.json";
  nlohmann::json j = nlohmann::json::array();
  if (auto t = readFile(p, limits::kReportJsonBytes)) {
    if (auto parsed = parseJsonStrict(*t, p.string()); parsed && parsed->is_array()) j = *parsed;
  }
  j.push_back({{"job", job}, {"round", round}, {"items", items}});
  return writeFileAtomic(p, j.dump(1) + "\n");
}

}  // namespace

Status runLocalEngine(const batch::Plan& plan, const std::vector<size_t>& todo, const EngineOptions& o) {
  std::deque<size_t> queue(todo.begin(), todo.end());
  struct Running {
    size_t index;
    fs::path log;
  };
  std::map<pid_t, Running> running;
  size_t done = 0, failed = 0;
  BatchProgress progress(o.progress, todo.size());
  const fs::path items = o.batchDir / batch::kItemsDir;
  while (!queue.empty() || !running.empty()) {
    while (running.size() < size_t(std::max(1, o.jobs)) && !queue.empty()) {
      const size_t k = queue.front();
      queue.pop_front();
      const fs::path log = items / ("." + plan.items[k].id + ".worker.log");
      std::error_code ec;
      fs::remove(log, ec);
      auto child = batch::spawnChild({o.exe.string(), "batch", "--item", std::to_string(k), "--out",
                                      o.batchDir.string(), "--threads", std::to_string(std::max(1, o.threads))},
                                     log);
      if (!child) {
        if (running.empty()) return child.status();
        queue.push_front(k);  // try again when a worker ends
        break;
      }
      running[child->pid] = {k, log};
    }
    progress.draw(done, failed, running.size());
    int status = 0;
    const pid_t pid = ::waitpid(-1, &status, o.progress ? WNOHANG : 0);
    if (pid == 0) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
      continue;
    }
    if (pid < 0) {
      if (errno == EINTR) continue;
      return internalError("batch: waitpid failed with workers running");
    }
    auto it = running.find(pid);
    if (it == running.end()) continue;
    const Running r = it->second;
    running.erase(it);
    const batch::Item& item = plan.items[r.index];
    const int code = batch::exitCodeOf(status);
    std::string hash;
    if (!recordedBy(o.batchDir, item, "local:" + std::to_string(pid), &hash)) {
      // The item's process ended without its record: say so in one.
      const std::string why = code > 128 ? "its process was killed by signal " + std::to_string(code - 128)
                                         : "its process ended with exit code " + std::to_string(code) +
                                               " without a record";
      (void)batch::recordFailure(o.batchDir, item, hash, "work", code, why, "local", readSmallFile(r.log));
    }
    std::error_code ec;
    fs::remove(r.log, ec);
    (itemSucceeded(o.batchDir, item) ? done : failed) += 1;
  }
  progress.draw(done, failed, 0, true);
  progress.end();
  return Status::ok();
}

Status runSlurmEngine(const batch::Plan& plan, const std::vector<size_t>& todo, const EngineOptions& o) {
  auto version = batch::runCapture({"sbatch", "--version"});
  if (!version || version->exitCode != 0)
    return unavailable("--engine slurm: sbatch is not here (" +
                       (version ? version->out : version.status().message()) +
                       "); on one machine scripts/slurm-local.sh start makes a one-node cluster (docs/batch.md)");
  const fs::path slurmDir = o.batchDir / "slurm";
  std::error_code ec;
  fs::create_directories(slurmDir, ec);
  if (ec) return ioError(slurmDir.string() + ": cannot create: " + ec.message());
  const fs::path script = slurmDir / "task.sh";
  BM_RETURN_IF_ERROR(writeFileAtomic(
      script, "#!/bin/sh\n# blurmatch batch: array task K runs item K of plan.json (its record: items/<id>/item.json)\n"
              "exec " + quoteSh(o.exe.string()) + " batch --item \"$SLURM_ARRAY_TASK_ID\" --out " +
              quoteSh(o.batchDir.string()) + "\n"));
  fs::permissions(script, fs::perms::owner_all | fs::perms::group_read | fs::perms::others_read, ec);

  std::vector<size_t> round = todo;
  std::map<size_t, std::string> lastState;
  for (int attempt = 0; !round.empty(); ++attempt) {
    std::string spec = arraySpec(round);
    if (o.slurmParallel > 0) spec += "%" + std::to_string(o.slurmParallel);
    std::vector<std::string> argv = {"sbatch", "--parsable", "--array=" + spec, "--job-name=blurmatch-batch",
                                     "--output=" + (slurmDir / "%A_%a.out").string()};
    for (const auto& a : splitSpaces(o.slurmArgs)) argv.push_back(a);
    argv.push_back(script.string());
    auto sub = batch::runCapture(argv);
    if (!sub) return sub.status();
    if (sub->exitCode != 0) return deviceError("sbatch refused the array: " + sub->out);
    std::string job = sub->out.substr(0, sub->out.find_first_of(";\n"));
    std::cerr << "blurmatch batch: Slurm job " << job << ": " << round.size() << " items (array " << spec << ")"
              << (attempt ? ", resubmission " + std::to_string(attempt) : std::string()) << "\n";
    BM_RETURN_IF_ERROR(appendJobRecord(o.batchDir, job, attempt, round));
    if (!o.wait) return Status::ok();

    BatchProgress progress(o.progress, round.size());
    std::map<size_t, std::string> states;
    const auto submitted = Clock::now();
    auto lastStates = Clock::time_point{};
    auto lastAnswer = Clock::now();
    while (true) {
      const long left = tasksInQueue(job);
      const auto now = Clock::now();
      // What scontrol says of each task, kept while the tasks are known to it
      // (MinJobAge after they end): every 15 s, and once more at the end.
      if (left == 0 || now - lastStates > std::chrono::seconds(15)) {
        for (const auto& [task, state] : arrayTaskStates(job)) states[task] = state;
        lastStates = now;
      }
      if (left == 0) break;
      if (left > 0) {
        lastAnswer = now;
      } else if (now - lastAnswer > std::chrono::minutes(5)) {
        return unavailable("squeue has not answered for 5 minutes while job " + job +
                           " ran: is slurmctld up? `blurmatch batch status " + o.batchDir.string() +
                           "` follows the job, `blurmatch batch report` merges it");
      }
      progress.draw(round.size() - size_t(std::max(0L, left)), 0, size_t(std::max(0L, left)));
      // Polled often at first (short arrays, tests), then every 5 s (squeue is a call to slurmctld).
      std::this_thread::sleep_for(now - submitted < std::chrono::seconds(30) ? std::chrono::milliseconds(500)
                                                                              : std::chrono::seconds(5));
    }
    progress.end();
    std::vector<size_t> again;
    for (size_t k : round) {
      const batch::Item& item = plan.items[k];
      std::string hash;
      // Its record, ok or failed on its own: never resubmitted.
      if (recordedBy(o.batchDir, item, "slurm:" + job + "_", &hash)) continue;
      const std::string state = states.count(k) ? states[k] : std::string("unknown (no record of the task)");
      lastState[k] = state;
      if (attempt < o.retries && (retryableStates().count(state) || !states.count(k))) {
        again.push_back(k);
        continue;
      }
      (void)batch::recordFailure(o.batchDir, item, hash, "work", 1,
                                 "Slurm ended its task (" + state + ") before the item's record was written" +
                                     (attempt ? ", after " + std::to_string(attempt) + " resubmissions" : ""),
                                 "slurm:" + job + "_" + std::to_string(k),
                                 readSmallFile(slurmDir / (job + "_" + std::to_string(k) + ".out")));
    }
    if (!again.empty())
      std::cerr << "blurmatch batch: " << again.size() << " tasks ended by Slurm without their record: resubmitted\n";
    round = std::move(again);
  }
  return Status::ok();
}

std::string pendingSlurmJob(const fs::path& dir) {
  const fs::path p = dir / "slurm" / "jobs.json";
  auto t = readFile(p, limits::kReportJsonBytes);
  if (!t) return "";
  auto j = parseJsonStrict(*t, p.string());
  if (!j || !j->is_array()) return "";
  for (const auto& rec : *j) {
    const std::string job = rec.value("job", "");
    if (!job.empty() && tasksInQueue(job) > 0) return job;
  }
  return "";
}

void printSlurmStatus(const fs::path& dir, std::ostream& out) {
  const fs::path p = dir / "slurm" / "jobs.json";
  auto t = readFile(p, limits::kReportJsonBytes);
  if (!t) return;
  auto j = parseJsonStrict(*t, p.string());
  if (!j || !j->is_array()) return;
  for (const auto& rec : *j) {
    const std::string job = rec.value("job", "");
    if (job.empty()) continue;
    const long left = tasksInQueue(job);
    out << "Slurm job " << job << " (round " << rec.value("round", 0) << ", " << rec.value("items", nlohmann::json::array()).size()
        << " items): " << (left < 0 ? std::string("squeue failed") : std::to_string(left) + " tasks queued or running")
        << "\n";
  }
}

}  // namespace blurmatch::app

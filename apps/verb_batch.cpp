// `blurmatch batch`: a manifest's items (sessions, simulated scenes) through
// their steps, on a local pool of worker processes or a Slurm job array, each
// item into DIR/items/<id>/, and the merged summary and trend report.
#include <fcntl.h>
#include <sched.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <filesystem>
#include <iostream>
#include <map>
#include <set>
#include <thread>

#include "apps/verb.h"
#include "apps/verb_batch_engine.h"
#include "batch/item.h"
#include "batch/manifest.h"
#include "batch/summary.h"
#include "config/files.h"
#include "config/limits.h"
#include "config/output_guard.h"
#include "hw_sim/effects/plugin.h"
#include "hw_sim/scene.h"

namespace blurmatch::app {
namespace {

namespace fs = std::filesystem;

// The cores this process may run on (its affinity: taskset, a cgroup's cpuset), else the machine's.
int coresHere() {
  cpu_set_t set;
  CPU_ZERO(&set);
  if (::sched_getaffinity(0, sizeof set, &set) == 0 && CPU_COUNT(&set) > 0) return CPU_COUNT(&set);
  return int(std::max(1u, std::thread::hardware_concurrency()));
}

class BatchVerb : public Verb {
 public:
  std::string name() const override { return "batch"; }
  std::string summary() const override {
    return "Run a manifest's sessions and scenes through their steps (local pool or Slurm), with a trend report";
  }
  int order() const override { return 60; }

  void configure(CLI::App& c) override {
    c.description(
        "blurmatch batch MANIFEST --out DIR     runs every item of the manifest that is not done yet\n"
        "blurmatch batch report DIR             rebuilds DIR/summary.json, summary.csv, report/index.html\n"
        "blurmatch batch status DIR             says where each item stands (and the Slurm jobs still queued)\n"
        "blurmatch batch --item K --out DIR     runs item K of DIR/plan.json (what each worker and array task runs)\n"
        "The manifest (YAML, docs/batch.md) lists session folders (globs; rig folders give one item per camera)\n"
        "and scenes to simulate (a list, or a grid over a scene's keys), the steps (estimate, truth, diagnose,\n"
        "composite) and their options, and a camera model per rig. Each item goes to DIR/items/<id>/, written\n"
        "under a temporary name and renamed when whole. An item is done when its outputs are whole and the hash\n"
        "of its inputs (session.json, frames.jsonl, model, options, blurmatch's version) is the one it ran on:\n"
        "a rerun does only what changed. A failed item records why (item.json, log.txt); the batch goes on.\n"
        "Exit codes: 0 every item ok, 1 some item failed (listed), 2 bad usage or a bad manifest.\n"
        "Example: blurmatch batch nightly.yaml --out nightly --jobs 2\n"
        "         blurmatch batch sweep.yaml --out sweep --engine slurm --slurm-args \"--partition=short --time=10\"");
    c.add_option("ARGS", args_, "MANIFEST, or report DIR, or status DIR")->expected(0, 2);
    c.add_option("--out", out_, "The batch's folder (made if absent; a folder of an earlier run of the batch is reused)");
    c.add_option("--jobs", jobs_,
                 "Local engine: items run at once, each in its own process (default: the cores); each item's "
                 "simulate, estimate and diagnose then run on max(1, cores / N) threads")
        ->check(CLI::Range(1, 256));
    c.add_option("--engine", engine_, "local (default): worker processes here; slurm: one job array")
        ->check(CLI::IsMember({"local", "slurm"}));
    c.add_option("--slurm-args", slurmArgs_,
                 "Slurm: options passed to sbatch as they are (partition, time, memory, account), split at spaces");
    c.add_option("--slurm-parallel", slurmParallel_, "Slurm: array tasks running at once (%K; default: no limit)")
        ->check(CLI::Range(1, 100000));
    c.add_option("--retries", retries_,
                 "Slurm: resubmissions of tasks ended by the node (preempted, node failure, timeout, cancelled), "
                 "never of an item that failed on its own input (default 2)")
        ->check(CLI::Range(0, 100));
    c.add_flag("--no-wait", noWait_, "Slurm: submit and return; `blurmatch batch status DIR` says how it goes");
    c.add_flag("--retry-failed", retryFailed_, "Run again the items that failed on their own input too");
    c.add_option("--item", item_, "Run this one item of DIR/plan.json (index from 0) and write its record")
        ->check(CLI::NonNegativeNumber);
    c.add_option("--threads", threads_,
                 "Threads each item's simulate, estimate and diagnose run on (their --jobs), where the manifest "
                 "gives none. Default: local engine max(1, cores / --jobs); a Slurm task its allotted CPUs "
                 "(SLURM_CPUS_PER_TASK, else 1). The outputs are the same whatever the threads")
        ->check(CLI::Range(1, 256));
    c.add_option("--plugin", plugins_,
                 "A user's own effect (FILE.so; repeatable) loaded by every verb of every item, after the "
                 "manifest's plugins: (its file is part of each item's inputs hash)");
  }

  int run() override {
    if (item_ >= 0) return runOneItem();
    if (args_.empty()) return reportError(name(), invalidArgument("name a MANIFEST (or report DIR, status DIR)"));
    if (args_[0] == "report" || args_[0] == "status") {
      if (args_.size() != 2) return reportError(name(), invalidArgument("batch " + args_[0] + " DIR: name the batch's folder"));
      return args_[0] == "report" ? runReport(args_[1]) : runStatus(args_[1]);
    }
    if (args_.size() != 1) return reportError(name(), invalidArgument("one MANIFEST (or report DIR, status DIR)"));
    if (out_.empty()) return reportError(name(), invalidArgument("--out DIR is required"));
    return runBatch(args_[0]);
  }

 private:
  Expected<batch::Plan> loadManifest(const std::string& path) {
    BM_ASSIGN_OR_RETURN(std::string text, readFile(path, limits::kYamlBytes));
    batch::ManifestContext ctx;
    ctx.name = path;
    ctx.baseDir = fs::absolute(path).parent_path();
    ctx.defaultSceneYaml = std::string(hwsim::defaultSceneYaml());
    ctx.plugins = plugins_;
    BM_ASSIGN_OR_RETURN(batch::Plan plan, batch::parseManifest(text, ctx));
    // The scene items' plugins, loaded here too: a scene may name a plugin's effect.
    std::set<std::string> plugins;
    for (const auto& item : plan.items)
      if (item.kind == "scene") plugins.insert(item.plugins.begin(), item.plugins.end());
    for (const auto& p : plugins) {
      BM_RETURN_IF_ERROR(loadPlugins({p}));
      BM_RETURN_IF_ERROR(hwsim::loadSimEffectPlugin(p).status());
    }
    // Every scene the grid makes must be one hw_sim renders: said now, not item by item.
    std::string problems;
    int bad = 0;
    for (const auto& item : plan.items) {
      if (item.kind != "scene") continue;
      auto scene = hwsim::parseScene(item.sceneYaml, item.source);
      if (!scene && ++bad <= 10) problems += (problems.empty() ? "" : "\n") + scene.status().message();
    }
    if (bad > 10) problems += "\n... and " + std::to_string(bad - 10) + " more scenes";
    if (bad) return invalidArgument(problems);
    return plan;
  }

  int runBatch(const std::string& manifest) {
    auto plan = loadManifest(manifest);
    if (!plan) return reportError(name(), plan.status());
    output_guard::addInput(manifest);
    for (const auto& item : plan->items) {
      if (!item.session.empty()) output_guard::addInput(item.session);
      if (!item.model.empty()) output_guard::addInput(item.model);
      for (const auto& p : item.plugins) output_guard::addInput(p);
    }
    if (Status s = claimOutputFolder(out_, "--out"); !s) return reportError(name(), s);
    const fs::path dir = fs::absolute(out_).lexically_normal();
    std::error_code ec;
    if (fs::exists(dir, ec) && !fs::is_empty(dir, ec) && !fs::exists(dir / batch::kPlanFile, ec))
      return reportError(name(), invalidArgument("--out " + out_ + ": the folder holds files and is not a batch's "
                                                 "(no plan.json): name an empty or new folder"));
    fs::create_directories(dir / batch::kItemsDir, ec);
    if (ec) return reportError(name(), ioError(dir.string() + ": cannot create: " + ec.message()));
    // One batch at a time in DIR: a second would run the same items at once.
    lockFd_ = ::open((dir / ".batch.lock").c_str(), O_WRONLY | O_CREAT | O_CLOEXEC, 0644);
    if (lockFd_ < 0 || ::flock(lockFd_, LOCK_EX | LOCK_NB) != 0)
      return reportError(name(), invalidArgument("--out " + out_ + ": another `blurmatch batch` is running on it"));
    if (const std::string job = pendingSlurmJob(dir); !job.empty())
      return reportError(name(), invalidArgument("--out " + out_ + ": Slurm job " + job + " of this batch is still "
                                                 "queued or running: wait for it (`blurmatch batch status " + out_ +
                                                 "`) or scancel it"));
    if (Status s = batch::writePlan(dir, *plan); !s) return reportError(name(), s);

    // What is left to do.
    std::vector<size_t> todo;
    int done = 0, failedOnInput = 0;
    for (size_t k = 0; k < plan->items.size(); ++k) {
      const auto& item = plan->items[k];
      auto hash = batch::inputsHash(item);
      const auto state = hash ? batch::itemState(dir, item, *hash) : batch::ItemState::kTodo;
      if (state == batch::ItemState::kDone) ++done;
      else if (state == batch::ItemState::kFailedOnInput && !retryFailed_) ++failedOnInput;
      else todo.push_back(k);
    }
    std::cerr << "blurmatch batch: " << plan->items.size() << " items: " << done << " done already";
    if (failedOnInput) std::cerr << ", " << failedOnInput << " failed on their input before (--retry-failed runs them)";
    std::cerr << ", " << todo.size() << " to run\n";

    EngineOptions eo;
    eo.batchDir = dir;
    eo.exe = fs::read_symlink("/proc/self/exe", ec);
    eo.jobs = jobs_ > 0 ? jobs_ : coresHere();
    eo.threads = threads_ > 0 ? threads_ : batch::threadsPerItem(coresHere(), eo.jobs);
    eo.slurmArgs = slurmArgs_;
    eo.slurmParallel = slurmParallel_;
    eo.retries = retries_;
    eo.wait = !noWait_;
    eo.progress = stderrIsTty();
    Status ran = Status::ok();
    if (!todo.empty()) ran = engine_ == "slurm" ? runSlurmEngine(*plan, todo, eo) : runLocalEngine(*plan, todo, eo);
    if (!ran) return reportError(name(), ran);
    if (engine_ == "slurm" && noWait_ && !todo.empty()) {
      std::cout << "submitted " << todo.size() << " items; `blurmatch batch status " << out_ << "` says how they go, "
                << "`blurmatch batch report " << out_ << "` merges them when they are done\n";
      return kExitOk;
    }
    return finishReport(dir);
  }

  int finishReport(const fs::path& dir) {
    auto summary = batch::buildSummary(dir);
    if (!summary) return reportError(name(), summary.status());
    // The summary holds the items of this plan only (a folder left by an item the manifest no longer lists is not merged).
    if (auto plan = batch::readPlan(dir)) {
      std::set<std::string> ids;
      for (const auto& i : plan->items) ids.insert(i.id);
      std::vector<batch::SummaryRow> rows;
      summary->ok = summary->failed = 0;
      for (auto& r : summary->rows)
        if (ids.count(r.id)) {
          (r.status == "ok" ? summary->ok : summary->failed) += 1;
          rows.push_back(std::move(r));
        }
      summary->rows = std::move(rows);
    }
    if (Status s = batch::writeSummary(dir, *summary); !s) return reportError(name(), s);
    std::cout << summary->rows.size() << " items: " << summary->ok << " ok, " << summary->failed << " failed; "
              << (dir / "summary.json").string() << ", summary.csv, report/index.html\n";
    int listed = 0;
    for (const auto& r : summary->rows)
      if (r.status != "ok" && listed++ < 20)
        std::cout << "  failed: " << r.id << " (" << (r.failure.empty() ? "?" : r.failure) << "): "
                  << forTerminal(r.message) << "\n";
    return summary->failed ? kExitFailed : kExitOk;
  }

  int runReport(const std::string& d) {
    const fs::path dir = fs::absolute(d).lexically_normal();
    for (const auto& [path, option] : {std::pair{dir / "summary.json", "summary.json"},
                                       std::pair{dir / "summary.csv", "summary.csv"}})
      if (Status s = claimOutputFile(path.string(), option); !s) return reportError(name(), s);
    if (Status s = claimOutputFolder((dir / "report").string(), "report/"); !s) return reportError(name(), s);
    return finishReport(dir);
  }

  int runStatus(const std::string& d) {
    const fs::path dir = fs::absolute(d).lexically_normal();
    auto plan = batch::readPlan(dir);
    if (!plan) return reportError(name(), plan.status());
    std::map<std::string, int> counts;
    std::vector<std::string> lines;
    for (const auto& item : plan->items) {
      auto hash = batch::inputsHash(item);
      std::string why;
      const auto state = hash ? batch::itemState(dir, item, *hash, &why) : batch::ItemState::kTodo;
      if (!hash) why = hash.status().message();
      counts[std::string(batch::stateName(state))]++;
      if (state != batch::ItemState::kDone) lines.push_back(item.id + ": " + std::string(batch::stateName(state)) +
                                                           (why.empty() ? "" : " (" + why + ")"));
    }
    std::cout << plan->items.size() << " items:";
    for (const auto& [k, n] : counts) std::cout << " " << k << " " << n;
    std::cout << "\n";
    for (size_t i = 0; i < lines.size() && i < 50; ++i) std::cout << "  " << forTerminal(lines[i]) << "\n";
    if (lines.size() > 50) std::cout << "  ... and " << lines.size() - 50 << " more\n";
    printSlurmStatus(dir, std::cout);
    return kExitOk;
  }

  int runOneItem() {
    if (out_.empty()) return reportError(name(), invalidArgument("--item K needs --out DIR (the batch's folder)"));
    const fs::path dir = fs::absolute(out_).lexically_normal();
    auto plan = batch::readPlan(dir);
    if (!plan) return reportError(name(), plan.status());
    if (size_t(item_) >= plan->items.size())
      return reportError(name(), invalidArgument("--item " + std::to_string(item_) + ": the plan has " +
                                                 std::to_string(plan->items.size()) + " items (0 to " +
                                                 std::to_string(plan->items.size() - 1) + ")"));
    const auto& item = plan->items[size_t(item_)];
    if (!item.session.empty()) output_guard::addInput(item.session);
    if (!item.model.empty()) output_guard::addInput(item.model);
    if (Status s = claimOutputFolder((dir / batch::kItemsDir).string(), "--out"); !s) return reportError(name(), s);
    batch::RunItemOptions o;
    std::error_code ec;
    o.exe = fs::read_symlink("/proc/self/exe", ec);
    const char* job = std::getenv("SLURM_ARRAY_JOB_ID");
    const char* task = std::getenv("SLURM_ARRAY_TASK_ID");
    o.attempt = job && task ? std::string("slurm:") + job + "_" + task : "local:" + std::to_string(::getpid());
    o.threads = threads_ > 0 ? threads_ : job && task ? slurmCpusPerTask() : coresHere();
    auto rec = batch::runItem(dir, item, o);
    if (!rec) return reportError(name(), rec.status());
    // The record says how the item went; the exit code only whether one was written.
    std::cout << item.id << ": " << rec->status << (rec->message.empty() ? "" : ": " + forTerminal(rec->message)) << "\n";
    return kExitOk;
  }

  // A Slurm task's threads: the CPUs Slurm allotted it (SLURM_CPUS_PER_TASK, set
  // when the job asks --cpus-per-task), else 1 (a task is given one CPU by default).
  static int slurmCpusPerTask() {
    const char* c = std::getenv("SLURM_CPUS_PER_TASK");
    if (!c || !*c) return 1;
    char* end = nullptr;
    const long n = std::strtol(c, &end, 10);
    return end && *end == '\0' && n >= 1 && n <= 256 ? int(n) : 1;
  }

  std::vector<std::string> args_, plugins_;
  std::string out_, engine_ = "local", slurmArgs_;
  int jobs_ = 0, slurmParallel_ = 0, retries_ = 2, threads_ = 0;
  int item_ = -1;
  int lockFd_ = -1;  // DIR/.batch.lock, held for the run (released when the process ends)
  bool noWait_ = false, retryFailed_ = false;
};

BLURMATCH_REGISTER_VERB(BatchVerb);

}  // namespace
}  // namespace blurmatch::app

// The diagnose loop's power over random cameras (docs/diagnose.md, "Power, measured"):
// N hw_sim sessions (default 60) with one or two hidden session-scope effects drawn
// from a fixed seed, each run through diagnose as its verdicts direct (at most 3
// steps), then estimate --model against truth.jsonl. Prints markdown tables.
//   build/bin/bench_sweep [--sessions N | --quick] [--only i,j,...] [--seed S]
//                         [--jobs J] [--work DIR] [--json FILE] [--blurmatch PATH] [--reuse | --reestimate]
// --quick: the first 6 sessions. --jobs: sessions at once (default 2; diagnose's
// fits run on 2 threads each). DIR (default build-bench/sweep) keeps each session's
// render (reused when its scene is unchanged) and the loop's outputs. --json: one
// record a session (every step's verdict, the z-scores, the estimate's errors).
// --reuse: tabulate what an earlier run left in DIR, running nothing (a session
// it did not finish is listed as "not run"). --reestimate: the same, but
// `estimate --model` is run again on each session with the model its loop
// ended on (after a change of the estimate alone; the renders, the diagnose
// steps and the estimate without a model are read as they are).
#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <mutex>
#include <thread>

#include "bench/bench_sweep.h"
#include "config/files.h"

extern char** environ;

using namespace blurmatch;
using namespace blurmatch::bench::sweep;

namespace {

// Runs `binary args` with stdout and stderr into files beside `logBase`, waits,
// and returns what it printed.
RunResult spawn(const std::string& binary, const std::vector<std::string>& args, const fs::path& logBase) {
  RunResult res;
  std::vector<std::string> argv{binary};
  argv.insert(argv.end(), args.begin(), args.end());
  std::vector<char*> cargv;
  for (auto& a : argv) cargv.push_back(a.data());
  cargv.push_back(nullptr);
  const std::string out = logBase.string() + ".out", err = logBase.string() + ".err";
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_addopen(&fa, 2, err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, binary.c_str(), &fa, nullptr, cargv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) {
    res.err = "cannot start " + binary + ": " + std::strerror(rc);
    return res;
  }
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  res.exitCode = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  res.out = readFile(out), res.err = readFile(err);
  return res;
}

std::vector<int> parseList(const std::string& text) {
  std::vector<int> v;
  std::stringstream ss(text);
  for (std::string item; std::getline(ss, item, ',');)
    if (!item.empty()) v.push_back(std::atoi(item.c_str()));
  return v;
}

}  // namespace

int main(int argc, char** argv) {
  int sessions = 60, jobs = 2;
  bool reuse = false, reestimate = false;
  uint32_t seed = 3434;
  std::string work = "build-bench/sweep", jsonOut, only;
  std::string binary = (fs::path(argv[0]).parent_path() / "blurmatch").string();
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const bool hasValue = i + 1 < argc;
    if (a == "--quick") sessions = 6;
    else if (a == "--sessions" && hasValue) sessions = std::atoi(argv[++i]);
    else if (a == "--only" && hasValue) only = argv[++i];
    else if (a == "--seed" && hasValue) seed = static_cast<uint32_t>(std::strtoul(argv[++i], nullptr, 10));
    else if (a == "--jobs" && hasValue) jobs = std::max(1, std::atoi(argv[++i]));
    else if (a == "--work" && hasValue) work = argv[++i];
    else if (a == "--json" && hasValue) jsonOut = argv[++i];
    else if (a == "--blurmatch" && hasValue) binary = argv[++i];
    else if (a == "--reuse") reuse = true;
    else if (a == "--reestimate") reuse = reestimate = true;
    else {
      std::cerr << "bench_sweep: unknown or incomplete option " << a
                << "\nusage: bench_sweep [--sessions N | --quick] [--only i,j] [--seed S] [--jobs J] [--work DIR] "
                   "[--json FILE] [--blurmatch PATH] [--reuse | --reestimate]\n";
      return 2;
    }
  }
  if (access(binary.c_str(), X_OK) != 0) {
    std::cerr << "bench_sweep: " << binary << ": not an executable (build the blurmatch target, or --blurmatch PATH)\n";
    return 2;
  }
  std::vector<int> indices = only.empty() ? std::vector<int>{} : parseList(only);
  if (indices.empty())
    for (int i = 0; i < sessions; ++i) indices.push_back(i);
  std::vector<SessionResult> results(indices.size());
  std::atomic<size_t> next{0};
  std::mutex printMutex;
  const auto start = std::chrono::steady_clock::now();
  auto worker = [&] {
    for (size_t k; (k = next++) < indices.size();) {
      const SessionSpec spec = drawSession(seed, indices[k]);
      const fs::path dir = fs::path(work) / ("s" + std::to_string(spec.index));
      int call = 0;
      const auto t0 = std::chrono::steady_clock::now();
      Runner run = [&](const std::vector<std::string>& args) {
        // The outputs are on disk already (--reestimate: all but the estimate with the model).
        const bool withModel = std::find(args.begin(), args.end(), "--model") != args.end();
        if (reuse && !(reestimate && args.at(0) == "estimate" && withModel)) return RunResult{0, "", ""};
        fs::create_directories(dir / "logs");
        return spawn(binary, args, dir / "logs" / (std::to_string(call++) + "-" + args.at(0)));
      };
      results[k] = runSession(spec, dir, run, 1, reuse);
      results[k].wallS = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const auto& r = results[k];
      std::lock_guard<std::mutex> lock(printMutex);
      std::cerr << "session " << spec.index << ": hidden";
      for (const auto& h : spec.effects) std::cerr << " " << h.kind << " (" << h.label << ")";
      std::cerr << "; named " << (r.named.empty() ? "none" : joinNames(r.named)) << "; false "
                << (r.falseNamed.empty() ? "none" : joinNames(r.falseNamed)) << "; chi2/dof " << r.chi2DofAfter
                << (r.unexplainedAfter ? " unexplained" : "") << "; r err " << r.medR << " l err " << r.medL
                << " dist " << r.worstDistPct << " %; " << fmt(r.wallS, 1) << " s"
                << (r.error.empty() ? "" : "; error: " + r.error) << "\n";
    }
  };
  std::vector<std::thread> threads;
  for (int t = 0; t < jobs; ++t) threads.emplace_back(worker);
  for (auto& t : threads) t.join();
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  // With --reuse, the sessions an earlier run did not finish are left out of the tables.
  int notRun = 0;
  if (reuse) {
    std::vector<SessionResult> done;
    for (auto& r : results)
      if (r.error.rfind("not run", 0) == 0) ++notRun;
      else done.push_back(std::move(r));
    results = std::move(done);
  }
  std::cout << "## bench_sweep: " << results.size() << " sessions, seed " << seed << ", " << jobs
            << " at once, " << fmt(wall, 0) << " s wall"
            << (reuse ? std::string(reestimate ? " (--reestimate" : " (--reuse") + ": read from " + work + ", " +
                            std::to_string(notRun) + " not run)"
                      : std::string())
            << "\n\n"
            << tables(results);
  if (!jsonOut.empty()) {
    nlohmann::json j = nlohmann::json::array();
    for (const auto& r : results) j.push_back(toJson(r));
    if (Status s = writeFileAtomic(jsonOut, j.dump(1) + "\n"); !s.isOk()) {
      std::cerr << "bench_sweep: " << s.toString() << "\n";
      return 1;
    }
  }
  int errors = 0;
  for (const auto& r : results) errors += r.error.empty() ? 0 : 1;
  return errors ? 1 : 0;
}

// The engines of `blurmatch batch`: where the items of a plan run. Both run each
// item as `blurmatch batch --item K --out DIR` and read how it went from the
// record it leaves (DIR/items/<id>/item.json), so their outputs are the same.
#pragma once

#include <filesystem>
#include <ostream>
#include <string>
#include <vector>

#include "batch/item.h"
#include "config/status.h"

namespace blurmatch::app {

struct EngineOptions {
  std::filesystem::path batchDir;  // absolute
  std::filesystem::path exe;       // this blurmatch
  int jobs = 1;                    // local: worker processes
  int threads = 1;                 // local: each item's verbs' threads (--threads of `batch --item`)
  std::string slurmArgs;           // slurm: passed to sbatch, split at spaces
  int slurmParallel = 0;           // slurm: %K (0: none)
  int retries = 2;                 // slurm: resubmissions of tasks the node ended
  bool wait = true;                // slurm: wait for the array
  bool progress = false;           // draw a progress line on stderr
};

// Runs plan.items[k] for each k of `todo` on `jobs` worker processes. An item
// whose process ends without a record (killed, crashed) gets one saying so.
// An error only where the workers cannot be started at all.
Status runLocalEngine(const batch::Plan& plan, const std::vector<size_t>& todo, const EngineOptions& options);

// Submits one Slurm job array over `todo` (task id = item index), waits for it
// (unless !wait), and resubmits, at most `retries` times, the items whose task
// Slurm ended (NODE_FAIL, PREEMPTED, TIMEOUT, CANCELLED, BOOT_FAIL,
// OUT_OF_MEMORY, DEADLINE) without the item's record: never an item that
// recorded a failure of its own. Unavailable when sbatch is not found.
Status runSlurmEngine(const batch::Plan& plan, const std::vector<size_t>& todo, const EngineOptions& options);

// A Slurm job of DIR (DIR/slurm/jobs.json) with tasks still queued or running,
// or "" (none, or no Slurm here): a second run must not submit its items again.
std::string pendingSlurmJob(const std::filesystem::path& batchDir);

// The Slurm jobs of DIR (DIR/slurm/jobs.json) still in the queue, for `batch status`.
void printSlurmStatus(const std::filesystem::path& batchDir, std::ostream& out);

}  // namespace blurmatch::app

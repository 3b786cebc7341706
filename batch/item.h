// A batch's items: what each one reads and runs, the plan file that lists them,
// the record each item leaves in its folder, and when an item counts as done.
//
//   DIR/plan.json                  the items of the manifest, resolved (format blurmatch.batch-plan/1)
//   DIR/items/<id>/item.json       the item's record (format blurmatch.batch-item/1)
//   DIR/items/<id>/log.txt         what its steps printed
//   DIR/items/<id>/...             its outputs: estimate.json, diagnosis.json, session/ (simulated), ...
//
// An item's folder is written as DIR/items/.tmp.<id>.<pid> and renamed into place
// when its record is written, so DIR/items/<id> is always a whole attempt.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "config/status.h"

namespace blurmatch::batch {

inline constexpr const char* kPlanFormat = "blurmatch.batch-plan/1";
inline constexpr const char* kItemFormat = "blurmatch.batch-item/1";
inline constexpr const char* kPlanFile = "plan.json";
inline constexpr const char* kItemFile = "item.json";
inline constexpr const char* kItemLog = "log.txt";
inline constexpr const char* kItemsDir = "items";

// The steps an item can run, in the order they run.
//   simulate  (scene items, always first) hw_sim renders the scene into session/
//   estimate  blurmatch estimate -> estimate.json
//   truth     (scene items) the estimate against the simulator's truth -> truth.json
//   diagnose  blurmatch diagnose -> diagnosis.json (and diagnosis/index.html with report: on)
//   composite blurmatch composite --cpu -> composite/
inline const std::vector<std::string>& stepOrder() {
  static const std::vector<std::string> steps = {"simulate", "estimate", "truth", "diagnose", "composite"};
  return steps;
}

struct Item {
  std::string id;          // the folder name under DIR/items
  std::string kind;        // "session" or "scene"
  std::string session;     // session items: the session folder (absolute)
  std::string sceneYaml;   // scene items: the scene to render
  std::string source;      // where it came from: "manifest.yaml line 12" (+ the glob match or grid point)
  std::string rig;         // the rig it belongs to (a label for the report)
  std::string camera;      // the camera within the rig
  std::string model;       // a camera model file (absolute), or ""
  std::vector<std::string> steps;  // in stepOrder()
  // Per step, the options passed to its verb after its inputs and outputs
  // ({"estimate": ["--psf", "exact"], ...}).
  nlohmann::json args = nlohmann::json::object();
  // Per step, the threads the manifest gives its verb (`estimate: {jobs: 2}`):
  // {"estimate": 2}. A step not named takes the engine's count
  // (RunItemOptions::threads). Not part of the inputs hash: the outputs are the
  // same whatever the threads.
  nlohmann::json jobs = nlohmann::json::object();
  // Plugins (FILE.so, absolute) passed to every verb of the item as --plugin
  // (simulate, estimate, diagnose, composite), in order; each file's bytes are
  // part of the inputs hash.
  std::vector<std::string> plugins;
};

struct Plan {
  std::string manifest;  // the manifest's path, as given
  std::vector<Item> items;
};

nlohmann::json toJson(const Item& item);
nlohmann::json toJson(const Plan& plan);
Expected<Plan> planFromJson(const nlohmann::json& j, const std::string& where);
// DIR/plan.json, written atomically / read strictly.
Status writePlan(const std::filesystem::path& dir, const Plan& plan);
Expected<Plan> readPlan(const std::filesystem::path& dir);

// The content hash of everything an item's outputs depend on: the item's
// definition (kind, steps, options, scene text), session.json and frames.jsonl
// of its session, its camera model file, its plugins' files, and blurmatch's
// version (not the threads its verbs run on). Hex SHA-256.
// Fails (NotFound, InvalidArgument naming the file) where an input cannot be read.
Expected<std::string> inputsHash(const Item& item);

// What an item left: its record.
struct ItemRecord {
  std::string id;
  std::string status;       // "ok" or "failed"
  // failed: "input" (a step refused its input: exit 2), "work" (a step failed:
  // exit 1 or a signal), "batch" (the item could not be started)
  std::string failure;
  std::string failedStep;
  int exitCode = 0;
  std::string message;      // the failing step's last error line
  std::string inputsHash;
  std::string attempt;      // who ran it: "local:<pid>" or "slurm:<job>_<task>"
  std::string host;
  double seconds = 0;
  int64_t finishedNs = 0;   // wall clock at the end
  struct Output {
    std::string path;       // relative to the item's folder
    int64_t bytes = 0;
  };
  std::vector<Output> outputs;  // the files the steps wrote (not the simulated session's frames)
  nlohmann::json steps = nlohmann::json::array();  // [{step, exit_code, seconds}]
  nlohmann::json item = nlohmann::json::object();   // the item's definition, as in plan.json
  // From the session's frames.jsonl where it could be read: start_ns (the first
  // frame's host timestamp, else its camera timestamp), frames, frames_not_ok.
  nlohmann::json sessionFacts = nlohmann::json::object();
};

nlohmann::json toJson(const ItemRecord& r);
Expected<ItemRecord> itemRecordFromJson(const nlohmann::json& j, const std::string& where);
Expected<ItemRecord> readItemRecord(const std::filesystem::path& itemDir);

// Where an item stands against its inputs.
enum class ItemState {
  kTodo,           // never run, or run on other inputs, or its outputs are incomplete
  kDone,           // ok, its outputs whole, and the same inputs hash
  kFailedOnInput,  // failed on its own input (exit 2) with these same inputs: running again changes nothing
  kFailed,         // failed for another reason (worth another try)
};
std::string_view stateName(ItemState s);
// `hash` is inputsHash(item); `why` (optional) says what made it kTodo or failed.
ItemState itemState(const std::filesystem::path& batchDir, const Item& item, const std::string& hash,
                    std::string* why = nullptr);

std::filesystem::path itemDir(const std::filesystem::path& batchDir, const std::string& id);

// Runs one item in this process's name: its steps as child processes of
// `blurmatch` (the executable at `exe`), in DIR/items/.tmp.<id>.<pid>, renamed to
// DIR/items/<id> at the end, failed or not. Returns the record written; an
// error only where no record could be written at all.
struct RunItemOptions {
  std::filesystem::path exe;
  std::string attempt;  // "local:<pid>", "slurm:<job>_<task>"
  // Threads each multi-threaded step (simulate, estimate, diagnose: their
  // --jobs) runs on, where the item's `jobs` does not name the step: the local
  // engine gives max(1, cores / workers), a Slurm task its allotted CPUs.
  int threads = 1;
};

// The steps whose verb takes --jobs (threads): simulate, estimate, diagnose.
bool stepTakesThreads(const std::string& step);

// The threads a worker's item gets: `cores` shared by `workers` items at once,
// max(1, cores / workers).
int threadsPerItem(int cores, int workers);
Expected<ItemRecord> runItem(const std::filesystem::path& batchDir, const Item& item, const RunItemOptions& options);

// Records a failure for an item whose own process could not write one (killed,
// crashed): DIR/items/<id> replaced by a folder with item.json and log.txt.
Status recordFailure(const std::filesystem::path& batchDir, const Item& item, const std::string& hash,
                     const std::string& failure, int exitCode, const std::string& message,
                     const std::string& attempt, const std::string& log);

// The blurmatch version string that goes into every hash.
std::string versionString();

}  // namespace blurmatch::batch

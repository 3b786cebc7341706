// blurmatch demo: the fullest job that works end to end, on the simulated rig.
//
// It chains the same verbs a user would type, in this process, so that the demo
// exercises exactly the code paths of the real commands. It grows as features land.
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include "apps/verb.h"

namespace blurmatch::app {
namespace {
namespace fs = std::filesystem;

constexpr const char* kDemoStamp = ".blurmatch-demo";

class DemoVerb : public Verb {
 public:
  std::string name() const override { return "demo"; }
  std::string summary() const override { return "Run the whole simulated rig end to end (start here)"; }
  int order() const override { return 1; }
  void configure(CLI::App& cmd) override {
    cmd.description(
        "Runs the simulated rig from end to end and leaves every product in one folder:\n"
        "  1. marker/     the marker, printable (SVG in millimetres) and as PNG    (blurmatch marker)\n"
        "  2. session/    a capture session rendered by hw_sim, with truth.jsonl   (blurmatch simulate)\n"
        "  3.             the session validated and summarised                     (blurmatch info)\n"
        "  4. estimate.*  defocus, motion blur and blur-free pose per frame,\n"
        "                 compared with the truth                                  (blurmatch estimate)\n"
        "Each step prints the command that does it alone. Running the demo again replaces\n"
        "the folder only if an earlier demo made it.");
    cmd.add_option("--out", out_, "Folder for everything the demo makes")->capture_default_str();
    cmd.add_option("--scene", scene_, "Scene file for the simulated rig (default: the embedded scene, "
                                      "config/scenes/default.yaml)")
        ->check(CLI::ExistingFile);
    cmd.add_option("--jobs", jobs_, "Frames rendered in parallel")->capture_default_str()->check(CLI::Range(1, 64));
  }

  int run() override {
    std::error_code ec;
    if (fs::exists(out_, ec)) {
      if (!fs::exists(out_ / kDemoStamp, ec) && !fs::is_empty(out_, ec)) {
        return reportError(name(), invalidArgument(out_.string() + ": exists and was not made by `blurmatch demo`; "
                                                                   "choose another --out or remove it"));
      }
      fs::remove_all(out_, ec);
      if (ec) return reportError(name(), ioError(out_.string() + ": cannot remove: " + ec.message()));
    }
    fs::create_directories(out_ / "marker", ec);
    if (ec) return reportError(name(), ioError(out_.string() + ": cannot create: " + ec.message()));
    std::ofstream(out_ / kDemoStamp) << "made by blurmatch demo\n";

    const std::string session = (out_ / "session").string();
    std::vector<std::string> simulate = {"simulate", "--out", session, "--jobs", std::to_string(jobs_)};
    if (!scene_.empty()) simulate.insert(simulate.begin() + 1, {"--scene", scene_});

    const std::vector<Step> steps = {
        {"Printing the marker (id 7, the scene's marker; 100 mm body)",
         {"marker", "--id", "7", "--size-mm", "100", "--out", (out_ / "marker" / "marker-7.svg").string()}},
        {"", {"marker", "--id", "7", "--size-mm", "100", "--dpi", "300", "--out",
              (out_ / "marker" / "marker-7.png").string()}},
        {"Rendering a capture session on the simulated rig (hw_sim)", simulate},
        {"Reading the session back and validating every frame", {"info", session}},
        {"Estimating blur and pose in every frame",
         {"estimate", session, "--json", (out_ / "estimate.json").string(), "--csv",
          (out_ / "estimate.csv").string()}},
    };
    int shown = 0;
    const int total = 4;
    for (const auto& step : steps) {
      if (!step.title.empty()) std::cout << "\n[" << ++shown << "/" << total << "] " << step.title << "\n";
      std::cout << "  $ blurmatch";
      for (const auto& a : step.args) std::cout << " " << a;
      std::cout << "\n" << std::flush;
      int rc = runCommandLine(step.args);
      std::cout << std::flush;
      if (rc != kExitOk) {
        std::cerr << "blurmatch demo: error: step `blurmatch " << step.args.front() << "` failed (exit " << rc
                  << "); the products so far are in " << out_.string() << "\n";
        return kExitFailed;
      }
    }
    std::cout << "\nDone. Everything is in " << out_.string() << "/:\n"
              << "  marker/marker-7.svg   print it at 100% scale: the black square is 100 mm\n"
              << "  session/              the session folder (session.json, frames.jsonl, frames/, truth.jsonl)\n"
              << "  estimate.json         per-frame r, l, theta with covariance, pose, corners (estimate.csv too)\n";
    return kExitOk;
  }

 private:
  struct Step {
    std::string title;
    std::vector<std::string> args;
  };
  fs::path out_ = "demo-out";
  std::string scene_;
  int jobs_ = 2;
};

BLURMATCH_REGISTER_VERB(DemoVerb)

}  // namespace
}  // namespace blurmatch::app

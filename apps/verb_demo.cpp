// blurmatch demo: the fullest job that works end to end, on the simulated rig.
//
// It starts the simulated GigE Vision camera in this process, then chains the
// same verbs a user would type (capture, info, estimate, composite, diagnose),
// so that the demo runs exactly the code paths of the real commands.
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <sstream>
#include <memory>
#include <string>
#include <vector>

#include "apps/sim_rig.h"
#include "apps/verb.h"
#include "config/files.h"
#include "hw_sim/scene.h"

namespace blurmatch::app {
namespace {
namespace fs = std::filesystem;

constexpr const char* kDemoStamp = ".blurmatch-demo";

struct Step {
  std::string title;  // empty: continues the previous step
  std::vector<std::string> args;
};

class DemoVerb : public Verb {
 public:
  std::string name() const override { return "demo"; }
  std::string summary() const override { return "Run the whole simulated rig end to end (start here)"; }
  int order() const override { return 1; }
  void configure(CLI::App& cmd) override {
    cmd.description(
        "Runs the simulated rig from end to end and leaves every product in one folder:\n"
        "  1. marker/       the marker, printable (SVG in millimetres) and as PNG     (blurmatch marker)\n"
        "  2. capture/      a triggered capture session: hw_sim's camera served over GigE Vision\n"
        "                   on loopback, fired by the simulated trigger line            (blurmatch capture)\n"
        "  3.               the session validated and summarised                      (blurmatch info)\n"
        "  4. estimate.*    defocus, motion blur and blur-free pose per frame          (blurmatch estimate)\n"
        "  5. diagnosis/    the model against the pixels: where it fails, which effect is missing,\n"
        "                   an HTML report (diagnosis/index.html)                     (blurmatch diagnose)\n"
        "  6. composite/    a virtual twin of the marker drawn with the same blur      (blurmatch composite)\n"
        "  7. live/         the live rig headless: capture, estimate, composite at once (blurmatch run)\n"
        "  8. truth/        the same scene rendered straight to a session with its truth, and the\n"
        "                   estimator's error against that truth                       (blurmatch simulate)\n"
        "Each step prints the command that does it alone. The simulated camera needs a loopback\n"
        "address it can serve on (127.0.0.2, added as root with `ip addr add 127.0.0.2/8 dev lo`,\n"
        "or 127.0.0.1); without one, step 2 is skipped with the reason. Running the demo again\n"
        "replaces the folder only if an earlier demo made it.\n"
        "Example: blurmatch demo --out demo-out");
    cmd.add_option("--out", out_, "Folder for everything the demo makes")->capture_default_str();
    cmd.add_option("--scene", scene_, "Scene file for the simulated rig (default: the embedded scene, "
                                      "config/scenes/default.yaml)")
        ->check(CLI::ExistingFile);
    cmd.add_option("--frames", frames_, "Frames to capture")->capture_default_str()->check(CLI::Range(1, 10000));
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

    const std::string sceneName = scene_.empty() ? "the embedded default scene" : scene_;
    auto scene = loadSceneOrDefault(scene_);
    if (!scene) return reportError(name(), scene.status());
    const std::string id = std::to_string(scene->marker.id);
    const std::string sizeMm = formatNumber(scene->marker.sizeM * 1000.0);

    step("Printing the marker (id " + id + ", the scene's marker)");
    if (int rc = runStep({"marker", "--id", id, "--size-mm", sizeMm, "--out",
                          (out_ / "marker" / ("marker-" + id + ".svg")).string()});
        rc != kExitOk)
      return rc;
    if (int rc = runStep({"marker", "--id", id, "--size-mm", sizeMm, "--dpi", "300", "--out",
                          (out_ / "marker" / ("marker-" + id + ".png")).string()});
        rc != kExitOk)
      return rc;

    step("Triggered capture from the simulated GigE Vision camera (" + sceneName + ")");
    const fs::path captured = out_ / "capture";
    bool haveCapture = false;
    if (int rc = capture(*scene, captured, &haveCapture); rc != kExitOk) return rc;

    const fs::path truthSession = out_ / "truth";
    const fs::path session = haveCapture ? captured : truthSession;
    if (!haveCapture) {
      std::cout << "  (rendering the scene straight to a session instead)\n";
      if (int rc = simulate(truthSession); rc != kExitOk) return rc;
    }

    step("Reading the session back and validating every frame");
    if (int rc = runStep({"info", session.string()}); rc != kExitOk) return rc;

    step("Estimating blur and pose in every frame");
    if (int rc = runStep({"estimate", session.string(), "--json", (out_ / "estimate.json").string(), "--csv",
                          (out_ / "estimate.csv").string()});
        rc != kExitOk)
      return rc;

    step("Diagnosing the image-formation model against the frames");
    if (int rc = runStep({"diagnose", session.string(), "--report", (out_ / "diagnosis").string(), "--json",
                          (out_ / "diagnosis.json").string()});
        rc != kExitOk)
      return rc;

    step("Compositing a virtual twin of the marker with the estimated blur");
    if (int rc = runStep({"composite", session.string(), "--object", "twin", "--estimate",
                          (out_ / "estimate.json").string(), "--out", (out_ / "composite").string()});
        rc != kExitOk)
      return rc;

    step("Live: capture, estimate and composite at once, headless");
    if (haveCapture) {
      if (int rc = runStep({"run", "--sim", scene_.empty() ? "default" : scene_, "--frames", std::to_string(frames_),
                            "--headless", "--out", (out_ / "live").string()});
          rc != kExitOk)
        return rc;
    } else {
      std::cout << "  skipped: it needs the simulated camera, which has no address to serve on\n";
    }

    step("The estimator against the simulator's truth");
    if (haveCapture) {
      if (int rc = simulate(truthSession); rc != kExitOk) return rc;
    }
    if (int rc = runStep({"estimate", truthSession.string(), "--json", (out_ / "truth-estimate.json").string()});
        rc != kExitOk)
      return rc;

    std::cout << "\nDone. Everything is in " << out_.string() << "/:\n"
              << "  marker/marker-" << id << ".svg   print it at 100% scale (the black square is " << sizeMm
              << " mm)\n"
              << (haveCapture ? "  capture/              the triggered capture session (rig/ holds its rig.yaml and "
                                "calibration.yaml)\n"
                              : "")
              << "  estimate.json         per-frame r, l, theta with covariance, pose, corners (estimate.csv too)\n"
              << "  diagnosis/index.html  the model against the measurements (open it in a browser)\n"
              << "  composite/contact.png the frames with the blurred virtual twin\n"
              << (haveCapture ? "  live/live/            the live view's frames (overlay: PSF, fit status); live/session the "
                                "session it recorded\n"
                              : "")
              << "  truth/                the scene rendered with truth.jsonl; truth-estimate.json\n";
    return kExitOk;
  }

 private:
  void step(const std::string& title) { std::cout << "\n[" << ++shown_ << "/8] " << title << "\n"; }

  int runStep(const std::vector<std::string>& args) {
    std::cout << "  $ blurmatch";
    for (const auto& a : args) std::cout << " " << a;
    std::cout << "\n" << std::flush;
    int rc = runCommandLine(args);
    std::cout << std::flush;
    if (rc == kExitLosses) {
      // A complete, valid session that lost frames: the demo goes on with it, and says so.
      std::cout << "  (the session is complete but lost frames: see its frames.jsonl)\n";
      return kExitOk;
    }
    if (rc != kExitOk)
      std::cerr << "blurmatch demo: error: step `blurmatch " << args.front() << "` failed (exit " << rc
                << "); the products so far are in " << out_.string() << "\n";
    return rc == kExitOk ? kExitOk : kExitFailed;
  }

  int simulate(const fs::path& dir) {
    std::vector<std::string> args = {"simulate", "--out", dir.string(), "--jobs", std::to_string(jobs_)};
    if (!scene_.empty()) args.insert(args.begin() + 1, {"--scene", scene_});
    return runStep(args);
  }

  // Serves the scene on a loopback address and captures from it with the sim
  // trigger, through the `capture` verb. *captured false: no address to serve on.
  int capture(const hwsim::Scene& scene, const fs::path& dir, bool* captured) {
    auto rig = startSimRig(scene, out_ / "rig", 10.0, "DEMO", std::cout);
    if (!rig) {
      if (rig.status().code() != StatusCode::kUnavailable) return reportError(name(), rig.status());
      std::cout << "  skipped: " << rig.status().message() << "\n";
      return kExitOk;
    }
    int rc = runStep({"capture", "--rig", rig->rigFile.string(), "--frames", std::to_string(frames_), "--out",
                      dir.string()});
    if (rc != kExitOk) return rc;
    *captured = true;
    return kExitOk;
  }

  fs::path out_ = "demo-out";
  std::string scene_;
  int frames_ = 12;
  int jobs_ = 2;
  int shown_ = 0;
};

BLURMATCH_REGISTER_VERB(DemoVerb)

}  // namespace
}  // namespace blurmatch::app

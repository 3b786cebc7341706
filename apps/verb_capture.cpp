// blurmatch capture: a camera (triggered or free run) into a session folder.

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <iostream>
#include <string>
#include <vector>

#include "apps/capture_job.h"
#include "apps/rig_capture.h"
#include "apps/stop_signal.h"
#include "apps/verb.h"
#include "config/output_guard.h"

namespace blurmatch::app {
namespace {

class CaptureVerb : public Verb {
 public:
  std::string name() const override { return "capture"; }
  std::string summary() const override { return "Capture frames from a GenICam camera into a session folder"; }
  int order() const override { return 30; }
  void configure(CLI::App& cmd) override {
    cmd.description(
        "Opens the camera (rig file's camera.device_id, or --camera, or the first camera found), configures it\n"
        "from the rig file (pixel format, ROI, exposure, gain, trigger, frame rate; what the camera adjusts is\n"
        "printed), and records a session (docs/session-format.md): Mono8 to Mono16, the Bayer mosaics\n"
        "(RG/GR/GB/BG, 8 to 16 bit; recorded raw, never demosaiced) and RGB8. With camera.trigger.mode: on\n"
        "and a trigger backend (gpiod, sim), each trigger pulse is matched to its frame or recorded as missing.\n"
        "Without --rig: free run with the camera's own settings. Ctrl-C stops with a valid session.\n"
        "A rig file that lists several cameras (cameras:) fires them all from its one trigger and writes a\n"
        "session per camera under --out, with rig.json tying their frames by trigger (`blurmatch info OUT`).\n"
        "Exit 0: every frame ok; 3: completed with losses; 1: the capture failed (the cause is named).\n"
        "Example: blurmatch capture --camera Aravis-Fake-GV01 --frames 200 --out S\n"
        "         blurmatch capture --rig rig.yaml --frames 3000 --out session-01");
    cmd.add_option("--rig", rig_, "Rig YAML (`blurmatch config show rig`)");
    auto* frames = cmd.add_option("--frames", frames_, "Stop after N frame lines (whatever their status)");
    auto* duration = cmd.add_option("--duration", durationS_, "Stop after S seconds");
    frames->excludes(duration);
    cmd.add_option("--out", out_, "Session folder to create")->required();
    cmd.add_option("--camera", camera_, "Device ID (overrides the rig file's camera.device_id)");
    cmd.add_flag("--reconnect", reconnect_, "Reopen a lost camera and go on (triggers meanwhile are missing)");
    cmd.add_flag("--overwrite", overwrite_, "Replace the session in an existing folder (only its own files; docs/outputs.md)");
  }

  int run() override {
    if (frames_ <= 0 && durationS_ <= 0)
      return reportError(name(), invalidArgument("give --frames N or --duration S"));
    output_guard::addInput(rig_);
    if (Status s = claimOutputFolder(out_, "--out"); !s) return reportError(name(), s);
    CaptureRequestArgs args;
    args.rigPath = rig_;
    args.deviceId = camera_;
    args.outDir = out_;
    args.frames = frames_;
    args.durationS = durationS_;
    args.reconnect = reconnect_;
    args.overwrite = overwrite_;
    if (!rig_.empty()) {
      auto rig = loadRigForCapture(rig_);
      if (!rig) return reportError(name(), rig.status());
      if (!rig->cameras.empty()) {
        if (!camera_.empty())
          return reportError(name(), invalidArgument("--camera names one camera; " + rig_ + " lists " +
                                                     std::to_string(rig->cameras.size()) + " (cameras:)"));
        installStopSignals();
        RigCaptureHooks hooks;
        hooks.stopRequested = [] { return stopRequested(); };
        const bool tty = stderrIsTty();
        hooks.onWarning = [tty](const std::string& w) {
          std::fprintf(stderr, "%sblurmatch capture: warning: %s\n", tty ? "\r\033[K" : "", w.c_str());
        };
        // One live line for the rig: each camera's counts, in the rig's order.
        if (tty)
          hooks.onProgress = [](const std::vector<acquisition::CaptureProgress>& all) {
            std::string line = "\r";
            double elapsed = 0;
            for (size_t i = 0; i < all.size(); ++i) {
              const auto& p = all[i];
              char part[160];
              std::snprintf(part, sizeof part, "%scamera %zu: %lld ok %lld missing %lld incomplete%s",
                            i ? "  |  " : "", i + 1, (long long)p.ok, (long long)p.missing, (long long)p.incomplete,
                            p.reconnecting ? " reconnecting" : "");
              line += part;
              elapsed = std::max(elapsed, p.elapsedS);
            }
            char tail[32];
            std::snprintf(tail, sizeof tail, "  %6.1f s\033[K", elapsed);
            std::fputs((line + tail).c_str(), stderr);
          };
        if (tty) hooks.onCapturesEnded = [] { std::fprintf(stderr, "\n"); };
        return runRigCapture(name(), args, *rig, hooks, std::cout);
      }
      args.preloadedRig = std::move(*rig);
    }
    auto job = prepareCapture(args);
    if (!job) return reportError(name(), job.status());

    job->options.stopRequested = [] { return stopRequested(); };
    const bool tty = stderrIsTty();
    if (tty)
      job->options.onProgress = [](const acquisition::CaptureProgress& p) {
        std::fprintf(stderr, "\r%8lld frames  %8lld ok  %5lld missing  %5lld incomplete  %5lld other  %6.1f fps  %6.1f s%s",
                     (long long)p.lines, (long long)p.ok, (long long)p.missing, (long long)p.incomplete,
                     (long long)(p.lost - p.missing - p.incomplete), p.fps, p.elapsedS,
                     p.reconnecting ? "  reconnecting" : "");
      };
    job->options.onWarning = [tty](const std::string& w) {
      std::fprintf(stderr, "%sblurmatch capture: warning: %s\n", tty ? "\r\033[K" : "", w.c_str());
    };
    installStopSignals();
    const int rc = runCaptureJob(name(), *job, std::cout);
    if (tty) std::fprintf(stderr, "\n");
    return rc;
  }

 private:
  std::string rig_, out_, camera_;
  int64_t frames_ = 0;
  double durationS_ = 0;
  bool reconnect_ = false, overwrite_ = false;
};

BLURMATCH_REGISTER_VERB(CaptureVerb)

}  // namespace
}  // namespace blurmatch::app

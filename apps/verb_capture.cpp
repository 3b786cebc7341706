// blurmatch capture: a camera (triggered or free run) into a session folder.
#include <signal.h>

#include <atomic>
#include <cstdio>
#include <iostream>

#include "acquisition/calibration.h"
#include "acquisition/camera.h"
#include "acquisition/capture.h"
#include "acquisition/trigger.h"
#include "apps/verb.h"
#include "config/config.h"
#include "session/session.h"

namespace blurmatch::app {
namespace {

std::atomic<bool> gStop{false};
void onSignal(int) {
  gStop = true;
  signal(SIGINT, SIG_DFL);  // a second Ctrl-C kills
}

acquisition::CameraRequest requestFrom(const CameraConfig& c) {
  acquisition::CameraRequest r;
  r.pixelFormat = std::string(pixelFormatName(c.pixelFormat));
  if (c.width > 0) r.width = c.width;
  if (c.height > 0) r.height = c.height;
  r.offsetX = c.offsetX;
  r.offsetY = c.offsetY;
  if (c.exposureUs > 0) r.exposureUs = c.exposureUs;
  r.gainDb = c.gainDb;
  if (c.frameRateHz > 0) r.frameRateHz = c.frameRateHz;
  if (c.packetSize > 0) r.packetSize = c.packetSize;
  acquisition::CameraRequest::Trigger t;
  t.enabled = c.trigger.enabled;
  t.source = c.trigger.source;
  t.activation = std::string(triggerActivationName(c.trigger.activation));
  r.trigger = t;
  return r;
}

class CaptureVerb : public Verb {
 public:
  std::string name() const override { return "capture"; }
  std::string summary() const override { return "Capture frames from a GenICam camera into a session folder"; }
  int order() const override { return 30; }
  void configure(CLI::App& cmd) override {
    cmd.description(
        "Opens the camera (rig file's camera.device_id, or --camera, or the first camera found), configures it\n"
        "from the rig file (pixel format, ROI, exposure, gain, trigger, frame rate; what the camera adjusts is\n"
        "printed), and records a session (shared/specs/session-format.md). With camera.trigger.mode: on and a\n"
        "trigger backend (gpiod, sim), each trigger pulse is matched to its frame or recorded as missing.\n"
        "Without --rig: free run with the camera's own settings. Ctrl-C stops with a valid session.\n"
        "Example: blurmatch capture --camera Aravis-Fake-GV01 --frames 200 --out S");
    cmd.add_option("--rig", rig_, "Rig YAML (`blurmatch config show rig`)");
    auto* frames = cmd.add_option("--frames", frames_, "Stop after N frame lines (whatever their status)");
    auto* duration = cmd.add_option("--duration", durationS_, "Stop after S seconds");
    frames->excludes(duration);
    cmd.add_option("--out", out_, "Session folder to create")->required();
    cmd.add_option("--camera", camera_, "Device ID (overrides the rig file's camera.device_id)");
    cmd.add_flag("--reconnect", reconnect_, "Reopen a lost camera and go on (triggers meanwhile are missing)");
    cmd.add_flag("--overwrite", overwrite_, "Replace an existing session folder");
  }

  int run() override {
    if (frames_ <= 0 && durationS_ <= 0)
      return reportError(name(), invalidArgument("give --frames N or --duration S"));
    std::optional<RigConfig> rig;
    if (!rig_.empty()) {
      auto loaded = loadRigConfig(rig_);
      if (!loaded) return reportError(name(), loaded.status());
      ValidationResult v = validate(*loaded);
      for (const auto& m : v.messages) std::cerr << m.toString() << "\n";
      if (!v.usable()) return reportError(name(), v.toStatus());
      rig = *loaded;
    }
    std::string deviceId = !camera_.empty() ? camera_ : rig ? rig->camera.deviceId : "";
    std::optional<acquisition::CameraRequest> request;
    if (rig) request = requestFrom(rig->camera);

    auto open = [&]() -> Expected<std::unique_ptr<acquisition::CameraBackend>> {
      BM_ASSIGN_OR_RETURN(auto cam, acquisition::openCamera("aravis", deviceId));
      if (request) {
        BM_ASSIGN_OR_RETURN(auto applied, cam->configure(*request));
        for (const auto& a : applied.adjustments) std::cerr << "camera adjusted: " << a << "\n";
      }
      return cam;
    };
    auto opened = open();
    if (!opened) return reportError(name(), opened.status());
    std::unique_ptr<acquisition::CameraBackend> cam = std::move(*opened);
    deviceId = cam->identity().deviceId;  // reopen the same camera
    auto settings = cam->settings();
    if (!settings) return reportError(name(), settings.status());
    if (settings->bitDepth == 0)
      return reportError(name(), unsupported("camera pixel format " + settings->pixelFormat +
                                             " is not mono (Mono8/10/12/16); set camera.pixel_format"));

    session::SessionInfo info;
    info.source = "aravis:" + deviceId;
    info.camera.width = settings->width;
    info.camera.height = settings->height;
    info.camera.pixelFormat = settings->pixelFormat;
    info.camera.bitDepth = settings->bitDepth;
    if (rig && !rig->camera.calibration.empty()) {
      auto k = acquisition::loadIntrinsics(rig->camera.calibration, settings->width, settings->height);
      if (!k) return reportError(name(), k.status());
      info.camera.intrinsics = *k;
    }
    if (rig) {
      session::MarkerInfo marker;
      marker.sizeM = rig->marker.sizeM;
      marker.id = rig->marker.id;
      info.marker = marker;
    }
    const auto& id = cam->identity();
    info.extra["acquisition"] = {{"device_id", id.deviceId}, {"vendor", id.vendor}, {"model", id.model},
                                 {"serial", id.serial}, {"address", id.address}, {"triggered", settings->triggered},
                                 {"trigger_source", settings->triggerSource}};
    if (settings->exposureUs) info.extra["acquisition"]["exposure_us"] = *settings->exposureUs;

    std::unique_ptr<acquisition::TriggerBackend> trigger;
    acquisition::CaptureOptions options;
    if (rig && settings->triggered && rig->trigger.backend != TriggerBackend::kNone) {
      acquisition::TriggerOptions t;
      t.backend = std::string(triggerBackendName(rig->trigger.backend));
      t.chip = rig->trigger.chip;
      t.line = rig->trigger.line;
      t.strobeLine = rig->trigger.strobeLine;
      t.simAddress = id.address.empty() ? "127.0.0.2" : id.address;
      auto made = acquisition::createTrigger(t);
      if (!made) return reportError(name(), made.status());
      trigger = std::move(*made);
      options.triggerRateHz = rig->trigger.rateHz;
      options.triggerWidthUs = rig->trigger.pulseWidthUs;
      info.extra["acquisition"]["trigger"] = {{"backend", t.backend}, {"rate_hz", options.triggerRateHz},
                                              {"pulse_width_us", options.triggerWidthUs}};
    }

    session::WriteOptions w;
    w.overwrite = overwrite_;
    if (rig) w.pngCompression = rig->output.pngCompression;
    auto writer = session::SessionWriter::create(out_, info, w);
    if (!writer) return reportError(name(), writer.status());

    options.maxFrames = frames_;
    options.durationS = durationS_;
    options.stopRequested = [] { return gStop.load(); };
    const bool tty = stderrIsTty();
    if (tty)
      options.onProgress = [](const acquisition::CaptureProgress& p) {
        std::fprintf(stderr, "\r%8lld frames  %8lld ok  %6lld lost  %6.1f fps  %6.1f s%s", (long long)p.lines,
                     (long long)p.ok, (long long)p.lost, p.fps, p.elapsedS, p.reconnecting ? "  reconnecting" : "");
      };
    if (reconnect_) options.reopen = open;
    struct sigaction sa{};
    sa.sa_handler = onSignal;
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);

    auto report = acquisition::runCapture(cam, trigger.get(), **writer, options);
    if (tty) std::fprintf(stderr, "\n");
    if (!report) {
      (void)(*writer)->close();
      return reportError(name(), report.status());
    }
    info = (*writer)->info();
    info.extra["stream_stats"] = report->toJson();
    Status s = (*writer)->updateInfo(info);
    Status c = (*writer)->close();
    std::cout << out_ << ": " << report->lines << " frames (" << report->ok << " ok, " << report->incomplete
              << " incomplete, " << report->missing << " missing, " << report->dropped << " dropped) in "
              << report->elapsedS << " s";
    if (trigger) std::cout << "; " << report->triggersFired << " triggers, " << report->triggersMatched << " matched";
    std::cout << "\n";
    if (!report->writeError.isOk()) return reportError(name(), report->writeError);
    if (!report->cameraError.isOk())
      return reportError(name(), report->cameraError.withContext("capture stopped; the session holds " +
                                                                  std::to_string(report->lines) + " frames"));
    if (!s) return reportError(name(), s);
    if (!c) return reportError(name(), c);
    return kExitOk;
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

// blurmatch run: the live rig. Acquisition, estimation and compositing at once:
// the capture records every frame into a session (as `blurmatch capture`), and
// the live loop draws the newest recorded frame with the virtual object at the
// estimated pose and blur, the PSF's shape and the fit's status, in a window or
// (--headless) into PNGs. The live loop takes frames from a one-frame mailbox:
// what it cannot keep up with is skipped for display, never lost from the session.

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <mutex>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "apps/camera_model_use.h"
#include "apps/capture_job.h"
#include "apps/frame_composite.h"
#include "apps/live_view.h"
#include "apps/rig_capture.h"
#include "apps/sim_rig.h"
#include "hw_sim/simulate.h"
#include "apps/stop_signal.h"
#include "apps/verb.h"
#include "config/output_guard.h"
#include "config/failpoint.h"
#include "config/files.h"
#include "render/gl_compositor.h"
#include "session/camera_model_file.h"
#include "render/live_window.h"

namespace blurmatch::app {
namespace {
namespace fs = std::filesystem;

std::string defaultOut() {
  std::time_t t = std::time(nullptr);
  std::tm tm{};
  localtime_r(&t, &tm);
  char buf[64];
  std::strftime(buf, sizeof buf, "run-%Y%m%d-%H%M%S", &tm);
  return buf;
}

// One live.jsonl line: a displayed frame.
nlohmann::json liveLine(const FrameComposite& done, int64_t index, double loopMs) {
  nlohmann::json line = {{"index", index}, {"status", done.facts.status},
                         {"composited", done.why.empty()}, {"time_us", done.facts.timeUs},
                         {"loop_ms", loopMs}};
  if (done.facts.status == "ok")
    line["psf"] = {{"r_px", done.facts.blur.rPx}, {"l_px", done.facts.blur.lPx},
                   {"theta_rad", done.facts.blur.thetaRad}};
  if (!done.why.empty()) line["message"] = done.why;
  if (!done.note.empty() && done.why.empty()) line["note"] = done.note;
  return line;
}

void writeLiveLine(std::ofstream& log, const nlohmann::json& line) {
  log << line.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) << "\n" << std::flush;
}

// The picture in the window, or (headless) as OUT/live/NNNNNN.png.
Status present(render::LiveWindow* window, const fs::path& out, int64_t number, const cv::Mat& picture) {
  if (window) return window->show(picture);
  char file[32];
  std::snprintf(file, sizeof file, "%06lld.png", static_cast<long long>(number));
  return writePngBgr(out / "live" / file, picture, {1, 0.0, Durability::kNoSync});
}

// A rig's tiles side by side, each scaled to the tallest one's height.
cv::Mat sideBySide(const std::vector<cv::Mat>& tiles) {
  int h = 0;
  for (const auto& t : tiles) h = std::max(h, t.rows);
  std::vector<cv::Mat> row;
  for (const auto& t : tiles) {
    if (t.rows == h) {
      row.push_back(t);
      continue;
    }
    cv::Mat scaled;
    cv::resize(t, scaled, cv::Size(std::max(1, t.cols * h / std::max(1, t.rows)), h), 0, 0, cv::INTER_AREA);
    row.push_back(scaled);
  }
  cv::Mat out;
  cv::hconcat(row, out);
  return out;
}

// The camera's name along the tile's foot.
void labelTile(cv::Mat& tile, const std::string& label) {
  const double scale = std::clamp(tile.cols / 1400.0, 0.4, 1.2);
  const cv::Point at(10, tile.rows - 12);
  cv::putText(tile, label, at + cv::Point(1, 1), cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(0, 0, 0), 2, cv::LINE_AA);
  cv::putText(tile, label, at, cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(240, 240, 240), 1, cv::LINE_AA);
}

class RunVerb : public Verb {
 public:
  std::string name() const override { return "run"; }
  std::string summary() const override { return "Live: capture, estimate and composite at once (window or headless)"; }
  int order() const override { return 35; }
  void configure(CLI::App& cmd) override {
    cmd.description(
        "Captures from the rig (--rig) or from the simulated rig (--sim: hw_sim's camera served over GigE\n"
        "Vision on loopback, fired by the simulated trigger) into OUT/session, exactly as `blurmatch capture`,\n"
        "and shows the newest recorded frame live with the virtual object drawn at the estimated pose and\n"
        "blur, the PSF's shape (magnified, at the marker's centre) and the fit's status. Frames the live view\n"
        "cannot keep up with are skipped for display, never lost from the session.\n"
        "  window     (default) a GLFW window; Esc, q or closing it stops the capture\n"
        "  --headless no window: each displayed frame is written to OUT/live/NNNNNN.png\n"
        "Either way OUT/live.jsonl has a line per displayed frame (index, status, PSF, timings).\n"
        "Without intrinsics in the rig file the live view shows the PSF only (no pose, no object).\n"
        "A rig of several cameras (`cameras:` in the rig file) is captured as `blurmatch capture` does\n"
        "(OUT/session/rig.json and a session per camera) and shown side by side, trigger by trigger:\n"
        "each picture is one trigger as every camera saw it (live.jsonl has a line per camera).\n"
        "Runs until --frames/--duration, Ctrl-C, or the window is closed.\n"
        "Example: blurmatch run --sim default --frames 60 --headless --out live-demo");
    auto* rig = cmd.add_option("--rig", rig_, "Rig YAML (`blurmatch config show rig`)")->check(CLI::ExistingFile);
    auto* sim = cmd.add_option("--sim", sim_, "Scene YAML for the simulated rig, or `default` (the embedded scene)");
    rig->excludes(sim);
    auto* frames = cmd.add_option("--frames", frames_, "Stop after N frame lines")->check(CLI::PositiveNumber);
    auto* duration = cmd.add_option("--duration", durationS_, "Stop after S seconds")->check(CLI::PositiveNumber);
    frames->excludes(duration);
    cmd.add_option("--out", out_, "Folder for session/, live/ and live.jsonl (default run-DATE-TIME)");
    cmd.add_flag("--headless", headless_, "No window: write the displayed frames to OUT/live/");
    cmd.add_option("--object", object_, "cube, twin (default), twin:DX,DY, cube:DX,DY or FILE.obj")
        ->capture_default_str();
    cmd.add_option("--psf", family_, "PSF family: exact (default) or paper")->check(CLI::IsMember({"exact", "paper"}));
    cmd.add_option("--blur", blur_, "estimated (default) or none")->check(CLI::IsMember({"estimated", "none"}));
    rateSet_ = cmd.add_option("--rate", rateHz_, "--sim only: trigger rate of the simulated rig, Hz")
        ->capture_default_str()
        ->check(CLI::Range(0.1, 1000.0));
    cmd.add_option("--address", address_, "--sim only: loopback address to serve the simulated camera on "
                                          "(default 127.0.0.2, else 127.0.0.1)");
    cmd.add_option("--model", modelPath_, "Camera model of this camera (`diagnose --save-model`, or `diagnose --json` "
                                          "output): estimate and draw through its lens, response, vignetting and blur "
                                          "(docs/camera-model.md)")
        ->check(CLI::ExistingFile);
    cmd.add_flag("--foreign-model", foreignModel_, "Use a --model of another bit depth or pixel format than the "
                                                   "camera's (never of another size)");
    cmd.add_flag("--cpu", cpu_, "Composite on the CPU path even where OpenGL is available");
    cmd.add_flag("--overwrite", overwrite_, "Replace an existing OUT/session (only its own files; docs/outputs.md)");
    cmd.add_flag("--force", force_, "--sim: serve a scene whose frames are beyond the rendering cost bound (60 s of CPU a frame)");
  }

  int run() override {
    if (Status s = checkArguments(); !s) return reportError(name(), s);
    if (out_.empty()) out_ = defaultOut();
    for (const std::string& in : {rig_, modelPath_, sim_ == "default" ? std::string() : sim_}) output_guard::addInput(in);
    if (Status s = claimOutputFolder(out_, "--out"); !s) return reportError(name(), s);
    const fs::path out(out_);

    std::optional<hwsim::Scene> scene;
    if (Status s = loadSimScene(scene); !s) return reportError(name(), s);
    std::optional<RigConfig> rigConfig;
    if (!rig_.empty()) {
      auto r = loadRigForCapture(rig_);
      if (!r) return reportError(name(), r.status());
      rigConfig = std::move(*r);
    }
    const size_t rigCameras = rigConfig ? rigConfig->cameras.size() : 0;
    if (rigCameras > 0 && !modelPath_.empty())
      return reportError(name(), invalidArgument("--model is one camera's model, and " + rig_ + " lists " +
                                                 std::to_string(rigCameras) + " cameras (cameras:): run without it"));

    // The window first: without a display, say so before anything is recorded.
    auto window = openWindow(scene ? &*scene : nullptr, rigCameras);
    if (!window) return reportError(name(), window.status());
    if (rigCameras > 0) return runRig(*rigConfig, out, std::move(*window));

    std::optional<SimRig> simRig;  // serves the simulated camera until the capture ends
    std::string rigFile = rig_;
    if (scene) {
      auto started = address_.empty() ? startSimRig(*scene, out / "rig", rateHz_, "RUN", std::cout)
                                      : startSimRig(*scene, out / "rig", rateHz_, "RUN", std::cout, {address_});
      if (!started) return reportError(name(), started.status());
      simRig = std::move(*started);
      rigFile = simRig->rigFile.string();
    }

    CaptureRequestArgs args;
    args.refuseColour = true;  // the live view estimates the frame: mono only in this build
    args.rigPath = rigFile;
    if (rigConfig) args.preloadedRig = std::move(rigConfig);
    args.outDir = (out / "session").string();
    args.frames = frames_;
    args.durationS = durationS_;
    args.overwrite = overwrite_;
    auto job = prepareCapture(args);
    if (!job) return reportError(name(), job.status());

    std::unique_ptr<render::GlCompositor> gl;
    auto setup = liveCompositor(*job, args.outDir, gl);
    if (!setup) return reportError(name(), setup.status());
    std::ofstream liveLog;
    if (Status s = openLiveOutputs(out, liveLog); !s) return reportError(name(), s);
    return captureAndShow(*job, *setup, gl.get(), std::move(*window), out, liveLog, args.outDir);
  }

 private:
  // What the arguments alone can refuse; a bad --model file is an error before
  // anything is recorded.
  Status checkArguments() const {
    if (rig_.empty() && sim_.empty()) return invalidArgument("give --rig RIG.yaml or --sim SCENE");
    if (!rig_.empty() && (!address_.empty() || rateSet_->count() > 0))
      return invalidArgument("--address and --rate are for --sim; the rig file sets them");
    if (!modelPath_.empty())
      if (auto model = session::readModelArgument(modelPath_, session::SessionInfo{}); !model) return model.status();
    return Status::ok();
  }

  // --sim: the scene (within the rendering cost bound, unless --force).
  Status loadSimScene(std::optional<hwsim::Scene>& scene) const {
    if (sim_.empty()) return Status::ok();
    auto s = loadSceneOrDefault(sim_ == "default" ? "" : sim_);
    if (!s) return s.status();
    if (Status c = hwsim::checkFrameCosts(*s, force_); !c.isOk()) return c;
    scene = std::move(*s);
    return Status::ok();
  }

  // The live window (none with --headless), of the scene's size, or the rig's
  // cameras side by side (each at most 640 wide).
  Expected<std::unique_ptr<render::LiveWindow>> openWindow(const hwsim::Scene* scene, size_t rigCameras) const {
    int viewW = 1024, viewH = 768;
    if (scene) viewW = scene->camera.width, viewH = scene->camera.height;
    if (rigCameras > 0) {
      viewW = static_cast<int>(std::min<size_t>(rigCameras * 640, 1920));
      viewH = 480;
    }
    if (headless_) return std::unique_ptr<render::LiveWindow>();
    auto w = render::LiveWindow::open("blurmatch run", viewW, viewH);
    if (!w)
      return w.status().withContext("no live window (use --headless --out DIR on a machine without a display)");
    return std::move(*w);
  }

  // The live view's compositor of the session being recorded: GL where there
  // is a pose to draw at (and not --cpu), the camera model applied.
  Expected<FrameCompositor> liveCompositor(CaptureJob& job, const std::string& sessionDir,
                                           std::unique_ptr<render::GlCompositor>& gl) const {
    const render::PsfKind kind = family_ == "paper" ? render::PsfKind::kPaper : render::PsfKind::kExact;
    BM_ASSIGN_OR_RETURN(FrameCompositor setup, makeLiveCompositor(job.writer->info(), sessionDir, object_, kind));
    if (!setup.hasPose)
      std::cerr << "blurmatch run: the rig has no calibration or marker size: the live view shows the PSF only\n";
    if (!cpu_ && setup.hasPose) {
      auto g = render::GlCompositor::create();
      if (g)
        gl = std::move(*g);
      else
        std::cerr << "blurmatch run: no OpenGL (" << g.status().message() << "): compositing on the CPU path\n";
    }
    setup.gl = gl.get();
    setup.options.blur = blur_ == "estimated";
    setup.options.matchNoise = true;
    if (!modelPath_.empty()) {
      BM_ASSIGN_OR_RETURN(auto model, loadCameraModel(modelPath_, job.writer->info(), name(), foreignModel_, std::cerr));
      BM_ASSIGN_OR_RETURN(auto used, useCameraModel(std::move(model), modelPath_, job.writer->info(), true, true, setup));
      if (!used.empty()) std::cout << "live: matching the model's " << used << "\n";
    }
    return setup;
  }

  // OUT/live/ (--headless) and OUT/live.jsonl.
  Status openLiveOutputs(const fs::path& out, std::ofstream& liveLog) const {
    std::error_code ec;
    if (headless_) fs::create_directories(out / "live", ec);
    if (ec) return ioError((out / "live").string() + ": cannot create: " + ec.message());
    BM_RETURN_IF_ERROR(checkWritable(out / "live.jsonl"));
    liveLog.open(out / "live.jsonl", std::ios::trunc);
    if (!liveLog) return ioError((out / "live.jsonl").string() + ": cannot write");
    return Status::ok();
  }

  // The capture on its own thread while the newest recorded frame is shown;
  // the capture's exit code.
  int captureAndShow(CaptureJob& job, FrameCompositor& setup, const render::GlCompositor* gl,
                     std::unique_ptr<render::LiveWindow> window, const fs::path& out, std::ofstream& liveLog,
                     const std::string& sessionDir) {
    FrameMailbox mailbox;
    std::atomic<bool> windowClosed{false}, captureDone{false};
    job.options.onFrameWritten = [&mailbox](const session::FrameRecord& r, const cv::Mat& image) {
      mailbox.put(r.index, image);
    };
    job.options.stopRequested = [&] { return stopRequested() || windowClosed.load(); };
    job.options.onWarning = [this](const std::string& w) { std::cerr << "blurmatch " << name() << ": warning: " << w << "\n"; };
    installStopSignals();

    std::cout << "live: " << (window ? "window (Esc or q stops)" : "headless, frames in " + (out / "live").string())
              << "; session in " << sessionDir << "\n"
              << std::flush;
    int captureRc = kExitOk;
    std::thread capture([&] {
      captureRc = runCaptureJob(name(), job, std::cout);
      captureDone = true;
    });

    LiveCounters counters;
    int64_t composited = 0;
    while (true) {
      if (window && window->closeRequested()) windowClosed = true;
      const bool finished = captureDone.load();  // read before take: no frame comes after it
      auto item = mailbox.take(std::chrono::milliseconds(20));
      if (!item) {
        if (finished) break;
        continue;
      }
      const Status liveError = showFrame(setup, window.get(), out, *item, mailbox, liveLog, counters, composited);
      if (!liveError.isOk()) {
        std::cerr << "blurmatch run: live view stopped: " << liveError.message() << " (the capture goes on)\n";
        window.reset();
        // Keep taking frames so the counts stay right, without drawing.
        while (!captureDone.load()) (void)mailbox.take(std::chrono::milliseconds(50));
        break;
      }
    }
    capture.join();
    counters.skipped = mailbox.skipped();
    std::cout << "live: shown " << counters.shown << " of " << mailbox.offered() << " recorded frames ("
              << counters.skipped << " skipped for display, all in the session), " << composited
              << " with the object" << (gl ? " (GL on " + gl->info().renderer + ")" : setup.hasPose ? " (CPU)" : "")
              << "; " << (out / "live.jsonl").string() << "\n";
    return captureRc;
  }

  // One recorded frame estimated, composited, drawn and logged. The live
  // view's failure (an allocation, the GL driver) is its own: it stops, and
  // the capture goes on, as when the window cannot be drawn.
  Status showFrame(FrameCompositor& setup, render::LiveWindow* window, const fs::path& out,
                   const FrameMailbox::Item& item,
                   const FrameMailbox& mailbox, std::ofstream& liveLog, LiveCounters& counters,
                   int64_t& composited) const {
    Status liveError;
    try {
      failpoint("run.live_frame");
      const auto t0 = std::chrono::steady_clock::now();
      FrameComposite done = compositeOneFrame(setup, item.image, item.index, nullptr);
      if (done.why.empty()) ++composited;
      ++counters.shown;
      counters.skipped = mailbox.skipped();
      counters.captured = mailbox.offered();
      cv::Mat picture = drawLiveOverlay(done, setup.fullScale, item.index, family_, counters);
      liveError = present(window, out, item.index, picture);
      counters.loopMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      writeLiveLine(liveLog, liveLine(done, item.index, counters.loopMs));
    } catch (...) {
      liveError = statusFromCurrentException("frame " + std::to_string(item.index));
    }
    return liveError;
  }

  // `run --rig` on a rig of several cameras: runRigCapture records them (as
  // `capture` does) while the live loop shows them side by side by trigger.
  int runRig(const RigConfig& rig, const fs::path& out, std::unique_ptr<render::LiveWindow> window) {
    const size_t n = rig.cameras.size();
    CaptureRequestArgs args;
    args.refuseColour = true;  // the live view estimates the frame: mono only in this build
    args.rigPath = rig_;
    args.outDir = (out / "session").string();
    args.frames = frames_;
    args.durationS = durationS_;
    args.overwrite = overwrite_;

    std::unique_ptr<render::GlCompositor> gl;
    if (!cpu_) {
      auto g = render::GlCompositor::create();
      if (g)
        gl = std::move(*g);
      else
        std::cerr << "blurmatch run: no OpenGL (" << g.status().message() << "): compositing on the CPU path\n";
    }
    std::error_code ec;
    const fs::path made = headless_ ? out / "live" : out;
    fs::create_directories(made, ec);
    if (ec) return reportError(name(), ioError(made.string() + ": cannot create: " + ec.message()));
    if (Status s = checkWritable(out / "live.jsonl"); !s) return reportError(name(), s);
    std::ofstream liveLog(out / "live.jsonl", std::ios::trunc);
    if (!liveLog) return reportError(name(), ioError((out / "live.jsonl").string() + ": cannot write"));

    const render::PsfKind kind = family_ == "paper" ? render::PsfKind::kPaper : render::PsfKind::kExact;
    RigMailbox mailbox(n);
    // Written by the capture thread before its camera's first frame, read by
    // the live loop after it (the mailbox's lock orders the two).
    std::vector<std::optional<FrameCompositor>> setups(n);
    std::vector<std::string> names(n);
    std::atomic<bool> windowClosed{false}, captureDone{false};
    RigCaptureHooks hooks;
    hooks.stopRequested = [&] { return stopRequested() || windowClosed.load(); };
    hooks.onWarning = [this](const std::string& w) { std::cerr << "blurmatch " << name() << ": warning: " << w << "\n"; };
    hooks.onPrepared = [&](size_t i, const session::RigCamera& cam, CaptureJob& job) -> Status {
      BM_ASSIGN_OR_RETURN(FrameCompositor setup,
                          makeLiveCompositor(job.writer->info(), job.writer->dir().string(), object_, kind));
      if (!setup.hasPose)
        std::cerr << "blurmatch run: camera " << cam.name
                  << " has no calibration or marker size: its view shows the PSF only\n";
      setup.gl = setup.hasPose ? gl.get() : nullptr;
      setup.options.blur = blur_ == "estimated";
      setup.options.matchNoise = true;
      setups[i] = std::move(setup);
      names[i] = cam.name;
      job.options.onFrameWritten = [&mailbox, i](const session::FrameRecord& r, const cv::Mat& image) {
        mailbox.put(i, r.triggerIndex.value_or(r.index), r.index, image);
      };
      return Status::ok();
    };
    installStopSignals();
    std::cout << "live: " << n << " cameras side by side, "
              << (window ? "window (Esc or q stops)" : "headless, frames in " + (out / "live").string())
              << "; sessions in " << args.outDir << "\n"
              << std::flush;
    int captureRc = kExitOk;
    std::thread capture([&] {
      captureRc = runRigCapture(name(), args, rig, hooks, std::cout);
      mailbox.close();
      captureDone = true;
    });

    LiveCounters counters;
    int64_t composited = 0;
    std::vector<cv::Size> lastSize(n, cv::Size(640, 480));
    Status liveError;
    while (true) {
      if (window && window->closeRequested()) windowClosed = true;
      const bool finished = captureDone.load();  // read before take: no frame comes after it
      auto set = mailbox.take(std::chrono::milliseconds(20), std::chrono::milliseconds(1000));
      if (!set) {
        if (finished) break;
        continue;
      }
      try {  // as above: a failure of the live view stops it, not the capture
        failpoint("run.live_frame");
        const auto t0 = std::chrono::steady_clock::now();
        counters.skipped = mailbox.skipped();
        counters.captured = mailbox.offered();
        std::vector<cv::Mat> tiles;
        std::vector<nlohmann::json> lines;
        for (size_t c = 0; c < n; ++c) {
          const auto& item = set->frames[c];
          if (!item || !setups[c]) {
            cv::Mat blank(lastSize[c], CV_8UC3, cv::Scalar(20, 20, 20));
            labelTile(blank, "camera " + names[c] + ": no frame for trigger " + std::to_string(set->key));
            tiles.push_back(blank);
            lines.push_back({{"trigger", set->key}, {"camera", names[c]}, {"index", nullptr},
                             {"message", "no frame for this trigger (yet): frames.jsonl has its status"}});
            continue;
          }
          FrameComposite done = compositeOneFrame(*setups[c], item->image, item->index, nullptr);
          if (done.why.empty()) ++composited;
          cv::Mat tile = drawLiveOverlay(done, setups[c]->fullScale, item->index, family_, counters);
          labelTile(tile, "camera " + names[c] + "  trigger " + std::to_string(set->key));
          lastSize[c] = tile.size();
          tiles.push_back(tile);
          nlohmann::json line = liveLine(done, item->index, 0);
          line["trigger"] = set->key;
          line["camera"] = names[c];
          lines.push_back(std::move(line));
        }
        ++counters.shown;
        const cv::Mat picture = sideBySide(tiles);
        liveError = present(window.get(), out, set->key, picture);
        counters.loopMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
        for (auto& line : lines) {
          if (line.contains("loop_ms")) line["loop_ms"] = counters.loopMs;
          writeLiveLine(liveLog, line);
        }
      } catch (...) {
        liveError = statusFromCurrentException("trigger " + std::to_string(set->key));
      }
      if (!liveError.isOk()) {
        std::cerr << "blurmatch run: live view stopped: " << liveError.message() << " (the capture goes on)\n";
        window.reset();
        while (!captureDone.load()) (void)mailbox.take(std::chrono::milliseconds(50), std::chrono::milliseconds(0));
        break;
      }
    }
    capture.join();
    std::cout << "live: shown " << counters.shown << " triggers side by side of " << mailbox.offered()
              << " recorded frames (" << mailbox.skipped() << " skipped for display, all in the sessions), "
              << composited << " frames with the object" << (gl ? " (GL on " + gl->info().renderer + ")" : " (CPU)")
              << "; " << (out / "live.jsonl").string() << "\n";
    return captureRc;
  }

  std::string rig_, sim_, out_, address_, modelPath_;
  bool foreignModel_ = false;
  int64_t frames_ = 0;
  double durationS_ = 0;
  bool headless_ = false, cpu_ = false, overwrite_ = false, force_ = false;
  std::string object_ = "twin";
  std::string family_ = "exact";
  std::string blur_ = "estimated";
  double rateHz_ = 10;
  CLI::Option* rateSet_ = nullptr;
};

BLURMATCH_REGISTER_VERB(RunVerb)

}  // namespace
}  // namespace blurmatch::app

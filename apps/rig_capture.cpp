#include "apps/rig_capture.h"

#include <atomic>
#include <filesystem>
#include <iostream>
#include <mutex>
#include <sstream>
#include <system_error>
#include <thread>
#include <vector>

#include "acquisition/trigger_fanout.h"
#include "apps/verb.h"
#include "config/output_guard.h"
#include "session/rig_index.h"

namespace blurmatch::app {

namespace fs = std::filesystem;

namespace {

// With --overwrite, each camera's session writer replaces only its own session's
// files and rig.json is replaced atomically; nothing else in the folder is
// removed (a file the rig never wrote may be someone's data).
Status prepareRigFolder(const fs::path& dir, bool overwrite) {
  BM_RETURN_IF_ERROR(output_guard::checkWrite(dir / session::kRigIndexFile));
  std::error_code ec;
  if (fs::exists(dir, ec)) {
    const bool empty = fs::is_directory(dir, ec) && fs::is_empty(dir, ec);
    if (!empty && !overwrite) return invalidArgument(dir.string() + ": exists (give --overwrite to replace it)");
    if (!empty && !session::isRigIndex(dir))
      return invalidArgument(dir.string() + ": exists and is not a rig folder (no rig.json): not replaced");
  }
  fs::create_directories(dir, ec);
  if (ec) return ioError(dir.string() + ": cannot create: " + ec.message());
  return Status::ok();
}

// After every camera's capture: the summaries, the frames tied by trigger in
// rig.json, and the worst camera's exit status.
int finishRig(std::string_view verb, const fs::path& rigDir, session::RigIndex& index,
              const std::vector<std::ostringstream>& summaries, const std::vector<int>& codes, bool triggered,
              std::ostream& out) {
  const size_t n = summaries.size();
  // The worst camera's: a failure (1), bad input (2), losses (3), then success.
  int worst = 0;
  auto rank = [](int code) { return code == 1 ? 3 : code == kExitUsage ? 2 : code == kExitLosses ? 1 : 0; };
  for (size_t i = 0; i < n; ++i) {
    out << summaries[i].str();
    if (rank(codes[i]) > rank(worst)) worst = codes[i];
  }

  auto tied = session::tieFramesByTrigger(rigDir, index.cameras);
  if (!tied) return reportError(verb, tied.status().withContext("tying the cameras' frames"));
  index.triggers = std::move(*tied);
  if (worst == 1 || worst == kExitUsage) index.incomplete = "a camera's capture failed (its session says why)";
  else index.incomplete.reset();
  if (Status s = session::writeRigIndex(rigDir, index); !s) return reportError(verb, s);
  auto check = session::checkRigIndex(rigDir, index);
  if (!check) return reportError(verb, check.status());
  out << (rigDir / session::kRigIndexFile).string() << ": " << n << " cameras, " << check->triggers << " triggers, "
      << check->matchedInAll << " answered by an ok frame in every camera";
  if (check->spreadFrames > 0)
    out << "; start of exposure across cameras: median spread " << check->spreadMedianUs << " us, max "
        << check->spreadMaxUs << " us";
  out << "\n";
  for (const auto& p : check->problems) out << "  " << p << "\n";
  if (worst == 0 && (!triggered || check->matchedInAll < check->triggers)) {
    if (triggered) {
      out << "completed with losses: " << check->triggers - check->matchedInAll << " of " << check->triggers
          << " triggers not answered in every camera; exit status " << kExitLosses << "\n";
      worst = kExitLosses;
    }
  }
  return worst;
}

}  // namespace

int forEachRigCamera(std::string_view verb, const std::string& path,
                     const std::function<int(const session::RigCamera&, const std::string& sessionDir)>& run) {
  const fs::path rigDir = session::rigFolder(path);
  auto index = session::readRigIndex(rigDir);
  if (!index) return reportError(verb, index.status());
  int worst = kExitOk;
  for (const auto& c : index->cameras) {
    std::cout << "camera " << forTerminal(c.name) << ":" << std::endl;
    const int rc = run(c, (rigDir / c.session).string());
    if (rc != kExitOk && worst == kExitOk) worst = rc;
  }
  return worst;
}

int runRigCapture(std::string_view verb, const CaptureRequestArgs& args, const RigConfig& rig,
                  const RigCaptureHooks& hooks, std::ostream& out) {
  const fs::path rigDir = args.outDir;
  if (Status s = prepareRigFolder(rigDir, args.overwrite); !s) return reportError(verb, s);
  const size_t n = rig.cameras.size();
  session::RigIndex index;
  index.incomplete = "the capture is running (or was killed)";
  std::vector<CaptureJob> jobs;
  auto abandonAll = [&](const std::string& why) {
    for (auto& j : jobs)
      if (j.writer) (void)j.writer->abandon(why);
  };
  for (size_t i = 0; i < n; ++i) {
    CaptureRequestArgs one = args;
    one.preloadedRig = rig;
    one.cameraIndex = static_cast<int>(i);
    one.makeTrigger = false;
    one.deviceId.clear();
    session::RigCamera cam;
    cam.deviceId = rig.cameras[i].deviceId;
    cam.name = session::rigCameraFolderName(cam.deviceId);
    // Two device IDs that make the same folder name ("a/b", "a_b") get their own folders.
    for (int k = 2; std::any_of(index.cameras.begin(), index.cameras.end(), [&](const auto& c) { return c.name == cam.name; }); ++k)
      cam.name = session::rigCameraFolderName(cam.deviceId).substr(0, 60) + "-" + std::to_string(k);
    cam.session = cam.name;
    one.outDir = (rigDir / cam.session).string();
    auto job = prepareCapture(one);
    if (!job) {
      abandonAll("camera " + cam.deviceId + " of the rig could not be opened");
      return reportError(verb, job.status().withContext("rig camera " + std::to_string(i) + " (" + cam.deviceId + ")"));
    }
    if (hooks.onPrepared) {
      if (Status s = hooks.onPrepared(i, cam, *job); !s) {
        jobs.push_back(std::move(*job));
        abandonAll("the live view of camera " + cam.deviceId + " could not be set up");
        return reportError(verb, s.withContext("rig camera " + std::to_string(i) + " (" + cam.deviceId + ")"));
      }
    }
    jobs.push_back(std::move(*job));
    index.cameras.push_back(cam);
  }
  // One trigger for all: the edges go to every camera.
  const bool triggered = rig.trigger.backend != TriggerBackend::kNone && jobs.front().options.triggerRateHz > 0;
  if (triggered) {
    acquisition::TriggerOptions t;
    t.backend = std::string(triggerBackendName(rig.trigger.backend));
    t.chip = rig.trigger.chip;
    t.line = rig.trigger.line;
    t.strobeLine = rig.trigger.strobeLine;
    // The strobe line is one camera's (rig.trigger.strobe_camera, checked by the rig's validation).
    int strobeView = -1;
    for (size_t i = 0; i < n; ++i) {
      const std::string address = jobs[i].camera->identity().address;
      if (i == 0) t.simAddress = address.empty() ? "127.0.0.2" : address;
      else if (!address.empty()) t.simMoreAddresses.push_back(address);
      if (t.strobeLine && rig.cameras[i].deviceId == rig.trigger.strobeCamera) {
        strobeView = static_cast<int>(i);
        t.simStrobeFrom = address;
      }
    }
    if (t.strobeLine && strobeView < 0) {
      abandonAll("no camera of the rig is wired to the strobe line");
      return reportError(verb, invalidArgument("rig.trigger.strobe_camera: \"" + rig.trigger.strobeCamera +
                                               "\" is not a camera of the rig"));
    }
    auto trigger = acquisition::createTrigger(t);
    if (!trigger) {
      abandonAll("the rig's trigger could not be made");
      return reportError(verb, trigger.status());
    }
    auto views = acquisition::shareTrigger(std::move(*trigger), static_cast<int>(n), strobeView);
    for (size_t i = 0; i < n; ++i) jobs[i].trigger = std::move(views[i]);
    index.trigger = {{"backend", t.backend},
                     {"rate_hz", rig.trigger.rateHz},
                     {"pulse_width_us", rig.trigger.pulseWidthUs}};
    if (t.strobeLine) index.trigger["strobe_camera"] = rig.trigger.strobeCamera;
  } else {
    index.trigger = {{"backend", "none"}};
  }
  if (Status s = session::writeRigIndex(rigDir, index); !s) {
    abandonAll(s.message());
    return reportError(verb, s);
  }

  // Every camera's capture at once, each on its own thread; their summaries are
  // printed afterwards, camera by camera.
  std::vector<std::ostringstream> summaries(n);
  std::vector<int> codes(n, 0);
  std::vector<std::thread> threads;
  std::mutex progressMutex;
  std::vector<acquisition::CaptureProgress> progress(n);
  // Where the system refuses a camera's thread (its limit on threads), the
  // cameras already capturing are stopped as by a stop request, so that their
  // sessions end whole, and the rig is not captured.
  std::atomic<bool> threadRefused{false};
  for (size_t i = 0; i < n; ++i) {
    jobs[i].options.stopRequested = [&threadRefused, user = hooks.stopRequested] {
      return threadRefused.load() || (user && user());
    };
    if (hooks.onProgress)
      jobs[i].options.onProgress = [&, i](const acquisition::CaptureProgress& p) {
        std::lock_guard<std::mutex> lock(progressMutex);
        progress[i] = p;
        hooks.onProgress(progress);
      };
    const std::string name = index.cameras[i].name;
    if (hooks.onWarning) jobs[i].options.onWarning = [name, w = hooks.onWarning](const std::string& m) { w(name + ": " + m); };
    try {
      threads.emplace_back([&, i] { codes[i] = runCaptureJob(verb, jobs[i], summaries[i]); });
    } catch (const std::system_error& e) {
      threadRefused = true;
      for (auto& t : threads) t.join();
      if (hooks.onCapturesEnded) hooks.onCapturesEnded();
      const std::string why = "the system refused to create a thread for camera " + index.cameras[i].name +
                              " (" + e.what() + "): its limit on threads (ulimit -u, a container's pids.max) " +
                              "is reached; the cameras already started were stopped";
      for (size_t k = i; k < n; ++k)
        if (jobs[k].writer) (void)jobs[k].writer->abandon(why);
      for (size_t k = 0; k < i; ++k) out << summaries[k].str();
      index.incomplete = why;
      if (Status st = session::writeRigIndex(rigDir, index); !st) out << st.message() << "\n";
      return reportError(verb, ioError(why));
    }
  }
  for (auto& t : threads) t.join();
  if (hooks.onCapturesEnded) hooks.onCapturesEnded();
  return finishRig(verb, rigDir, index, summaries, codes, triggered, out);
}

}  // namespace blurmatch::app

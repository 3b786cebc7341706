#include "apps/capture_job.h"

#include <iostream>

#include "acquisition/calibration.h"
#include "apps/verb.h"

#include <nlohmann/json.hpp>

namespace blurmatch::app {
namespace {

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

Expected<std::unique_ptr<acquisition::CameraBackend>> openConfigured(
    const std::string& deviceId, const std::optional<acquisition::CameraRequest>& request) {
  BM_ASSIGN_OR_RETURN(auto cam, acquisition::openCamera("aravis", deviceId));
  if (request) {
    BM_ASSIGN_OR_RETURN(auto applied, cam->configure(*request));
    for (const auto& a : applied.adjustments) std::cerr << "camera adjusted: " << a << "\n";
  }
  return cam;
}

}  // namespace

Expected<RigConfig> loadRigForCapture(const std::string& path) {
  BM_ASSIGN_OR_RETURN(RigConfig loaded, loadRigConfig(path));
  ValidationResult v = validate(loaded);
  for (const auto& m : v.messages) std::cerr << m.toString() << "\n";
  for (const auto& m : v.warnings) std::cerr << "warning: " << m.toString() << "\n";
  if (!v.usable()) return v.toStatus();
  return loaded;
}

Expected<CaptureJob> prepareCapture(const CaptureRequestArgs& args) {
  CaptureJob job;
  if (args.preloadedRig) {
    job.rig = args.preloadedRig;
  } else if (!args.rigPath.empty()) {
    BM_ASSIGN_OR_RETURN(job.rig, loadRigForCapture(args.rigPath));
  }
  const auto& rig = job.rig;
  if (rig && args.cameraIndex >= static_cast<int>(rig->cameras.size()))
    return internalError("camera " + std::to_string(args.cameraIndex) + " of a rig of " +
                         std::to_string(rig->cameras.size()));
  const CameraConfig* cameraConfig =
      !rig ? nullptr : args.cameraIndex >= 0 ? &rig->cameras[static_cast<size_t>(args.cameraIndex)] : &rig->camera;
  std::string deviceId = !args.deviceId.empty() ? args.deviceId : rig ? cameraConfig->deviceId : "";
  std::optional<acquisition::CameraRequest> request;
  if (rig) {
    request = requestFrom(*cameraConfig);
  } else {
    // Free run with the camera's own image settings, but never its trigger state:
    // a camera left in TriggerMode On by an earlier capture would wait forever.
    request = acquisition::CameraRequest{};
    request->trigger = acquisition::CameraRequest::Trigger{};  // enabled = false: TriggerMode Off
  }

  BM_ASSIGN_OR_RETURN(job.camera, openConfigured(deviceId, request));
  deviceId = job.camera->identity().deviceId;  // reopen the same camera
  BM_ASSIGN_OR_RETURN(auto settings, job.camera->settings());
  if (settings.bitDepth == 0)
    return unsupported("camera pixel format " + settings.pixelFormat +
                       " is not one blurmatch records (Mono8 to Mono16, BayerRG/GR/GB/BG 8, 10, 12 or 16, RGB8); "
                       "set camera.pixel_format");

  if (args.refuseColour) {
    const auto format = pixelFormatFromName(settings.pixelFormat);
    if (format && pixelFormatIsColour(*format))
      return unsupported("camera " + deviceId + " runs " + settings.pixelFormat + ": " + session::kColourRefusal +
                         " (record it with `blurmatch capture`)");
  }

  session::SessionInfo info;
  info.source = "aravis:" + deviceId;
  info.camera.width = settings.width;
  info.camera.height = settings.height;
  info.camera.pixelFormat = settings.pixelFormat;
  info.camera.bitDepth = settings.bitDepth;
  // The white balance the camera applied (R and B relative to G), where it says.
  if (settings.whiteBalance) info.camera.extra["white_balance"] = *settings.whiteBalance;
  if (rig && !cameraConfig->calibration.empty()) {
    BM_ASSIGN_OR_RETURN(info.camera.intrinsics,
                        acquisition::loadIntrinsics(cameraConfig->calibration, settings.width, settings.height));
  }
  if (rig) {
    session::MarkerInfo marker;
    marker.sizeM = rig->marker.sizeM;
    marker.id = rig->marker.id;
    info.marker = marker;
  }
  const auto& id = job.camera->identity();
  info.extra["acquisition"] = {{"device_id", id.deviceId}, {"vendor", id.vendor}, {"model", id.model},
                               {"serial", id.serial}, {"address", id.address}, {"triggered", settings.triggered},
                               {"trigger_source", settings.triggerSource}};
  if (settings.exposureUs) info.extra["acquisition"]["exposure_us"] = *settings.exposureUs;
  // What the camera runs with, read back after configuring it: what a later
  // reader can trust, whatever the rig file asked for.
  nlohmann::json readBack = {{"pixel_format", settings.pixelFormat},
                             {"bit_depth", settings.bitDepth},
                             {"width", settings.width},
                             {"height", settings.height},
                             {"offset_x", settings.offsetX},
                             {"offset_y", settings.offsetY},
                             {"trigger_mode", settings.triggered ? "On" : "Off"},
                             {"trigger_source", settings.triggerSource},
                             {"trigger_activation", settings.triggerActivation},
                             {"acquisition_mode", "Continuous"},
                             {"chunk_exposure", settings.chunkExposure},
                             {"chunks", settings.chunks}};
  readBack["exposure_us"] = settings.exposureUs ? nlohmann::json(*settings.exposureUs) : nlohmann::json();
  readBack["gain_db"] = settings.gainDb ? nlohmann::json(*settings.gainDb) : nlohmann::json();
  readBack["frame_rate_hz"] = settings.frameRateHz ? nlohmann::json(*settings.frameRateHz) : nlohmann::json();
  // Colour: the balance ratios and BalanceWhiteAuto; null where the camera has no such feature.
  readBack["white_balance"] = settings.whiteBalance ? nlohmann::json(*settings.whiteBalance) : nlohmann::json();
  readBack["balance_white_auto"] =
      settings.balanceWhiteAuto.empty() ? nlohmann::json() : nlohmann::json(settings.balanceWhiteAuto);
  // PTP where the camera has it; null where it has no such feature.
  readBack["ptp"] = settings.ptpEnabled ? nlohmann::json{{"enabled", *settings.ptpEnabled}, {"status", settings.ptpStatus}}
                                        : nlohmann::json();
  info.extra["acquisition"]["read_back"] = readBack;
  job.options.cameraFrameRateHz = settings.frameRateHz.value_or(0.0);

  if (rig && settings.triggered && rig->trigger.backend != TriggerBackend::kNone) {
    acquisition::TriggerOptions t;
    t.backend = std::string(triggerBackendName(rig->trigger.backend));
    t.chip = rig->trigger.chip;
    t.line = rig->trigger.line;
    t.strobeLine = rig->trigger.strobeLine;
    t.simAddress = id.address.empty() ? "127.0.0.2" : id.address;
    if (args.makeTrigger) {
      BM_ASSIGN_OR_RETURN(job.trigger, acquisition::createTrigger(t));
    }
    job.options.triggerRateHz = rig->trigger.rateHz;
    job.options.triggerWidthUs = rig->trigger.pulseWidthUs;
    info.extra["acquisition"]["trigger"] = {{"backend", t.backend}, {"rate_hz", job.options.triggerRateHz},
                                            {"pulse_width_us", job.options.triggerWidthUs}};
  }

  session::WriteOptions w;
  w.overwrite = args.overwrite;
  if (rig) w.pngCompression = rig->output.pngCompression;
  BM_ASSIGN_OR_RETURN(job.writer, session::SessionWriter::create(args.outDir, info, w));

  job.options.maxFrames = args.frames;
  job.options.durationS = args.durationS;
  if (args.reconnect) job.options.reopen = [deviceId, request] { return openConfigured(deviceId, request); };
  return job;
}

int runCaptureJob(std::string_view verb, CaptureJob& job, std::ostream& out) {
  // On the capture's own thread in `run`: nothing may escape it (std::terminate).
  auto report = statusFromExceptions("capture into " + job.writer->dir().string(), [&] {
    return acquisition::runCapture(job.camera, job.trigger.get(), *job.writer, job.options);
  });
  if (!report) {
    (void)job.writer->abandon("the capture failed: " + report.status().message());
    return reportError(verb, report.status());
  }
  session::SessionInfo info = job.writer->info();
  info.extra["stream_stats"] = report->toJson();
  Status s = job.writer->updateInfo(info);
  // A capture stopped by a camera or disk error keeps the frames it has, and says
  // in session.json that it did not finish.
  const Status& stopped = !report->writeError.isOk() ? report->writeError : report->cameraError;
  Status c = stopped.isOk() ? job.writer->close() : job.writer->abandon("the capture stopped: " + stopped.message());
  out << job.writer->dir().string() << ": " << report->lines << " frames (" << report->ok << " ok, "
      << report->incomplete << " incomplete, " << report->missing << " missing, " << report->dropped << " dropped";
  if (report->otherStatus > 0) out << ", " << report->otherStatus << " with another status (timeout, ...: frames.jsonl)";
  out << ") in " << report->elapsedS << " s";
  if (job.trigger) out << "; " << report->triggersFired << " triggers, " << report->triggersMatched << " matched";
  out << "\n";
  if (report->stream.resentPackets > 0 || report->stream.missingPackets > 0)
    out << "packets: " << report->stream.resentPackets << " resent on request, " << report->stream.missingPackets
        << " missing after resends\n";
  if (report->chunks.laggingByOne > 0)
    out << "warning: the camera's chunk data lags its frame by one in " << report->chunks.laggingByOne << " of "
        << report->chunks.frames
        << " frames (ChunkTimestamp is the frame before's: a firmware fault); their exposure_us is the read-back "
           "ExposureTime, not the chunk's (frames.jsonl: chunk_lags_frame)\n";
  if (!report->writeError.isOk()) return reportError(verb, report->writeError);
  if (!report->cameraError.isOk())
    return reportError(verb, report->cameraError.withContext("capture stopped; the session holds " +
                                                              std::to_string(report->lines) + " frames"));
  if (!s) return reportError(verb, s);
  if (!c) return reportError(verb, c);
  // Nothing silent: a capture that recorded nothing usable fails, with the likely cause.
  const std::string source = job.writer->info().source;
  const bool simTrigger = job.rig && job.rig->trigger.backend == TriggerBackend::kSim;
  const bool simCamera = source.find("Blurmatch-SimCam-") != std::string::npos;
  if (job.trigger && report->triggersFired > 0 && report->triggersMatched == 0) {
    std::string cause = simTrigger && !simCamera
                            ? "trigger.backend is sim, which fires only blurmatch's simulated camera, and this camera "
                              "is not one: use backend gpiod (the rig's GPIO line wired to the camera's trigger input)"
                            : "the camera did not answer the trigger line: is the GPIO line wired to the camera's " +
                                  job.rig->camera.trigger.source + " input, and does that line fire (blurmatch doctor)?";
    return reportError(verb, Status(StatusCode::kUnavailable,
                                    "none of " + std::to_string(report->triggersFired) +
                                        " triggers was answered by a frame: " + cause));
  }
  if (report->ok == 0) {
    std::string cause =
        report->lines == 0
            ? (job.trigger || (job.rig && job.rig->camera.trigger.enabled)
                   ? "no frame came: the camera waits for a trigger nobody sends (camera.trigger.mode on without a "
                     "trigger backend?)"
                   : "no frame came: no packet reached this host (socket buffers: blurmatch doctor; MTU against the "
                     "packet size; a firewall on UDP; another host holding the camera's control channel)")
            : "no frame came whole: every frame lost packets (socket buffers and MTU: blurmatch doctor)";
    return reportError(verb, Status(StatusCode::kUnavailable, "the capture recorded no ok frame: " + cause));
  }
  const int64_t lost = report->lines - report->ok;
  if (lost > 0) {
    out << "completed with losses: " << lost << " of " << report->lines
        << " frames not ok (frames.jsonl has each one's status); exit status " << kExitLosses << "\n";
    return kExitLosses;
  }
  return kExitOk;
}

}  // namespace blurmatch::app

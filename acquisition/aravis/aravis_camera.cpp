// The Aravis camera backend: GenICam cameras (GigE Vision, USB3 Vision) through
// Aravis 0.8. With discovery.cpp, the only code of acquisition/ that includes arv.h.
//
// Threads: Aravis' own stream thread receives packets into a pool of buffers;
// our stream thread pops completed buffers, copies the image into an owned
// cv::Mat, returns the buffer to the pool at once and hands the frame to the
// sink (which must not block). The same thread watches for a camera gone
// silent and probes it with a short GVCP read (gvcp_probe.h).
#include <arv.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <mutex>
#include <thread>
#include <utility>

#include "acquisition/aravis/feature_setter.h"
#include "acquisition/aravis/gvcp_probe.h"
#include "acquisition/camera.h"
#include "acquisition/discovery.h"
#include "config/log.h"

namespace blurmatch::acquisition {
namespace {

using aravis::FeatureSetter;
using aravis::fromGError;
using aravis::orEmpty;

constexpr int kBufferCount = 32;
constexpr int kSocketBufferBytes = kStreamSocketBufferBytes;
constexpr int kSilenceBeforeProbeMs = 400;
constexpr int kFrameRetentionUs = 500000;

// net.core.rmem_max, the kernel's cap on a socket's receive buffer (0: unknown).
long long socketBufferCap() {
  FILE* f = std::fopen("/proc/sys/net/core/rmem_max", "re");
  if (!f) return 0;
  long long v = 0;
  if (std::fscanf(f, "%lld", &v) != 1) v = 0;
  std::fclose(f);
  return v;
}

// The OpenCV type of a buffer of the formats blurmatch records (Mono, the
// unpacked Bayer mosaics: one sample a pixel, 8 or 16 bits; RGB8: three
// bytes), -1 for any other.
int imageTypeOf(ArvPixelFormat pf) {
  switch (pf) {
    case ARV_PIXEL_FORMAT_MONO_8:
    case ARV_PIXEL_FORMAT_BAYER_RG_8:
    case ARV_PIXEL_FORMAT_BAYER_GR_8:
    case ARV_PIXEL_FORMAT_BAYER_GB_8:
    case ARV_PIXEL_FORMAT_BAYER_BG_8: return CV_8UC1;
    case ARV_PIXEL_FORMAT_MONO_10:
    case ARV_PIXEL_FORMAT_MONO_12:
    case ARV_PIXEL_FORMAT_MONO_16:
    case ARV_PIXEL_FORMAT_BAYER_RG_10:
    case ARV_PIXEL_FORMAT_BAYER_GR_10:
    case ARV_PIXEL_FORMAT_BAYER_GB_10:
    case ARV_PIXEL_FORMAT_BAYER_BG_10:
    case ARV_PIXEL_FORMAT_BAYER_RG_12:
    case ARV_PIXEL_FORMAT_BAYER_GR_12:
    case ARV_PIXEL_FORMAT_BAYER_GB_12:
    case ARV_PIXEL_FORMAT_BAYER_BG_12:
    case ARV_PIXEL_FORMAT_BAYER_RG_16:
    case ARV_PIXEL_FORMAT_BAYER_GR_16:
    case ARV_PIXEL_FORMAT_BAYER_GB_16:
    case ARV_PIXEL_FORMAT_BAYER_BG_16: return CV_16UC1;
    case ARV_PIXEL_FORMAT_RGB_8_PACKED: return CV_8UC3;
    default: return -1;
  }
}

class AravisCamera final : public CameraBackend {
 public:
  static Expected<std::unique_ptr<CameraBackend>> open(const std::string& deviceId);
  ~AravisCamera() override {
    stop();
    if (!camera_) return;
    if (lostReported_) {
      // Aravis tears a device down with GVCP writes (leave control) that each
      // retry for ~2.5 s against a dead camera: do it off the caller's thread.
      std::thread([cam = camera_] { g_object_unref(cam); }).detach();
    } else {
      g_object_unref(camera_);
    }
  }

  const CameraIdentity& identity() const override { return identity_; }
  Expected<ConfigureResult> configure(const CameraRequest& request) override;
  Expected<CameraSettings> settings() override;
  Status start(FrameSink frames, ErrorSink onError) override;
  void stop() override;
  StreamStats stats() const override;
  Status softwareTrigger() override;

 private:
  AravisCamera() = default;
  void streamLoop();
  Frame toFrame(ArvBuffer* buffer);
  void reportLost(const Status& status);
  static void onControlLost(ArvDevice*, gpointer self) {
    static_cast<AravisCamera*>(self)->reportLost(deviceError("camera control lost (Aravis heartbeat)"));
  }
  // Runs in Aravis' stream thread. At its start the thread asks for a higher
  // priority (as root, or with CAP_SYS_NICE): the receiver of a loaded host
  // then loses the CPU to busy processes less often, and misses fewer packets.
  static void onStreamThread(void* self, ArvStreamCallbackType type, ArvBuffer*) {
    if (type != ARV_STREAM_CALLBACK_TYPE_INIT) return;
    auto* camera = static_cast<AravisCamera*>(self);
    camera->streamThreadRaised_ = arv_make_thread_high_priority(-10) != FALSE;
  }
  void warnIfSocketBufferCapped() {
    const long long cap = socketBufferCap();
    if (cap > 0 && cap < kSocketBufferBytes)
      BM_LOG(Acquisition, Warn) << identity_.deviceId << ": the stream's socket buffer is capped at " << cap
                                << " bytes by net.core.rmem_max (" << kSocketBufferBytes
                                << " asked): packets may be lost on a loaded host; sysctl -w net.core.rmem_max="
                                << kSocketBufferBytes << " (blurmatch doctor)";
  }
  std::atomic<bool> streamThreadRaised_{false};

  ArvCamera* camera_ = nullptr;
  ArvDevice* device_ = nullptr;
  ArvStream* stream_ = nullptr;
  ArvChunkParser* chunkParser_ = nullptr;
  std::vector<std::string> chunksEnabled_;
  bool isGv_ = false;
  CameraIdentity identity_;
  CameraSettings settings_;
  std::optional<double> exposureInForceUs_;
  std::optional<double> gainInForceDb_;
  FrameSink frames_;
  ErrorSink onError_;
  std::thread thread_;
  std::atomic<bool> running_{false};
  std::atomic<bool> lostReported_{false};
  gulong controlLostHandler_ = 0;
  mutable std::mutex statsMutex_;
  StreamStats lastStats_;
};

Expected<std::unique_ptr<CameraBackend>> AravisCamera::open(const std::string& deviceId) {
  GError* error = nullptr;
  ArvCamera* cam = arv_camera_new(deviceId.empty() ? nullptr : deviceId.c_str(), &error);
  if (!cam) {
    std::string why = error && error->message ? error->message : "not found";
    if (error) g_error_free(error);
    arv_update_device_list();
    std::string there;
    for (unsigned i = 0; i < arv_get_n_devices(); ++i)
      there += (i ? ", " : "") + orEmpty(arv_get_device_id(i)) + " (" + orEmpty(arv_get_device_address(i)) + ")";
    std::string what = deviceId.empty() ? "no camera found" : "camera \"" + deviceId + "\" not found";
    return notFound(what + " (" + why + "); cameras in reach: " + (there.empty() ? "none" : there) +
                    " (`blurmatch cameras` lists them)");
  }
  std::unique_ptr<AravisCamera> self(new AravisCamera());
  self->camera_ = cam;
  self->device_ = arv_camera_get_device(cam);
  self->isGv_ = arv_camera_is_gv_device(cam);
  auto& id = self->identity_;
  id.vendor = orEmpty(arv_camera_get_vendor_name(cam, nullptr));
  id.model = orEmpty(arv_camera_get_model_name(cam, nullptr));
  id.serial = orEmpty(arv_camera_get_device_serial_number(cam, nullptr));
  if (self->isGv_) {
    GSocketAddress* a = arv_gv_device_get_device_address(ARV_GV_DEVICE(self->device_));
    if (a) {
      gchar* s = g_inet_address_to_string(g_inet_socket_address_get_address(G_INET_SOCKET_ADDRESS(a)));
      id.address = orEmpty(s);
      g_free(s);
    }
  }
  id.deviceId = deviceId;
  if (id.deviceId.empty() || id.deviceId == id.address) {
    // Name it as `blurmatch cameras` does.
    arv_update_device_list();
    for (unsigned i = 0; i < arv_get_n_devices(); ++i)
      if (!id.address.empty() && orEmpty(arv_get_device_address(i)) == id.address) id.deviceId = orEmpty(arv_get_device_id(i));
    if (id.deviceId.empty()) id.deviceId = id.vendor + "-" + id.model + "-" + id.serial;
  }
  BM_LOG(Acquisition, Info) << "opened " << id.deviceId << " (" << id.vendor << " " << id.model << ", serial "
                            << id.serial << (id.address.empty() ? "" : ", " + id.address) << ")";
  auto current = self->settings();
  if (!current) return current.status();
  self->settings_ = *current;
  self->exposureInForceUs_ = current->exposureUs;
  self->gainInForceDb_ = current->gainDb;
  return std::unique_ptr<CameraBackend>(std::move(self));
}

Expected<CameraSettings> AravisCamera::settings() {
  FeatureSetter f(device_);
  CameraSettings s;
  s.pixelFormat = f.getEnum("PixelFormat").value_or("");
  s.bitDepth = recordedBitDepth(s.pixelFormat);
  // White balance where the camera has it (SFNC BalanceRatioSelector / BalanceRatio).
  if (f.has("BalanceRatioSelector") && f.has("BalanceRatio")) {
    std::optional<double> red, blue;
    const auto selected = f.getEnum("BalanceRatioSelector");
    if (f.setEnum("BalanceRatioSelector", "Red")) red = f.getFloat("BalanceRatio");
    if (f.setEnum("BalanceRatioSelector", "Blue")) blue = f.getFloat("BalanceRatio");
    if (selected) (void)f.setEnum("BalanceRatioSelector", *selected);
    if (red && blue) s.whiteBalance = std::array<double, 2>{*red, *blue};
  }
  s.balanceWhiteAuto = f.getEnum("BalanceWhiteAuto").value_or("");
  s.width = static_cast<int>(f.getInteger("Width").value_or(0));
  s.height = static_cast<int>(f.getInteger("Height").value_or(0));
  s.offsetX = static_cast<int>(f.getInteger("OffsetX").value_or(0));
  s.offsetY = static_cast<int>(f.getInteger("OffsetY").value_or(0));
  s.exposureUs = f.getFloat("ExposureTime");
  if (!s.exposureUs) s.exposureUs = f.getFloat("ExposureTimeAbs");
  s.gainDb = f.getFloat("Gain");
  if (!s.gainDb) {
    // GainRaw is in vendor units; only 0 is known to mean 0 dB.
    auto raw = f.getInteger("GainRaw");
    if (raw && *raw == 0) s.gainDb = 0.0;
  }
  s.frameRateHz = f.getFloat("AcquisitionFrameRate");
  if (!s.frameRateHz) s.frameRateHz = f.getFloat("AcquisitionFrameRateAbs");
  if (f.has("TriggerSelector")) (void)f.setEnum("TriggerSelector", "FrameStart");
  s.triggered = f.getEnum("TriggerMode").value_or("Off") == "On";
  s.triggerSource = f.getEnum("TriggerSource").value_or("");
  s.triggerActivation = f.getEnum("TriggerActivation").value_or("");
  s.chunks = chunksEnabled_;
  s.chunkExposure = std::find(s.chunks.begin(), s.chunks.end(), "ExposureTime") != s.chunks.end();
  s.ptpEnabled = f.getBool("PtpEnable");
  if (!s.ptpEnabled) s.ptpEnabled = f.getBool("GevIEEE1588");
  s.ptpStatus = f.getEnum("PtpStatus").value_or(f.getEnum("GevIEEE1588Status").value_or(""));
  if (s.width <= 0 || s.height <= 0) return deviceError("camera " + identity_.deviceId + " reports no Width/Height");
  return s;
}

Expected<ConfigureResult> AravisCamera::configure(const CameraRequest& r) {
  if (running_) return internalError("configure() while acquiring");
  FeatureSetter f(device_);
  if (r.pixelFormat) {
    if (recordedBitDepth(*r.pixelFormat) == 0)
      return invalidArgument("pixel format " + *r.pixelFormat +
                             " is not one blurmatch records (Mono8 to Mono16, Bayer RG/GR/GB/BG 8/10/12/16, RGB8)");
    BM_RETURN_IF_ERROR(f.setEnum("PixelFormat", *r.pixelFormat));
  }
  // Offsets first to 0 so that any width/height fits, then the ROI.
  auto setInt = [&f](const char* name, long long v) { return f.setInteger(name, v).status(); };
  if ((r.offsetX || r.width) && f.has("OffsetX")) BM_RETURN_IF_ERROR(setInt("OffsetX", 0));
  if ((r.offsetY || r.height) && f.has("OffsetY")) BM_RETURN_IF_ERROR(setInt("OffsetY", 0));
  if (r.width && *r.width > 0) BM_RETURN_IF_ERROR(setInt("Width", *r.width));
  if (r.height && *r.height > 0) BM_RETURN_IF_ERROR(setInt("Height", *r.height));
  if (r.offsetX && *r.offsetX > 0) BM_RETURN_IF_ERROR(setInt("OffsetX", *r.offsetX));
  if (r.offsetY && *r.offsetY > 0) BM_RETURN_IF_ERROR(setInt("OffsetY", *r.offsetY));

  if (r.exposureUs) {
    if (f.has("ExposureAuto")) (void)f.setEnum("ExposureAuto", "Off");
    const char* name = f.has("ExposureTime") ? "ExposureTime" : f.has("ExposureTimeAbs") ? "ExposureTimeAbs" : nullptr;
    if (!name) return deviceError("camera has neither ExposureTime nor ExposureTimeAbs");
    BM_ASSIGN_OR_RETURN(auto e, f.setFloat(name, *r.exposureUs, "us"));
    (void)e;
  }
  if (r.gainDb) {
    if (f.has("GainAuto")) (void)f.setEnum("GainAuto", "Off");
    if (f.has("GainSelector")) (void)f.setEnum("GainSelector", "All");
    if (f.has("Gain")) {
      BM_ASSIGN_OR_RETURN(auto g, f.setFloat("Gain", *r.gainDb, "dB"));
      (void)g;
    } else if (f.has("GainRaw")) {
      long long raw = static_cast<long long>(std::llround(*r.gainDb));
      BM_ASSIGN_OR_RETURN(auto g, f.setInteger("GainRaw", raw));
      if (*r.gainDb != 0.0)
        f.adjustments().push_back("Gain: the camera has only GainRaw (vendor units, not dB): set GainRaw=" +
                                  std::to_string(g) + "; gain_db is recorded as unknown");
    } else {
      f.adjustments().push_back("Gain: the camera has no Gain or GainRaw feature; gain left as it is");
    }
  }
  if (r.trigger) {
    if (f.has("TriggerSelector")) BM_RETURN_IF_ERROR(f.setEnum("TriggerSelector", "FrameStart"));
    if (r.trigger->enabled) {
      BM_RETURN_IF_ERROR(f.setEnum("TriggerSource", r.trigger->source));
      if (f.has("TriggerActivation")) {
        Status s = f.setEnum("TriggerActivation", r.trigger->activation);
        if (!s) return s;
      }
      BM_RETURN_IF_ERROR(f.setEnum("TriggerMode", "On"));
    } else if (f.has("TriggerMode")) {
      BM_RETURN_IF_ERROR(f.setEnum("TriggerMode", "Off"));
    }
  }
  // The free-run rate, written as a feature: arv_camera_set_frame_rate() would
  // also turn TriggerMode off (environment.md trap 6).
  if (r.frameRateHz && *r.frameRateHz > 0 && !(r.trigger && r.trigger->enabled)) {
    if (f.has("AcquisitionFrameRateEnable")) (void)f.setBool("AcquisitionFrameRateEnable", true);
    const char* name = f.has("AcquisitionFrameRate")      ? "AcquisitionFrameRate"
                       : f.has("AcquisitionFrameRateAbs") ? "AcquisitionFrameRateAbs"
                                                          : nullptr;
    if (name) {
      BM_ASSIGN_OR_RETURN(auto fr, f.setFloat(name, *r.frameRateHz, "Hz"));
      (void)fr;
    } else {
      f.adjustments().push_back("AcquisitionFrameRate: not offered by the camera; it runs at its own rate");
    }
  }
  if (isGv_ && r.packetSize && *r.packetSize > 0) {
    GError* error = nullptr;
    arv_gv_device_set_packet_size(ARV_GV_DEVICE(device_), *r.packetSize, &error);
    if (error) return fromGError(error, "cannot set the packet size to " + std::to_string(*r.packetSize));
  }
  // Metadata per frame from the camera itself: each of the chunks it offers
  // (SFNC ChunkSelector entries), enabled one by one.
  if (!chunkParser_ && f.has("ChunkModeActive") && f.has("ChunkSelector")) {
    chunksEnabled_.clear();
    for (const char* chunk : {"ExposureTime", "Timestamp", "FrameID", "Gain"}) {
      Status sel = f.setEnum("ChunkSelector", chunk);
      Status on = sel ? f.setBool("ChunkEnable", true) : sel;
      if (on) chunksEnabled_.push_back(chunk);
      else BM_LOG(Acquisition, Info) << "no chunk " << chunk << ": " << on.message();
    }
    Status active = chunksEnabled_.empty() ? Status::ok() : f.setBool("ChunkModeActive", true);
    if (!chunksEnabled_.empty() && active) chunkParser_ = arv_camera_create_chunk_parser(camera_);
    else if (!active) BM_LOG(Acquisition, Info) << "no chunk data: " << active.message();
    if (!chunkParser_) chunksEnabled_.clear();
  }
  ConfigureResult result;
  BM_ASSIGN_OR_RETURN(result.settings, settings());
  result.adjustments = f.adjustments();
  for (const auto& a : result.adjustments) BM_LOG(Acquisition, Warn) << identity_.deviceId << ": " << a;
  settings_ = result.settings;
  exposureInForceUs_ = settings_.exposureUs;
  gainInForceDb_ = settings_.gainDb;
  return result;
}

Status AravisCamera::start(FrameSink frames, ErrorSink onError) {
  if (running_) return internalError("start() twice");
  GError* error = nullptr;
  if (isGv_ && identity_.address.rfind("127.", 0) == 0) {
    // Loopback delivers nothing through the packet socket (environment.md trap 1).
    arv_gv_device_set_stream_options(ARV_GV_DEVICE(device_), ARV_GV_STREAM_OPTION_PACKET_SOCKET_DISABLED);
  }
  stream_ = arv_camera_create_stream(camera_, &AravisCamera::onStreamThread, this, &error);
  if (!stream_) return fromGError(error, "cannot create the stream of " + identity_.deviceId);
  if (isGv_) {
    // A loaded host: the receiver may be starved for tens of ms, and then a
    // frame misses many packets at once. Every missing packet is asked for
    // again (Aravis' default asks for at most a quarter of a frame's packets,
    // then gives the frame up), and a frame waits up to 500 ms for its resends
    // (100 ms by default). What the kernel grants of the socket buffer is
    // capped by net.core.rmem_max: below what we ask, a warning once.
    g_object_set(stream_, "socket-buffer", ARV_GV_STREAM_SOCKET_BUFFER_FIXED, "socket-buffer-size", kSocketBufferBytes,
                 "packet-resend", ARV_GV_STREAM_PACKET_RESEND_ALWAYS, "packet-request-ratio", 1.0, "frame-retention",
                 static_cast<guint>(kFrameRetentionUs), nullptr);
    warnIfSocketBufferCapped();
  }
  guint payload = arv_camera_get_payload(camera_, &error);
  if (error) return fromGError(error, "cannot read PayloadSize");
  for (int i = 0; i < kBufferCount; ++i) arv_stream_push_buffer(stream_, arv_buffer_new(payload, nullptr));
  if (arv_camera_is_feature_available(camera_, "AcquisitionMode", nullptr))
    arv_camera_set_acquisition_mode(camera_, ARV_ACQUISITION_MODE_CONTINUOUS, nullptr);
  frames_ = std::move(frames);
  onError_ = std::move(onError);
  lostReported_ = false;
  controlLostHandler_ = g_signal_connect(device_, "control-lost", G_CALLBACK(&AravisCamera::onControlLost), this);
  arv_camera_start_acquisition(camera_, &error);
  if (error) {
    g_signal_handler_disconnect(device_, controlLostHandler_);
    controlLostHandler_ = 0;
    g_clear_object(&stream_);
    return fromGError(error, "cannot start acquisition on " + identity_.deviceId);
  }
  running_ = true;
  thread_ = std::thread([this] { streamLoop(); });
  BM_LOG(Acquisition, Info) << identity_.deviceId << ": acquisition started (" << settings_.width << "x"
                            << settings_.height << " " << settings_.pixelFormat << ", "
                            << (settings_.triggered ? "triggered on " + settings_.triggerSource : "free run") << ")";
  return Status::ok();
}

void AravisCamera::reportLost(const Status& status) {
  if (lostReported_.exchange(true)) return;
  BM_LOG(Acquisition, Error) << identity_.deviceId << ": " << status.message();
  running_ = false;
  if (onError_) onError_(status);
}

void AravisCamera::streamLoop() {
  using Clock = std::chrono::steady_clock;
  auto lastActivity = Clock::now();
  while (running_) {
    ArvBuffer* buffer = arv_stream_timeout_pop_buffer(stream_, 100000);
    if (buffer) {
      lastActivity = Clock::now();
      Frame frame = toFrame(buffer);
      arv_stream_push_buffer(stream_, buffer);
      if (frames_) frames_(std::move(frame));
      continue;
    }
    if (Clock::now() - lastActivity > std::chrono::milliseconds(kSilenceBeforeProbeMs) && isGv_ &&
        !identity_.address.empty()) {
      if (!aravis::gvcpAnswers(identity_.address, 150, 3)) {
        reportLost(deviceError("camera " + identity_.deviceId + " at " + identity_.address +
                               " stopped answering (no frame and no GVCP reply for " +
                               std::to_string(std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() -
                                                                                                    lastActivity)
                                                  .count()) +
                               " ms)"));
        break;
      }
      lastActivity = Clock::now();
    }
  }
}

Frame AravisCamera::toFrame(ArvBuffer* buffer) {
  Frame f;
  f.meta.frameId = arv_buffer_get_frame_id(buffer);
  f.meta.cameraTimestampNs = static_cast<int64_t>(arv_buffer_get_timestamp(buffer));
  f.meta.systemTimestampNs = static_cast<int64_t>(arv_buffer_get_system_timestamp(buffer));
  if (f.meta.systemTimestampNs == 0) f.meta.systemTimestampNs = realtimeNs();
  f.meta.exposureUs = exposureInForceUs_;
  f.meta.exposureReadBackUs = exposureInForceUs_;
  f.meta.gainDb = gainInForceDb_;
  switch (arv_buffer_get_status(buffer)) {
    case ARV_BUFFER_STATUS_SUCCESS: f.meta.bufferStatus = BufferStatus::kOk; break;
    case ARV_BUFFER_STATUS_MISSING_PACKETS:
    case ARV_BUFFER_STATUS_ABORTED: f.meta.bufferStatus = BufferStatus::kIncomplete; break;
    case ARV_BUFFER_STATUS_TIMEOUT: f.meta.bufferStatus = BufferStatus::kTimeout; break;
    case ARV_BUFFER_STATUS_SIZE_MISMATCH: f.meta.bufferStatus = BufferStatus::kSizeMismatch; break;
    default: f.meta.bufferStatus = BufferStatus::kError; break;
  }
  if (f.meta.bufferStatus != BufferStatus::kOk) return f;
  if (chunkParser_ && arv_buffer_has_chunks(buffer)) {
    FrameMeta::Chunk chunk;
    auto floatOf = [&](const char* name) -> std::optional<double> {
      GError* error = nullptr;
      const double v = arv_chunk_parser_get_float_value(chunkParser_, buffer, name, &error);
      if (error) {
        g_error_free(error);
        return std::nullopt;
      }
      return v;
    };
    auto intOf = [&](const char* name) -> std::optional<int64_t> {
      GError* error = nullptr;
      const gint64 v = arv_chunk_parser_get_integer_value(chunkParser_, buffer, name, &error);
      if (error) {
        g_error_free(error);
        return std::nullopt;
      }
      return static_cast<int64_t>(v);
    };
    auto enabled = [this](const char* name) {
      return std::find(chunksEnabled_.begin(), chunksEnabled_.end(), name) != chunksEnabled_.end();
    };
    if (enabled("ExposureTime")) chunk.exposureUs = floatOf("ChunkExposureTime");
    if (enabled("Gain")) chunk.gainDb = floatOf("ChunkGain");
    if (enabled("Timestamp")) chunk.timestampNs = intOf("ChunkTimestamp");
    if (enabled("FrameID")) chunk.frameId = intOf("ChunkFrameID");
    if (chunk.exposureUs) {
      f.meta.exposureUs = chunk.exposureUs;
      f.meta.exposureFromChunk = true;
    }
    f.meta.chunk = chunk;
  }
  size_t size = 0;
  const void* data = arv_buffer_get_image_data(buffer, &size);
  int w = arv_buffer_get_image_width(buffer), h = arv_buffer_get_image_height(buffer);
  const int type = imageTypeOf(arv_buffer_get_image_pixel_format(buffer));
  const size_t bytesPerPixel = type < 0 ? 0 : CV_ELEM_SIZE(type);
  if (!data || w <= 0 || h <= 0 || bytesPerPixel == 0 || size < static_cast<size_t>(w) * h * bytesPerPixel) {
    f.meta.bufferStatus = bytesPerPixel == 0 ? BufferStatus::kError : BufferStatus::kSizeMismatch;
    return f;
  }
  // The samples as the camera sent them (a Bayer frame stays the raw mosaic);
  // RGB8's bytes R, G, B go to OpenCV's B, G, R order, so that the PNG written
  // from the Mat holds them as sent.
  cv::Mat view(h, w, type, const_cast<void*>(data));
  f.image = view.clone();
  if (type == CV_8UC3)
    for (int y = 0; y < h; ++y)
      for (auto* p = f.image.ptr<uint8_t>(y), *end = p + 3 * w; p != end; p += 3) std::swap(p[0], p[2]);
  return f;
}

void AravisCamera::stop() {
  bool wasRunning = running_.exchange(false);
  if (thread_.joinable()) thread_.join();
  if (stream_) {
    if (wasRunning || !lostReported_) {
      GError* error = nullptr;
      arv_camera_stop_acquisition(camera_, &error);
      if (error) {
        BM_LOG(Acquisition, Warn) << identity_.deviceId << ": AcquisitionStop failed: " << error->message;
        g_error_free(error);
      }
    }
    {
      std::lock_guard<std::mutex> lock(statsMutex_);
      lastStats_ = stats();
    }
    if (controlLostHandler_) g_signal_handler_disconnect(device_, controlLostHandler_);
    controlLostHandler_ = 0;
    if (lostReported_) {
      std::thread([s = stream_] { g_object_unref(s); }).detach();  // as in the destructor
      stream_ = nullptr;
    } else {
      g_clear_object(&stream_);
    }
    BM_LOG(Acquisition, Info) << identity_.deviceId << ": acquisition stopped";
  }
}

StreamStats AravisCamera::stats() const {
  if (!stream_) {
    std::lock_guard<std::mutex> lock(statsMutex_);
    return lastStats_;
  }
  auto get = [this](const char* name) { return arv_stream_get_info_uint64_by_name(stream_, name); };
  StreamStats s;
  s.completed = get("n_completed_buffers");
  s.failures = get("n_failures");
  s.underruns = get("n_underruns");
  s.timeouts = get("n_timeouts");
  s.missingFrames = get("n_missing_frames");
  if (isGv_) {
    s.missingPackets = get("n_missing_packets");
    s.resendRequests = get("n_resend_requests");
    s.resentPackets = get("n_resent_packets");
    s.receivedPackets = get("n_received_packets");
    s.transferredBytes = get("n_transferred_bytes");
  }
  return s;
}

Status AravisCamera::softwareTrigger() {
  GError* error = nullptr;
  arv_camera_software_trigger(camera_, &error);
  if (error) return fromGError(error, "TriggerSoftware failed");
  return Status::ok();
}

}  // namespace

Expected<std::unique_ptr<CameraBackend>> openAravisCamera(const std::string& deviceId) {
  return AravisCamera::open(deviceId);
}

}  // namespace blurmatch::acquisition

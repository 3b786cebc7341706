// The backend-neutral camera interface (libcamera-like seam): open a camera by
// device ID, configure it, start it, and receive frames on a sink.
//
//   auto cam = acquisition::openCamera("aravis", "Aravis-Fake-GV01");
//   auto applied = (*cam)->configure(request);       // what the camera adjusted
//   (*cam)->start([](Frame&& f) { queue.push(std::move(f)); },
//                 [](const Status& s) { /* camera lost */ });
//
// Callers never see vendor types: Aravis lives in acquisition/aravis/ only.
// The sink runs on the backend's stream thread: it must not block (no disk I/O);
// hand the frame to another thread (acquisition/capture.h does).
#pragma once

#include <array>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "config/status.h"

namespace blurmatch::acquisition {

// The host's CLOCK_REALTIME now, in ns since the epoch (FrameMeta::systemTimestampNs).
inline int64_t realtimeNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// Why a buffer is (not) usable; "ok" and "incomplete" are session status words.
enum class BufferStatus {
  kOk,          // complete
  kIncomplete,  // packets missing (after resends), or the frame was aborted
  kTimeout,     // the frame did not complete within the stream's timeout
  kSizeMismatch,
  kError,  // any other failure the backend reports
};
// The word frames.jsonl uses: "ok", "incomplete", "timeout", "size_mismatch", "error".
const char* bufferStatusWord(BufferStatus s);

struct FrameMeta {
  uint64_t frameId = 0;             // the camera's block id (GigE Vision: 16-bit, wraps, 0 invalid)
  int64_t cameraTimestampNs = 0;    // the camera's clock (start of exposure where the camera gives it)
  int64_t systemTimestampNs = 0;    // host CLOCK_REALTIME when the frame began to arrive
  std::optional<double> exposureUs; // chunk ExposureTime, else the feature value in force
  bool exposureFromChunk = false;
  std::optional<double> exposureReadBackUs;  // the ExposureTime feature in force (read back)
  std::optional<double> gainDb;
  // GenICam chunk data, where the camera sends it (ChunkModeActive): the
  // camera's own record of this frame, each value where its chunk came.
  struct Chunk {
    std::optional<double> exposureUs, gainDb;
    std::optional<int64_t> timestampNs;
    std::optional<int64_t> frameId;
  };
  std::optional<Chunk> chunk;
  BufferStatus bufferStatus = BufferStatus::kOk;
};

struct Frame {
  FrameMeta meta;
  // Owned; empty when the buffer is not complete. CV_8UC1 or CV_16UC1 for mono
  // and Bayer (a Bayer frame is the raw mosaic as the camera sent it, values
  // unscaled), CV_8UC3 for RGB8 (the camera's bytes in OpenCV's BGR order).
  cv::Mat image;
};

// Transport counters, cumulative since start(). Names follow Aravis' stream infos.
struct StreamStats {
  uint64_t completed = 0;
  uint64_t failures = 0;
  uint64_t underruns = 0;  // no free buffer in the pool when a frame began
  uint64_t timeouts = 0;
  uint64_t missingFrames = 0;
  uint64_t missingPackets = 0;
  uint64_t resendRequests = 0;
  uint64_t resentPackets = 0;
  uint64_t receivedPackets = 0;
  uint64_t transferredBytes = 0;
};

// What to set. Absent fields keep the camera's current value.
struct CameraRequest {
  std::optional<std::string> pixelFormat;  // "Mono8" .. "Mono16", "BayerRG8" .. "BayerBG16", "RGB8"
  std::optional<int> width, height, offsetX, offsetY;
  std::optional<double> exposureUs;
  std::optional<double> gainDb;
  std::optional<double> frameRateHz;  // free run only (ignored while triggered)
  std::optional<int> packetSize;      // GigE Vision; 0 or absent: negotiated
  // Trigger: enabled -> TriggerSelector=FrameStart, TriggerMode=On, source, activation.
  // Absent: left as the camera has it; disabled: TriggerMode=Off.
  struct Trigger {
    bool enabled = false;
    std::string source = "Line1";          // Line0..Line7, Software
    std::string activation = "RisingEdge"; // RisingEdge, FallingEdge
  };
  std::optional<Trigger> trigger;
};

// What the camera runs with after configure(), read back from it.
struct CameraSettings {
  std::string pixelFormat;  // SFNC name
  int bitDepth = 8;         // 0: a format blurmatch does not record (recordedBitDepth)
  // Colour cameras: the white balance the camera applies, R and B relative to G
  // (BalanceRatio under BalanceRatioSelector Red and Blue), where it has it, and
  // BalanceWhiteAuto ("Off", "Continuous", ...; empty where it has none).
  std::optional<std::array<double, 2>> whiteBalance;
  std::string balanceWhiteAuto;
  int width = 0, height = 0, offsetX = 0, offsetY = 0;
  std::optional<double> exposureUs;
  std::optional<double> gainDb;
  std::optional<double> frameRateHz;
  bool triggered = false;
  std::string triggerSource;
  std::string triggerActivation;
  bool chunkExposure = false;  // frames carry ChunkExposureTime
  std::vector<std::string> chunks;  // the chunks enabled: "ExposureTime", "Timestamp", "FrameID", "Gain"
  // IEEE 1588 (PTP) where the camera has it (GevIEEE1588 / PtpEnable, and the
  // port's state, e.g. "Slave"): its timestamps are then the grandmaster's time.
  std::optional<bool> ptpEnabled;
  std::string ptpStatus;
};

struct ConfigureResult {
  CameraSettings settings;
  // One line per value the camera changed or could not take, e.g.
  // "ExposureTime: 3 us below the camera's minimum 10 us, using 10 us".
  std::vector<std::string> adjustments;
};

struct CameraIdentity {
  std::string deviceId;  // as the backend names it (Aravis: "Vendor-Model-Serial")
  std::string vendor, model, serial;
  std::string address;  // IP for GigE Vision; empty when not known
};

using FrameSink = std::function<void(Frame&&)>;
using ErrorSink = std::function<void(const Status&)>;

class CameraBackend {
 public:
  virtual ~CameraBackend() = default;
  virtual const CameraIdentity& identity() const = 0;
  // Sets the request's features in SFNC order (format, ROI, exposure, gain,
  // trigger, rate) and reads back what the camera runs with. Values the camera
  // rounds or clamps are reported in adjustments; DeviceError if a feature write
  // fails outright, InvalidArgument for an unknown pixel format / trigger source.
  virtual Expected<ConfigureResult> configure(const CameraRequest& request) = 0;
  // The settings in force now (read back from the camera).
  virtual Expected<CameraSettings> settings() = 0;
  // Starts acquisition; frames go to `frames` from the stream thread, in
  // arrival order. `onError` is called once (from a backend thread) when the
  // camera stops answering: nothing more arrives after it. DeviceError if the
  // stream cannot be created or acquisition does not start.
  virtual Status start(FrameSink frames, ErrorSink onError) = 0;
  // Stops acquisition and joins the stream thread; no sink call after it returns.
  // Safe to call twice, or after the camera was lost.
  virtual void stop() = 0;
  virtual StreamStats stats() const = 0;
  // Executes the camera's TriggerSoftware command (for TriggerSource=Software).
  virtual Status softwareTrigger() = 0;
};

// Opens a camera through a backend ("aravis"). NotFound naming the device ID
// (and the cameras that are there) if none matches; DeviceError if it is found
// but cannot be opened (e.g. another program controls it); InvalidArgument for
// an unknown backend. An empty deviceId takes the first camera found.
Expected<std::unique_ptr<CameraBackend>> openCamera(const std::string& backend, const std::string& deviceId);

// Bits per pixel of an SFNC mono format name; 0 if it is not a mono format.
int monoBitDepth(const std::string& pixelFormat);
// Significant bits per sample of a format blurmatch records (mono, the unpacked
// Bayer mosaics, RGB8: config.h PixelFormat); 0 for any other (packed, YUV, ...).
int recordedBitDepth(const std::string& pixelFormat);

}  // namespace blurmatch::acquisition

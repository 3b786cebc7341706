// The network side of hw_sim's GigE Vision camera:
// GVCP control and GVSP streaming written here, over Aravis' ArvFakeCamera as
// the register and memory model (bootstrap registers, our GenICam XML, the
// image filler). Aravis 0.8.26's own ArvGvFakeCamera cannot answer a packet
// resend request and sends no chunk data, so a rig's two everyday paths never
// ran in the tests; this device does both, as a camera does:
//
//   - GVCP on <address>:3956 (and the broadcast addresses, for discovery):
//     DISCOVERY, READREG, WRITEREG, READMEM, WRITEMEM, with control channel
//     privilege (a write from a host that does not hold control is refused
//     with ACCESS_DENIED) and its heartbeat expiry; PACKETRESEND, answered from
//     a history of the last frames sent (status RESEND), or PACKET_UNAVAILABLE
//     for a frame no longer held. The capability register says "packet resend".
//   - GVSP to the stream channel's destination (SCDA 0xd18, port 0xd00): for
//     each frame a leader, payload packets of SCPS - 36 bytes (SCPS 0xd04) and
//     a trailer, standard 16-bit block ids. With ChunkModeActive, the payload
//     type is image + chunks (0x4001) and the enabled chunks (ExposureTime,
//     Timestamp, FrameID, Gain) follow the image, each with its id and length.
//   - Faults on purpose, for the tests: packets dropped at a given ratio (first
//     sends and resends alike, from a fixed seed), and chunks that lag their
//     frame by one (a known firmware fault: the metadata of the frame before).
//
// Threads: one for GVCP (which also sends the resent packets), one for the
// stream (free-run timing, or the engine's trigger, then fill and send).
// docs/acquisition.md, "The simulated camera", says what it does and was measured.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "config/status.h"

namespace blurmatch::hwsim {

// What the camera knows of a frame, sent as its chunks.
struct GvChunkValues {
  double exposureUs = 0;
  double gainDb = 0;
  uint64_t timestampNs = 0;  // the start of exposure, in the device clock (ticks of 1 ns)
};

struct GvDeviceOptions {
  std::string address;        // an IPv4 address of an interface here (checkServableAddress)
  std::string serial;
  std::string genicamXmlPath; // served from the bootstrap's first URL
  double lostPacketRatio = 0; // GVSP packets not sent, first sends and resends alike (0..1)
  uint32_t lossSeed = 1;      // the drops repeat from run to run
  bool answerResend = true;   // false: a camera without packet resend (capability bit clear)
  int historyFrames = 8;      // frames kept for resend requests
  int chunkLagFrames = 0;     // firmware fault: chunk values of this many frames before (0 or 1)
};

struct GvDeviceStats {
  int64_t framesSent = 0;
  int64_t packetsSent = 0;        // leaders, payload packets, trailers (first sends)
  int64_t packetsDropped = 0;     // of those and of the resends, not sent on purpose
  int64_t resendRequests = 0;     // PACKETRESEND commands received
  int64_t packetsResent = 0;
  int64_t packetsUnavailable = 0; // asked for a frame no longer held
  int64_t writesRefused = 0;      // WRITEREG/WRITEMEM from a host without control
};

class GvDevice {
 public:
  // Creates the register model from the XML and binds the GVCP sockets; the
  // threads start with start(), after the caller has set its registers and
  // fill pattern on fakeCamera(). Unavailable if port 3956 of the address is taken.
  static Expected<std::unique_ptr<GvDevice>> create(const GvDeviceOptions& options);
  ~GvDevice();  // stops the threads, then frees the register model
  GvDevice(const GvDevice&) = delete;
  GvDevice& operator=(const GvDevice&) = delete;

  void* fakeCamera() const { return fake_; }  // ArvFakeCamera*
  // Called on the stream thread after each fill, for the frame's chunk values.
  void setChunkSource(std::function<GvChunkValues()> source) { chunkSource_ = std::move(source); }
  Status start();
  // A trigger was handed to the engine (its trigger register set): the stream
  // thread makes the frame now instead of at its next poll.
  void wake();
  GvDeviceStats stats() const;

 private:
  struct Impl;
  GvDevice() = default;
  void controlLoop();
  void streamLoop();

  GvDeviceOptions options_;
  void* fake_ = nullptr;  // ArvFakeCamera*
  std::function<GvChunkValues()> chunkSource_;
  std::unique_ptr<Impl> impl_;
  std::atomic<bool> running_{false};
};

}  // namespace blurmatch::hwsim

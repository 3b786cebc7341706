// The simulated GigE Vision camera: a FrameSource (hw_sim's renderer, or a test
// pattern) served on loopback by our GigE Vision device (gv_device.h: GVCP,
// GVSP with packet resend and chunk data, over Aravis' fake camera's register
// model) with our own GenICam XML (sim_camera.xml: SFNC ExposureTime, Gain, TriggerMode,
// TriggerSource {Line1, Software}, TriggerActivation, AcquisitionFrameRate,
// Width/Height/Offset, PixelFormat Mono8/Mono16, Bayer 8/10/12/16 in the four
// patterns and RGB8 from the grey render, BalanceRatio), so that capture runs the
// production path: Aravis discovery, GVCP control, GVSP stream.
//
// Line1 is wired to the simulated GPIO output (acquisition's "sim" trigger):
// each edge is a UDP datagram to <address>:kTriggerWirePort (wire/trigger_wire.h).
// A matching edge while TriggerMode=On and TriggerSource=Line1 is latched into
// the camera's trigger queue and handed to the device's stream thread, which
// makes its frame at once.
//
// Like a camera whose trigger input is latched by hardware, the frame's
// timestamp is its start of exposure: the instant of the edge that caused it
// (the wire carries it), whatever the scheduling delay of the threads that
// simulate the camera; the clock is CLOCK_REALTIME, as Aravis' fake cameras
// use. An edge that comes while the previous one has not yet started its
// frame is ignored (overrun), as a busy camera ignores it. The camera keeps the
// truth of what it did (which edge each frame answered) for tests.
//
// Its strobe output (ExposureActive) is wired back to whoever sends the trigger
// edges: a rising and a falling edge per frame on the wire's line 2, at the
// start and end of its exposure. Its chunks are what fill() used: the exposure
// (each scene frame's own with `sequencer`), the gain and the timestamp.
//
// Aravis binds the camera to an address of a network interface: 127.0.0.1, or
// an alias such as 127.0.0.2 added with `ip addr add 127.0.0.2/8 dev lo` (root).
// One camera per address (both would bind port 3956).
#pragma once

#include <netinet/in.h>

#include <atomic>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "config/status.h"
#include "hw_sim/camera/frame_source.h"
#include "hw_sim/camera/gv_device.h"

namespace blurmatch::hwsim {

struct SimCameraOptions {
  std::string address = "127.0.0.2";
  std::string serial = "SIM01";   // device ID "Blurmatch-SimCam-<serial>"
  double frameRateHz = 30;        // initial free-run rate
  double lostPacketRatio = 0;     // GVSP packets dropped on purpose (0..1), first sends and resends alike
  uint32_t lossSeed = 1;          // which packets: the same from run to run
  bool answerResend = true;       // false: a camera without packet resend
  int chunkLagFrames = 0;         // 1: the firmware fault of chunks that carry the frame before's values
  bool sequencer = false;         // each frame at its scene frame's exposure (known only from its chunk)
  int wirePort = 0;               // 0: kTriggerWirePort
  // Triggers the camera holds between the edge and the start of its frame, as a
  // real camera's frame memory does (0: as many frames as 64 MiB holds, at least
  // 2). A trigger that finds them all taken is an overrun: ignored and counted.
  int triggerQueue = 0;
  // Exposures to render every frame at before serving (the renderer is slow;
  // an exposure first asked for while streaming stalls the stream once).
  std::vector<double> prerenderExposuresUs;
};

struct SimCameraStats {
  int64_t framesServed = 0;
  int64_t edgesReceived = 0;      // wire datagrams on Line1
  int64_t triggersAccepted = 0;   // edges (and TriggerSoftware commands) that armed a frame
  int64_t triggersOverrun = 0;    // edges ignored: the camera's trigger queue was full
  int64_t triggersQueuedMax = 0;  // the most triggers waiting for their frame at once
  int64_t framesUntriggered = 0;  // frames no trigger armed (free run)
  int64_t renders = 0;            // frames rendered into the cache
  int64_t serveErrors = 0;        // frames served black because rendering failed
  GvDeviceStats network;          // GVSP and GVCP: packets sent, dropped, resent
};

class SimCamera {
 public:
  // Starts serving. IoError if the XML cannot be written or the wire socket not
  // bound; Unavailable if Aravis cannot serve on the address (not an interface
  // address, or another camera holds it), with the `ip addr` hint.
  static Expected<std::unique_ptr<SimCamera>> start(std::unique_ptr<FrameSource> source,
                                                    const SimCameraOptions& options = {});
  ~SimCamera();  // stops serving
  SimCamera(const SimCamera&) = delete;
  SimCamera& operator=(const SimCamera&) = delete;

  std::string deviceId() const { return "Blurmatch-SimCam-" + options_.serial; }
  const std::string& address() const { return options_.address; }
  const SimCameraOptions& options() const { return options_; }
  FrameCache& cache() { return *cache_; }
  SimCameraStats stats() const;
  // The wire edge index each triggered frame answered, in serving order
  // (-1 for a TriggerSoftware command). The camera side's truth for tests.
  std::vector<int64_t> servedTriggerIndices() const;

 private:
  SimCamera() = default;
  void wireLoop();
  static void fill(void* buffer, void* self, uint32_t exposureUs, uint32_t gainCentiDb, uint32_t pixelFormat);

  SimCameraOptions options_;
  std::unique_ptr<FrameCache> cache_;
  std::unique_ptr<GvDevice> device_;  // GVCP and GVSP (gv_device.h)
  void* fakeCamera_ = nullptr;        // ArvFakeCamera* (owned by device_)
  GvChunkValues lastChunk_;           // the last frame's, for its chunks (the stream thread's)
  std::string xmlPath_;
  int wireFd_ = -1;
  std::thread wireThread_;
  std::atomic<bool> running_{false};
  std::atomic<int64_t> served_{0}, edges_{0}, accepted_{0}, overrun_{0}, untriggered_{0}, serveErrors_{0};
  std::atomic<int64_t> queuedMax_{0};
  // Triggers armed and not yet served, oldest first: one per time the engine's
  // trigger went from clear to set, so that each engine frame takes its own.
  struct Armed {
    int64_t edgeIndex;  // -1: TriggerSoftware
    int64_t atNs;       // CLOCK_REALTIME of the edge (the start of exposure)
  };
  mutable std::mutex armedMutex_;
  std::deque<Armed> armed_;
  // Triggers latched and waiting for the engine (wire thread only): Aravis' fake
  // engine polls its trigger register and at times sleeps 100 ms between polls
  // (an unsigned underflow in its wait when it wakes late), so a trigger is held
  // here and handed to the engine when its register is clear, never dropped
  // while the queue has room.
  std::deque<Armed> pending_;
  size_t queueCapacity_ = 2;
  // Where the strobe output goes: the sender of the trigger edges (under armedMutex_).
  sockaddr_in strobeTo_{};
  bool haveStrobeTo_ = false;
  std::vector<int64_t> servedTriggers_;
};

// Where `address` can serve: Ok if it is an address of a network interface
// here; Unavailable with the `ip addr add` hint otherwise.
Status checkServableAddress(const std::string& address);

}  // namespace blurmatch::hwsim

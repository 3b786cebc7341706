#include "hw_sim/camera/gv_device.h"

#include <arpa/inet.h>
#include <arv.h>
#include <ifaddrs.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <mutex>
#include <random>
#include <thread>
#include <vector>

#include "config/log.h"
#include "hw_sim/camera/fake_registers.h"

namespace blurmatch::hwsim {
namespace {

using Clock = std::chrono::steady_clock;

// GVCP (GigE Vision 2.0, section 15): commands and their acks.
constexpr uint16_t kGvcpPort = 3956;
constexpr uint8_t kGvcpKey = 0x42;
constexpr uint8_t kFlagAckRequired = 0x01, kFlagExtendedIds = 0x10;
constexpr uint16_t kDiscoveryCmd = 0x0002, kPacketResendCmd = 0x0040, kReadRegCmd = 0x0080, kWriteRegCmd = 0x0082,
                   kReadMemCmd = 0x0084, kWriteMemCmd = 0x0086;
constexpr uint16_t kErrNotImplemented = 0x8001, kErrInvalidParameter = 0x8002, kErrAccessDenied = 0x8006;
constexpr uint32_t kMaxMemBlock = 512;  // READMEM/WRITEMEM data, bytes
// Bootstrap registers (GigE Vision 2.0, table 28).
constexpr guint32 kRegCapability = 0x0934, kRegHeartbeatMs = 0x0938, kRegCcp = 0x0a00, kRegStreamPort = 0x0d00,
                  kRegPacketSize = 0x0d04, kRegStreamAddress = 0x0d18;
constexpr guint32 kCapabilityWriteMem = 1u << 1, kCapabilityPacketResend = 1u << 2;
constexpr guint32 kDiscoveryBytes = 0xf8;
// The fake engine's registers (arvfakecamera.h) and our chunk registers (sim_camera.xml).
constexpr guint32 kEngineAcquisition = ARV_FAKE_CAMERA_REGISTER_ACQUISITION;
constexpr guint32 kEngineTriggerMode = ARV_FAKE_CAMERA_REGISTER_TRIGGER_MODE;
constexpr guint32 kEngineTriggerSoftware = ARV_FAKE_CAMERA_REGISTER_TRIGGER_SOFTWARE;
constexpr guint32 kEngineFramePeriodUs = ARV_FAKE_CAMERA_REGISTER_ACQUISITION_FRAME_PERIOD_US;
constexpr guint32 kRegChunkMode = 0x8000, kRegChunkEnable0 = 0x8010;  // enable of selector s at 0x8010 + 4 s
// Chunk ids (sim_camera.xml's ports) in selector order: ExposureTime, Timestamp, FrameID, Gain.
constexpr uint32_t kChunkIds[4] = {0x1001, 0x1002, 0x1003, 0x1004};

// GVSP (section 22): standard header of 8 bytes; the leader's image fields.
constexpr uint8_t kFormatLeader = 1, kFormatTrailer = 2, kFormatPayload = 3;
constexpr uint16_t kStatusOk = 0x0000, kStatusResend = 0x0100, kStatusPacketUnavailable = 0x800c;
constexpr uint16_t kPayloadImage = 0x0001, kPayloadImageWithChunks = 0x4001;
constexpr uint32_t kIpUdpGvspOverhead = 20 + 8 + 8;
constexpr size_t kHistoryBytes = size_t(64) << 20;

void put16(std::vector<uint8_t>& v, uint16_t x) {
  v.push_back(static_cast<uint8_t>(x >> 8));
  v.push_back(static_cast<uint8_t>(x));
}
void put32(std::vector<uint8_t>& v, uint32_t x) {
  put16(v, static_cast<uint16_t>(x >> 16));
  put16(v, static_cast<uint16_t>(x));
}
void put64(std::vector<uint8_t>& v, uint64_t x) {
  put32(v, static_cast<uint32_t>(x >> 32));
  put32(v, static_cast<uint32_t>(x));
}
uint16_t get16(const uint8_t* p) { return static_cast<uint16_t>(p[0] << 8 | p[1]); }
uint32_t get32(const uint8_t* p) { return uint32_t(get16(p)) << 16 | get16(p + 2); }


bool sameSender(const sockaddr_in& a, const sockaddr_in& b) {
  return a.sin_addr.s_addr == b.sin_addr.s_addr && a.sin_port == b.sin_port;
}

int bindUdp(in_addr_t address, uint16_t port, bool reuse) {
  int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return -1;
  int one = 1;
  if (reuse) ::setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  ::setsockopt(fd, SOL_SOCKET, SO_BROADCAST, &one, sizeof one);
  sockaddr_in at{};
  at.sin_family = AF_INET;
  at.sin_port = htons(port);
  at.sin_addr.s_addr = address;
  if (::bind(fd, reinterpret_cast<sockaddr*>(&at), sizeof at) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

// The broadcast address of the interface that holds `address` (lo has none of
// its own: computed from the netmask), in network order; 0 if not found.
in_addr_t subnetBroadcast(in_addr_t address) {
  ifaddrs* list = nullptr;
  if (getifaddrs(&list) != 0) return 0;
  in_addr_t out = 0;
  for (ifaddrs* i = list; i; i = i->ifa_next)
    if (i->ifa_addr && i->ifa_netmask && i->ifa_addr->sa_family == AF_INET &&
        reinterpret_cast<sockaddr_in*>(i->ifa_addr)->sin_addr.s_addr == address)
      out = address | ~reinterpret_cast<sockaddr_in*>(i->ifa_netmask)->sin_addr.s_addr;
  freeifaddrs(list);
  return out;
}

}  // namespace

struct GvDevice::Impl {
  // One frame as sent, kept for resend requests.
  struct SentFrame {
    uint16_t blockId = 0;
    uint16_t payloadType = kPayloadImage;
    uint64_t timestamp = 0;
    uint32_t pixelFormat = 0, width = 0, height = 0, x = 0, y = 0;
    uint32_t dataPerPacket = 0;
    std::vector<uint8_t> payload;  // image, then the chunks
    sockaddr_in dest{};
    uint32_t payloadPackets() const {
      return static_cast<uint32_t>((payload.size() + dataPerPacket - 1) / dataPerPacket);
    }
  };

  int gvcpFd = -1, broadcastFd = -1, subnetFd = -1, streamFd = -1;
  std::thread control, stream;
  sockaddr_in controller{};
  bool hasController = false;
  Clock::time_point controllerSeen;
  std::mutex historyMutex;
  std::deque<std::shared_ptr<const SentFrame>> history;  // oldest first; the frame being sent is the newest
  size_t historyBytes = 0;
  std::mutex rngMutex;
  std::mt19937_64 rng;
  std::mutex wakeMutex;
  std::condition_variable wakeCv;
  bool woken = false;
  std::atomic<int64_t> framesSent{0}, packetsSent{0}, packetsDropped{0}, resendRequests{0}, packetsResent{0},
      packetsUnavailable{0}, writesRefused{0};

  ~Impl() {
    for (int fd : {gvcpFd, broadcastFd, subnetFd, streamFd})
      if (fd >= 0) ::close(fd);
  }

  bool dropped(double ratio) {
    if (ratio <= 0) return false;
    std::lock_guard<std::mutex> lock(rngMutex);
    if (std::uniform_real_distribution<double>(0, 1)(rng) >= ratio) return false;
    ++packetsDropped;
    return true;
  }

  // Packet `id` of a frame: 0 the leader, 1..N the payload, N + 1 the trailer.
  static bool packetOf(const SentFrame& f, uint32_t id, uint16_t status, std::vector<uint8_t>& out) {
    out.clear();
    const uint32_t n = f.payloadPackets();
    if (id > n + 1) return false;
    const uint8_t format = id == 0 ? kFormatLeader : id == n + 1 ? kFormatTrailer : kFormatPayload;
    put16(out, status);
    put16(out, f.blockId);
    put32(out, uint32_t(format) << 24 | (id & 0xffffff));
    if (format == kFormatLeader) {
      put16(out, 0);
      put16(out, f.payloadType);
      put64(out, f.timestamp);
      put32(out, f.pixelFormat);
      put32(out, f.width);
      put32(out, f.height);
      put32(out, f.x);
      put32(out, f.y);
      put16(out, 0);  // x padding
      put16(out, 0);  // y padding
    } else if (format == kFormatTrailer) {
      put32(out, f.payloadType);
      put32(out, f.height);
    } else {
      const size_t at = size_t(id - 1) * f.dataPerPacket;
      const size_t size = std::min<size_t>(f.dataPerPacket, f.payload.size() - at);
      out.insert(out.end(), f.payload.begin() + static_cast<std::ptrdiff_t>(at),
                 f.payload.begin() + static_cast<std::ptrdiff_t>(at + size));
    }
    return true;
  }

  void send(const std::vector<uint8_t>& packet, const sockaddr_in& dest) {
    ::sendto(streamFd, packet.data(), packet.size(), 0, reinterpret_cast<const sockaddr*>(&dest), sizeof dest);
  }
};

Expected<std::unique_ptr<GvDevice>> GvDevice::create(const GvDeviceOptions& options) {
  in_addr address{};
  if (inet_pton(AF_INET, options.address.c_str(), &address) != 1)
    return invalidArgument("\"" + options.address + "\" is not an IPv4 address");
  if (!(options.lostPacketRatio >= 0 && options.lostPacketRatio <= 1))
    return invalidArgument("lost packet ratio " + std::to_string(options.lostPacketRatio) + ": 0 to 1");
  std::unique_ptr<GvDevice> self(new GvDevice());
  self->options_ = options;
  self->impl_ = std::make_unique<Impl>();
  Impl& d = *self->impl_;
  d.rng.seed(options.lossSeed);
  // Control on the address itself (no SO_REUSEADDR: a second camera on the
  // address fails here), discovery broadcasts beside it.
  d.gvcpFd = bindUdp(address.s_addr, kGvcpPort, false);
  if (d.gvcpFd < 0)
    return unavailable("cannot serve GVCP on " + options.address + ":" + std::to_string(kGvcpPort) + ": " +
                       std::strerror(errno) + " (is another camera there? one camera per address)");
  d.broadcastFd = bindUdp(INADDR_BROADCAST, kGvcpPort, true);
  if (in_addr_t b = subnetBroadcast(address.s_addr); b != 0 && b != INADDR_BROADCAST && b != address.s_addr)
    d.subnetFd = bindUdp(b, kGvcpPort, true);
  d.streamFd = bindUdp(address.s_addr, 0, false);
  if (d.streamFd < 0) return ioError(std::string("cannot open the stream socket: ") + std::strerror(errno));
  int sendBuffer = 8 << 20;
  ::setsockopt(d.streamFd, SOL_SOCKET, SO_SNDBUF, &sendBuffer, sizeof sendBuffer);

  ArvFakeCamera* fake = arv_fake_camera_new_full(options.serial.c_str(), options.genicamXmlPath.c_str());
  if (!fake) return internalError("Aravis cannot build the register model from " + options.genicamXmlPath);
  self->fake_ = fake;
  GInetAddress* inet = g_inet_address_new_from_string(options.address.c_str());
  arv_fake_camera_set_inet_address(fake, inet);
  g_object_unref(inet);
  fake_registers::write(fake, kRegCapability,
         kCapabilityWriteMem | (options.answerResend ? kCapabilityPacketResend : 0u));
  fake_registers::write(fake, kRegCcp, 0);
  return self;
}

GvDevice::~GvDevice() {
  running_ = false;
  if (impl_) {
    wake();
    if (impl_->control.joinable()) impl_->control.join();
    if (impl_->stream.joinable()) impl_->stream.join();
  }
  impl_.reset();  // closes the sockets
  if (fake_) g_object_unref(static_cast<ArvFakeCamera*>(fake_));
}

Status GvDevice::start() {
  if (running_) return internalError("GvDevice::start twice");
  running_ = true;
  impl_->control = std::thread([this] { controlLoop(); });
  impl_->stream = std::thread([this] { streamLoop(); });
  return Status::ok();
}

void GvDevice::wake() {
  {
    std::lock_guard<std::mutex> lock(impl_->wakeMutex);
    impl_->woken = true;
  }
  impl_->wakeCv.notify_all();
}

GvDeviceStats GvDevice::stats() const {
  GvDeviceStats s;
  s.framesSent = impl_->framesSent;
  s.packetsSent = impl_->packetsSent;
  s.packetsDropped = impl_->packetsDropped;
  s.resendRequests = impl_->resendRequests;
  s.packetsResent = impl_->packetsResent;
  s.packetsUnavailable = impl_->packetsUnavailable;
  s.writesRefused = impl_->writesRefused;
  return s;
}

void GvDevice::controlLoop() {
  Impl& d = *impl_;
  std::vector<pollfd> fds;
  for (int fd : {d.gvcpFd, d.broadcastFd, d.subnetFd})
    if (fd >= 0) fds.push_back({fd, POLLIN, 0});
  std::vector<uint8_t> ack, packet;
  uint8_t in[2048];
  while (running_) {
    // The controller's heartbeat: control lapses when it has been silent too long.
    if (d.hasController) {
      const auto timeout = std::chrono::milliseconds(std::max<guint32>(fake_registers::read(fake_, kRegHeartbeatMs), 500));
      if (Clock::now() - d.controllerSeen > timeout) {
        BM_LOG(Sim, Info) << "camera " << options_.serial << ": control lapsed (no heartbeat for " << timeout.count()
                          << " ms)";
        d.hasController = false;
        fake_registers::write(fake_, kRegCcp, 0);
      }
    }
    if (::poll(fds.data(), fds.size(), 20) <= 0) continue;
    for (const pollfd& p : fds) {
      if (!(p.revents & POLLIN)) continue;
      sockaddr_in from{};
      socklen_t fromLen = sizeof from;
      const ssize_t got = ::recvfrom(p.fd, in, sizeof in, MSG_DONTWAIT, reinterpret_cast<sockaddr*>(&from), &fromLen);
      if (got < 8 || in[0] != kGvcpKey) continue;
      const uint8_t flags = in[1];
      const uint16_t cmd = get16(in + 2), id = get16(in + 6);
      const size_t bodyLen = std::min<size_t>(get16(in + 4), static_cast<size_t>(got) - 8);
      const uint8_t* body = in + 8;
      const bool fromController = d.hasController && sameSender(from, d.controller);
      if (fromController) d.controllerSeen = Clock::now();
      const bool mayWrite = !d.hasController || fromController;
      auto reply = [&](uint16_t status, uint16_t ackCode, const std::vector<uint8_t>& data) {
        ack.clear();
        put16(ack, status);
        put16(ack, ackCode);
        put16(ack, static_cast<uint16_t>(data.size()));
        put16(ack, id);
        ack.insert(ack.end(), data.begin(), data.end());
        ::sendto(d.gvcpFd, ack.data(), ack.size(), 0, reinterpret_cast<sockaddr*>(&from), sizeof from);
      };
      std::vector<uint8_t> data;
      switch (cmd) {
        case kDiscoveryCmd: {
          data.resize(kDiscoveryBytes);
          arv_fake_camera_read_memory(static_cast<ArvFakeCamera*>(fake_), 0, kDiscoveryBytes, data.data());
          reply(0, kDiscoveryCmd + 1, data);
          break;
        }
        case kReadRegCmd: {
          for (size_t k = 0; k + 4 <= bodyLen; k += 4) put32(data, fake_registers::read(fake_, get32(body + k)));
          reply(0, kReadRegCmd + 1, data);
          break;
        }
        case kWriteRegCmd: {
          if (!mayWrite) {
            ++d.writesRefused;
            reply(kErrAccessDenied, kWriteRegCmd + 1, {});
            break;
          }
          uint32_t written = 0;
          for (size_t k = 0; k + 8 <= bodyLen; k += 8, ++written) fake_registers::write(fake_, get32(body + k), get32(body + k + 4));
          put32(data, written);
          reply(0, kWriteRegCmd + 1, data);
          break;
        }
        case kReadMemCmd: {
          if (bodyLen < 8) {
            reply(kErrInvalidParameter, kReadMemCmd + 1, {});
            break;
          }
          const uint32_t address = get32(body), size = get32(body + 4) & 0xffff;
          if (size > kMaxMemBlock) {
            reply(kErrInvalidParameter, kReadMemCmd + 1, {});
            break;
          }
          put32(data, address);
          data.resize(4 + size);
          arv_fake_camera_read_memory(static_cast<ArvFakeCamera*>(fake_), address, size, data.data() + 4);
          reply(0, kReadMemCmd + 1, data);
          break;
        }
        case kWriteMemCmd: {
          if (!mayWrite) {
            ++d.writesRefused;
            reply(kErrAccessDenied, kWriteMemCmd + 1, {});
            break;
          }
          if (bodyLen < 4 || bodyLen - 4 > kMaxMemBlock) {
            reply(kErrInvalidParameter, kWriteMemCmd + 1, {});
            break;
          }
          arv_fake_camera_write_memory(static_cast<ArvFakeCamera*>(fake_), get32(body),
                                       static_cast<guint32>(bodyLen - 4), body + 4);
          put32(data, static_cast<uint32_t>(bodyLen - 4) & 0xffff);
          reply(0, kWriteMemCmd + 1, data);
          break;
        }
        case kPacketResendCmd: {
          // Sent from the host's stream socket; no ack (none is asked for). The
          // packets go back to the frame's stream destination.
          if (!options_.answerResend) break;
          const bool extended = flags & kFlagExtendedIds;
          if (bodyLen < (extended ? 20u : 12u)) break;
          ++d.resendRequests;
          const uint16_t block = extended ? static_cast<uint16_t>(get32(body + 16)) : static_cast<uint16_t>(get32(body));
          const uint32_t first = get32(body + 4) & 0xffffff, last = get32(body + 8) & 0xffffff;
          std::shared_ptr<const Impl::SentFrame> frame;
          {
            std::lock_guard<std::mutex> lock(d.historyMutex);
            for (const auto& f : d.history)
              if (f->blockId == block) frame = f;
            if (!frame) {
              // Older than the history holds: say so, as a camera does, so that
              // the host stops asking for this frame.
              ++d.packetsUnavailable;
              packet.clear();
              put16(packet, kStatusPacketUnavailable);
              put16(packet, block);
              put32(packet, uint32_t(kFormatPayload) << 24 | first);
              if (!d.history.empty()) d.send(packet, d.history.back()->dest);
              break;
            }
          }
          for (uint32_t pid = first; pid <= last && pid <= frame->payloadPackets() + 1; ++pid) {
            if (!Impl::packetOf(*frame, pid, kStatusResend, packet)) break;
            if (d.dropped(options_.lostPacketRatio)) continue;
            d.send(packet, frame->dest);
            ++d.packetsResent;
          }
          break;
        }
        default:
          if (flags & kFlagAckRequired) reply(kErrNotImplemented, static_cast<uint16_t>(cmd + 1), {});
          break;
      }
      // Control channel privilege: the first host to write CCP takes control; it
      // ends when that host clears CCP (or its heartbeat lapses, above).
      const guint32 ccp = fake_registers::read(fake_, kRegCcp);
      if (!d.hasController && ccp != 0) {
        d.hasController = true;
        d.controller = from;
        d.controllerSeen = Clock::now();
      } else if (d.hasController && ccp == 0) {
        d.hasController = false;
      }
    }
  }
}

void GvDevice::streamLoop() {
  Impl& d = *impl_;
  auto* fake = static_cast<ArvFakeCamera*>(fake_);
  ArvBuffer* buffer = nullptr;
  size_t bufferSize = 0;
  uint64_t frameCounter = 0;
  bool acquiring = false;
  Clock::time_point nextFreeRun;
  GvChunkValues previousChunk{};
  bool havePrevious = false;
  std::vector<uint8_t> packet;
  auto waitFor = [&](Clock::duration most) {
    std::unique_lock<std::mutex> lock(d.wakeMutex);
    d.wakeCv.wait_for(lock, most, [&] { return d.woken || !running_; });
    d.woken = false;
  };
  while (running_) {
    const guint32 port = fake_registers::read(fake_, kRegStreamPort) & 0xffff;
    const bool on = fake_registers::read(fake_, kEngineAcquisition) != 0 && fake_registers::read(fake_, kRegCcp) != 0 && port != 0;
    if (!on) {
      acquiring = false;
      waitFor(std::chrono::milliseconds(5));
      continue;
    }
    const auto now = Clock::now();
    if (!acquiring) {
      acquiring = true;
      nextFreeRun = now;
    }
    if (fake_registers::read(fake_, kEngineTriggerMode) == 1) {
      // The engine's trigger (set by the camera's trigger input): one frame each.
      if (fake_registers::read(fake_, kEngineTriggerSoftware) != 1) {
        waitFor(std::chrono::milliseconds(2));
        continue;
      }
      fake_registers::write(fake_, kEngineTriggerSoftware, 0);
    } else {
      if (now < nextFreeRun) {
        waitFor(std::min<Clock::duration>(nextFreeRun - now, std::chrono::milliseconds(5)));
        continue;
      }
      const auto period = std::chrono::microseconds(std::max<guint32>(fake_registers::read(fake_, kEngineFramePeriodUs), 100));
      nextFreeRun += period;
      if (nextFreeRun < now) nextFreeRun = now + period;  // late: keep the period, never a burst
    }

    const size_t payload = arv_fake_camera_get_payload(fake);
    if (!buffer || bufferSize < payload) {
      if (buffer) g_object_unref(buffer);
      buffer = arv_buffer_new_allocate(payload);
      bufferSize = payload;
    }
    guint32 packetSize = 0;
    arv_fake_camera_fill_buffer(fake, buffer, &packetSize);
    if (arv_buffer_get_status(buffer) != ARV_BUFFER_STATUS_SUCCESS) {
      BM_LOG(Sim, Warn) << "camera " << options_.serial << ": the engine could not fill a frame";
      continue;
    }
    Impl::SentFrame f;
    f.width = static_cast<uint32_t>(arv_buffer_get_image_width(buffer));
    f.height = static_cast<uint32_t>(arv_buffer_get_image_height(buffer));
    f.x = static_cast<uint32_t>(arv_buffer_get_image_x(buffer));
    f.y = static_cast<uint32_t>(arv_buffer_get_image_y(buffer));
    f.pixelFormat = arv_buffer_get_image_pixel_format(buffer);
    f.timestamp = arv_buffer_get_timestamp(buffer);
    const size_t imageBytes = size_t(f.width) * f.height * ARV_PIXEL_FORMAT_BIT_PER_PIXEL(f.pixelFormat) / 8;
    size_t ignored = 0;
    const auto* pixels = static_cast<const uint8_t*>(arv_buffer_get_data(buffer, &ignored));
    if (!pixels || imageBytes > bufferSize) continue;
    f.payload.assign(pixels, pixels + imageBytes);

    ++frameCounter;
    f.blockId = static_cast<uint16_t>((frameCounter - 1) % 65535 + 1);  // 16-bit ids skip 0
    if (fake_registers::read(fake_, kRegChunkMode) != 0) {
      // Each chunk: its data, then its id and length (big-endian), as GenICam's
      // chunk layout is walked back from the end of the payload.
      GvChunkValues now = chunkSource_ ? chunkSource_() : GvChunkValues{};
      if (now.timestampNs == 0) now.timestampNs = f.timestamp;
      const GvChunkValues sent = options_.chunkLagFrames > 0 && havePrevious ? previousChunk : now;
      const uint64_t sentFrameId = options_.chunkLagFrames > 0 && havePrevious ? frameCounter - 1 : frameCounter;
      previousChunk = now;
      havePrevious = true;
      f.payloadType = kPayloadImageWithChunks;
      for (int s = 0; s < 4; ++s) {
        if (fake_registers::read(fake_, kRegChunkEnable0 + 4 * static_cast<guint32>(s)) == 0) continue;
        const size_t before = f.payload.size();
        if (s == 0) {
          uint64_t bits;
          std::memcpy(&bits, &sent.exposureUs, sizeof bits);
          put64(f.payload, bits);
        } else if (s == 1) {
          put64(f.payload, sent.timestampNs);
        } else if (s == 2) {
          put64(f.payload, sentFrameId);
        } else {
          const float gain = static_cast<float>(sent.gainDb);
          uint32_t bits;
          std::memcpy(&bits, &gain, sizeof bits);
          put32(f.payload, bits);
        }
        const auto length = static_cast<uint32_t>(f.payload.size() - before);
        put32(f.payload, kChunkIds[s]);
        put32(f.payload, length);
      }
    }
    f.dataPerPacket = std::max<uint32_t>((fake_registers::read(fake_, kRegPacketSize) & 0xffff), kIpUdpGvspOverhead + 64) -
                      kIpUdpGvspOverhead;
    f.dest.sin_family = AF_INET;
    f.dest.sin_port = htons(static_cast<uint16_t>(port));
    arv_fake_camera_read_memory(fake, kRegStreamAddress, 4, &f.dest.sin_addr.s_addr);  // network order

    // Into the history before its first packet: a resend request for it can
    // come while it is still being sent.
    auto sent = std::make_shared<const Impl::SentFrame>(std::move(f));
    if (options_.answerResend) {
      std::lock_guard<std::mutex> lock(d.historyMutex);
      d.historyBytes += sent->payload.size();
      d.history.push_back(sent);
      while (d.history.size() > 2 &&
             (d.history.size() > static_cast<size_t>(std::max(2, options_.historyFrames)) ||
              d.historyBytes > kHistoryBytes)) {
        d.historyBytes -= d.history.front()->payload.size();
        d.history.pop_front();
      }
    }
    const uint32_t last = sent->payloadPackets() + 1;
    for (uint32_t pid = 0; pid <= last; ++pid) {
      Impl::packetOf(*sent, pid, kStatusOk, packet);
      ++d.packetsSent;
      if (d.dropped(options_.lostPacketRatio)) continue;
      d.send(packet, sent->dest);
    }
    ++d.framesSent;
  }
  if (buffer) g_object_unref(buffer);
}

}  // namespace blurmatch::hwsim

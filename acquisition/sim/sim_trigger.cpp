// The "sim" trigger backend: the simulated GPIO output line. Each edge is one
// UDP datagram on loopback to the simulated camera's Line1 (the wire format of
// wire/trigger_wire.h), so that the trigger path up to the camera is
// the production one but for the kernel's GPIO.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <poll.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <map>
#include <thread>
#include <vector>

#include "acquisition/pulse_trigger.h"
#include "wire/trigger_wire.h"

namespace blurmatch::acquisition {
namespace {

class SimTrigger final : public PulseTrigger {
 public:
  // The strobe line: rising and falling edges of each camera frame's
  // ExposureActive, paired into pulses by the frame they belong to. The wire
  // keeps them in order (wire/trigger_wire.h), so a rising edge read says that
  // every pulse before it is in; each pass that empties the socket is
  // reported (settleStrobes).
  void readStrobes() {
    pollfd p{fd_, POLLIN, 0};
    std::map<int64_t, int64_t> risen;  // frame -> start of exposure
    while (reading_) {
      if (::poll(&p, 1, 10) > 0) {
        unsigned char d[64];
        ssize_t got;
        sockaddr_in from{};
        socklen_t fromLen = sizeof from;
        while ((got = ::recvfrom(fd_, d, sizeof d, MSG_DONTWAIT, reinterpret_cast<sockaddr*>(&from), &fromLen)) > 0) {
          fromLen = sizeof from;
          auto e = wire::decodeWireEdge(d, got);
          if (!e || e->line != wire::kStrobeWireLine) continue;
          // The line is wired to one camera's output: another camera's is not on it.
          if (strobeFromSet_ && from.sin_addr.s_addr != strobeFrom_.s_addr) continue;
          if (e->rising) {
            risen[e->index] = e->timestampNs;
            if (risen.size() > 1024) risen.erase(risen.begin());
            strobeRose(e->timestampNs);
          } else if (auto it = risen.find(e->index); it != risen.end()) {
            addStrobe({it->second, e->timestampNs - it->second});
            risen.erase(it);
          }
        }
      }
      strobeInputDrained();
    }
  }
  static Expected<std::unique_ptr<TriggerBackend>> create(const TriggerOptions& o) {
    auto t = std::unique_ptr<SimTrigger>(new SimTrigger());
    const uint16_t port = static_cast<uint16_t>(o.simPort > 0 ? o.simPort : wire::kTriggerWirePort);
    std::vector<std::string> addresses{o.simAddress};
    addresses.insert(addresses.end(), o.simMoreAddresses.begin(), o.simMoreAddresses.end());
    t->label_ = "sim trigger ->";
    for (const auto& a : addresses) {
      sockaddr_in to{};
      to.sin_family = AF_INET;
      to.sin_port = htons(port);
      if (inet_pton(AF_INET, a.c_str(), &to.sin_addr) != 1)
        return invalidArgument("sim trigger: \"" + a + "\" is not an IPv4 address");
      t->to_.push_back(to);
      t->label_ += " " + a + ":" + std::to_string(port);
    }
    t->fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    if (t->fd_ < 0) return ioError(std::string("sim trigger: cannot make a UDP socket: ") + std::strerror(errno));
    if (o.strobeLine) {
      // The simulated cameras send their strobe (ExposureActive) back to this
      // socket: bound now, so that it has its port before the first edge.
      sockaddr_in any{};
      any.sin_family = AF_INET;
      if (::bind(t->fd_, reinterpret_cast<sockaddr*>(&any), sizeof any) != 0)
        return ioError(std::string("sim trigger: cannot bind the strobe input: ") + std::strerror(errno));
      if (!o.simStrobeFrom.empty()) {
        if (inet_pton(AF_INET, o.simStrobeFrom.c_str(), &t->strobeFrom_) != 1)
          return invalidArgument("sim trigger: strobe camera \"" + o.simStrobeFrom + "\" is not an IPv4 address");
        t->strobeFromSet_ = true;
      }
      t->setReadsStrobes();
      t->reading_ = true;
      t->reader_ = std::thread([p = t.get()] { p->readStrobes(); });
      t->label_ += " (strobe in)";
    }
    return std::unique_ptr<TriggerBackend>(std::move(t));
  }
  ~SimTrigger() override {
    stopPulses();
    reading_ = false;
    if (reader_.joinable()) reader_.join();
    if (fd_ >= 0) ::close(fd_);
  }
  std::string name() const override { return label_; }

 protected:
  // The simulated wire is an ideal pulse generator: each edge at its deadline.
  // A simulated camera serving a scene shows the scene's frame k on edge k, so
  // its world moves on the schedule; stamping the pulse thread's wake-up
  // instead would put the thread's lateness on a loaded machine into every
  // frame's timestamp, and into the speeds fitted from them.
  bool edgesAtTheirDeadlines() const override { return true; }
  Status setLevel(bool high, int64_t edgeIndex, int64_t timestampNs) override {
    unsigned char d[wire::kTriggerWireDatagramSize];
    wire::encodeWireEdge({high, 1, edgeIndex, timestampNs}, d);
    // A datagram to a port nobody listens on is not an error on an unconnected
    // socket: like a wire to an unplugged camera.
    for (const sockaddr_in& to : to_)
      if (::sendto(fd_, d, sizeof d, 0, reinterpret_cast<const sockaddr*>(&to), sizeof to) < 0 && errno != ECONNREFUSED)
        return ioError(std::string("cannot send the edge: ") + std::strerror(errno));
    return Status::ok();
  }

 private:
  SimTrigger() = default;
  int fd_ = -1;
  std::vector<sockaddr_in> to_;  // every camera on the wire
  in_addr strobeFrom_{};         // the camera wired to the strobe line
  bool strobeFromSet_ = false;
  std::atomic<bool> reading_{false};
  std::thread reader_;
  std::string label_;
};

}  // namespace

Expected<std::unique_ptr<TriggerBackend>> createSimTrigger(const TriggerOptions& options) {
  return SimTrigger::create(options);
}

}  // namespace blurmatch::acquisition

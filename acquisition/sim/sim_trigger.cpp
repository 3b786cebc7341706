// The "sim" trigger backend: the simulated GPIO output line. Each edge is one
// UDP datagram on loopback to the simulated camera's Line1 (the wire format of
// hw_sim/camera/trigger_wire.h), so that the trigger path up to the camera is
// the production one but for the kernel's GPIO.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "acquisition/pulse_trigger.h"
#include "hw_sim/camera/trigger_wire.h"

namespace blurmatch::acquisition {
namespace {

class SimTrigger final : public PulseTrigger {
 public:
  static Expected<std::unique_ptr<TriggerBackend>> create(const TriggerOptions& o) {
    auto t = std::unique_ptr<SimTrigger>(new SimTrigger());
    t->to_.sin_family = AF_INET;
    t->to_.sin_port = htons(static_cast<uint16_t>(o.simPort > 0 ? o.simPort : hwsim::kTriggerWirePort));
    if (inet_pton(AF_INET, o.simAddress.c_str(), &t->to_.sin_addr) != 1)
      return invalidArgument("sim trigger: \"" + o.simAddress + "\" is not an IPv4 address");
    t->fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    if (t->fd_ < 0) return ioError(std::string("sim trigger: cannot make a UDP socket: ") + std::strerror(errno));
    t->label_ = "sim trigger -> " + o.simAddress + ":" + std::to_string(ntohs(t->to_.sin_port));
    return std::unique_ptr<TriggerBackend>(std::move(t));
  }
  ~SimTrigger() override {
    stopPulses();
    if (fd_ >= 0) ::close(fd_);
  }
  std::string name() const override { return label_; }

 protected:
  Status setLevel(bool high, int64_t edgeIndex, int64_t timestampNs) override {
    unsigned char d[hwsim::kTriggerWireDatagramSize];
    hwsim::encodeWireEdge({high, 1, edgeIndex, timestampNs}, d);
    // A datagram to a port nobody listens on is not an error on an unconnected
    // socket: like a wire to an unplugged camera.
    if (::sendto(fd_, d, sizeof d, 0, reinterpret_cast<sockaddr*>(&to_), sizeof to_) < 0 && errno != ECONNREFUSED)
      return ioError(std::string("cannot send the edge: ") + std::strerror(errno));
    return Status::ok();
  }

 private:
  SimTrigger() = default;
  int fd_ = -1;
  sockaddr_in to_{};
  std::string label_;
};

}  // namespace

Expected<std::unique_ptr<TriggerBackend>> createSimTrigger(const TriggerOptions& options) {
  return SimTrigger::create(options);
}

}  // namespace blurmatch::acquisition

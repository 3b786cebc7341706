// What cameras and GPIO chips this machine can reach, found at run time.
//
// Backend-neutral: callers never see Aravis or libgpiod types. The Aravis code
// lives in acquisition/aravis/, the libgpiod code in acquisition/gpio/.
#pragma once

#include <string>
#include <vector>

#include "config/status.h"

namespace blurmatch::acquisition {

struct CameraDescriptor {
  std::string deviceId;   // what `--camera` and the rig file's camera.device_id take
  std::string vendor;
  std::string model;
  std::string serial;
  std::string address;    // IP address for GigE Vision, bus path for USB3 Vision
  std::string protocol;   // "GigEVision", "USB3Vision", "Fake"
  std::string interface;  // Aravis interface id ("GigEVision", "USB3Vision", "Fake")
};

struct DiscoveryOptions {
  // Also list Aravis' in-process fake camera ("Fake" interface), off by default
  // as in Aravis, so that a user never picks it by accident.
  bool includeFake = false;
};

// Asks every Aravis interface for its devices (GigE Vision discovery broadcasts
// on every network interface, loopback included). Returns an empty list when
// there is none; an error only if Aravis itself fails.
Expected<std::vector<CameraDescriptor>> listCameras(const DiscoveryOptions& options = {});

// The Aravis library version this binary runs with, e.g. "0.8.26".
std::string aravisVersion();

// The receive buffer a GigE Vision stream asks the kernel for (SO_RCVBUF): a
// frame or two of 1024x768 in flight. The kernel grants at most net.core.rmem_max.
inline constexpr int kStreamSocketBufferBytes = 8 << 20;

struct GpioChipInfo {
  std::string path;   // /dev/gpiochipN
  std::string name;   // the kernel's chip name
  std::string label;  // the driver's label (e.g. "gpio-sim.0-node0", "pinctrl-bcm2711")
  int lineCount = 0;
};

// The GPIO character devices present, opened read-only through libgpiod. An empty
// list where the kernel has none (this is not an error: triggers are then
// unavailable and hardware tests skip).
Expected<std::vector<GpioChipInfo>> listGpioChips();

// The libgpiod version this binary runs with, e.g. "1.6.3".
std::string gpiodVersion();

}  // namespace blurmatch::acquisition

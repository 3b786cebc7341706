// blurmatch doctor: which optional parts of a rig this machine has, found at run time.
#include <arpa/inet.h>
#include <ifaddrs.h>
#include <netinet/in.h>

#include <fstream>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core/version.hpp>

#include "acquisition/camera.h"
#include "acquisition/discovery.h"
#include "apps/verb.h"
#include "render/gl_probe.h"

namespace blurmatch::app {
namespace {

std::optional<long long> readProcNumber(const char* path) {
  std::ifstream in(path);
  long long v = 0;
  if (in >> v) return v;
  return std::nullopt;
}

// The interface whose IPv4 subnet holds `address`, and its MTU.
std::optional<std::pair<std::string, int>> interfaceFor(const std::string& address) {
  in_addr want{};
  if (inet_pton(AF_INET, address.c_str(), &want) != 1) return std::nullopt;
  ifaddrs* list = nullptr;
  if (getifaddrs(&list) != 0) return std::nullopt;
  std::optional<std::pair<std::string, int>> found;
  for (ifaddrs* i = list; i && !found; i = i->ifa_next) {
    if (!i->ifa_addr || !i->ifa_netmask || i->ifa_addr->sa_family != AF_INET) continue;
    const auto a = reinterpret_cast<sockaddr_in*>(i->ifa_addr)->sin_addr.s_addr;
    const auto m = reinterpret_cast<sockaddr_in*>(i->ifa_netmask)->sin_addr.s_addr;
    if ((a & m) != (want.s_addr & m)) continue;
    std::ifstream mtu("/sys/class/net/" + std::string(i->ifa_name) + "/mtu");
    int v = 0;
    if (mtu >> v) found = std::make_pair(std::string(i->ifa_name), v);
  }
  freeifaddrs(list);
  return found;
}

// What a GigE Vision stream needs of the network stack: receive buffers as large as
// the stream asks for, and jumbo frames on a camera's interface. Each finding with
// the command that fixes it.
std::vector<std::string> networkFindings(const std::vector<acquisition::CameraDescriptor>& cameras,
                                         nlohmann::json& report) {
  std::vector<std::string> lines;
  const long long want = acquisition::kStreamSocketBufferBytes;
  const auto rmemMax = readProcNumber("/proc/sys/net/core/rmem_max");
  const auto rmemDefault = readProcNumber("/proc/sys/net/core/rmem_default");
  report["network"]["rmem_max"] = rmemMax ? nlohmann::json(*rmemMax) : nlohmann::json();
  report["network"]["rmem_default"] = rmemDefault ? nlohmann::json(*rmemDefault) : nlohmann::json();
  report["network"]["stream_asks"] = want;
  if (rmemMax && *rmemMax < want)
    lines.push_back("net.core.rmem_max is " + std::to_string(*rmemMax) + " bytes, below the " + std::to_string(want) +
                    " a stream asks for: frames will lose packets at speed. Fix: sudo sysctl -w net.core.rmem_max=" +
                    std::to_string(2 * want) + " (and in /etc/sysctl.d/60-gige.conf to keep it)");
  else if (rmemMax)
    lines.push_back("net.core.rmem_max " + std::to_string(*rmemMax) + " bytes: enough for a stream's " +
                    std::to_string(want));
  if (rmemDefault && *rmemDefault < want / 4)
    lines.push_back("net.core.rmem_default is " + std::to_string(*rmemDefault) +
                    " bytes: tools that do not ask (arv-viewer) lose packets. Fix: sudo sysctl -w "
                    "net.core.rmem_default=" + std::to_string(want));
  report["network"]["interfaces"] = nlohmann::json::array();
  for (const auto& c : cameras) {
    auto iface = interfaceFor(c.address);
    if (!iface) continue;
    report["network"]["interfaces"].push_back({{"camera", c.deviceId}, {"interface", iface->first}, {"mtu", iface->second}});
    if (iface->first == "lo") continue;  // loopback: 65536
    if (iface->second < 9000)
      lines.push_back(c.deviceId + " is on " + iface->first + " with MTU " + std::to_string(iface->second) +
                      ": a GigE camera sends up to 9000-byte packets (jumbo frames) when the path takes them. Fix: "
                      "sudo ip link set " + iface->first + " mtu 9000, then camera.packet_size: 8972 (or leave 0: "
                      "Aravis negotiates what the path takes)");
    else
      lines.push_back(c.deviceId + " on " + iface->first + ", MTU " + std::to_string(iface->second) +
                      ": jumbo frames possible");
  }
  return lines;
}

class DoctorVerb : public Verb {
 public:
  std::string name() const override { return "doctor"; }
  std::string summary() const override { return "Check what this machine offers: cameras, GPIO, OpenGL"; }
  int order() const override { return 90; }
  void configure(CLI::App& cmd) override {
    cmd.description(
        "Reports the parts a rig needs and whether this machine has them, with the reason when not:\n"
        "GenICam cameras (Aravis), GPIO chips for hardware triggers (libgpiod), an OpenGL 3.3 context\n"
        "for live compositing (GLFW; offline compositing falls back to the CPU), and the network stack\n"
        "a GigE stream needs (socket receive buffers against what the stream asks for, the MTU of\n"
        "each camera's interface), with the command that fixes each. Exit 0 whatever is\n"
        "missing: missing parts are found at run time, not build time.\n"
        "Example: blurmatch doctor --json");
    cmd.add_flag("--json", json_, "Print JSON");
  }
  int run() override {
    nlohmann::json report;
    report["versions"] = {{"aravis", acquisition::aravisVersion()},
                          {"libgpiod", acquisition::gpiodVersion()},
                          {"opencv", CV_VERSION}};
    auto cameras = acquisition::listCameras();
    // Each camera's clock: IEEE 1588 (PTP) where it has GevIEEE1588 / PtpEnable,
    // so that a lab knows whether its timestamps are the grandmaster's time.
    std::vector<std::string> clockOf;
    if (cameras) {
      report["cameras"] = nlohmann::json::array();
      report["camera_clocks"] = nlohmann::json::array();
      for (const auto& c : *cameras) {
        report["cameras"].push_back(c.deviceId + " (" + c.address + ")");
        std::string clock;
        nlohmann::json ptp;
        auto cam = acquisition::openCamera("aravis", c.deviceId);
        auto settings = cam ? (*cam)->settings() : Expected<acquisition::CameraSettings>(cam.status());
        if (!settings) {
          clock = "clock not read (" + settings.status().message() + ")";
        } else if (!settings->ptpEnabled) {
          clock = "no IEEE 1588 (PTP): timestamps on the camera's own clock (capture maps it to the host's)";
        } else {
          ptp = {{"enabled", *settings->ptpEnabled}, {"status", settings->ptpStatus}};
          clock = *settings->ptpEnabled
                      ? "PTP on" + (settings->ptpStatus.empty() ? std::string() : ", " + settings->ptpStatus)
                      : "PTP off: the camera has IEEE 1588; turn it on (GevIEEE1588 / PtpEnable) for timestamps "
                        "on the grandmaster's time";
        }
        clockOf.push_back(clock);
        report["camera_clocks"].push_back({{"camera", c.deviceId}, {"ptp", ptp}, {"reading", clock}});
      }
    } else {
      report["cameras_error"] = cameras.status().message();
    }
    auto chips = acquisition::listGpioChips();
    if (chips) {
      report["gpio_chips"] = nlohmann::json::array();
      for (const auto& c : *chips)
        report["gpio_chips"].push_back(c.path + " " + c.name + " [" + c.label + "] " + std::to_string(c.lineCount) +
                                       " lines");
    } else {
      report["gpio_error"] = chips.status().message();
    }
    auto gl = render::probeOpenGl();
    if (gl) {
      report["opengl"] = {{"vendor", gl->vendor}, {"renderer", gl->renderer}, {"version", gl->version}};
    } else {
      report["opengl_error"] = gl.status().message();
    }
    const std::vector<std::string> network =
        networkFindings(cameras ? *cameras : std::vector<acquisition::CameraDescriptor>{}, report);
    if (json_) {
      std::cout << report.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) << "\n";
      return kExitOk;
    }
    std::cout << "blurmatch doctor\n";
    std::cout << "  libraries   Aravis " << acquisition::aravisVersion() << ", libgpiod " << acquisition::gpiodVersion()
              << ", OpenCV " << CV_VERSION << "\n";
    if (!cameras) {
      std::cout << "  cameras     error: " << cameras.status().message() << "\n";
    } else if (cameras->empty()) {
      std::cout << "  cameras     none found (a simulated one: `arv-fake-gv-camera-0.8 -i 127.0.0.1`)\n";
    } else {
      for (size_t i = 0; i < cameras->size(); ++i)
        std::cout << "  camera      " << (*cameras)[i].deviceId << " at " << (*cameras)[i].address << "; "
                  << clockOf[i] << "\n";
    }
    if (!chips) {
      std::cout << "  gpio        error: " << chips.status().message() << "\n";
    } else if (chips->empty()) {
      std::cout << "  gpio        no /dev/gpiochip*: hardware triggers unavailable (free run or the simulated "
                   "trigger only; hardware tests skip)\n";
    } else {
      for (const auto& c : *chips)
        std::cout << "  gpio        " << c.path << " " << c.name << " [" << c.label << "], " << c.lineCount
                  << " lines\n";
    }
    if (gl) {
      std::cout << "  opengl      " << gl->version << " on " << gl->renderer << "\n";
    } else {
      std::cout << "  opengl      unavailable: " << gl.status().message() << "\n";
    }
    for (const auto& line : network) std::cout << "  network     " << line << "\n";
    return kExitOk;
  }

 private:
  bool json_ = false;
};

BLURMATCH_REGISTER_VERB(DoctorVerb)

}  // namespace
}  // namespace blurmatch::app

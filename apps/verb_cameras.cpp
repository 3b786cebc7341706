// blurmatch cameras: the GenICam cameras this machine can reach.
#include <iomanip>
#include <iostream>

#include <nlohmann/json.hpp>

#include "acquisition/discovery.h"
#include "apps/verb.h"

namespace blurmatch::app {
namespace {

class CamerasVerb : public Verb {
 public:
  std::string name() const override { return "cameras"; }
  std::string summary() const override { return "List the GenICam cameras (GigE Vision, USB3 Vision) in reach"; }
  int order() const override { return 20; }
  void configure(CLI::App& cmd) override {
    cmd.description(
        "Lists the cameras Aravis finds: GigE Vision cameras answer a discovery broadcast on every\n"
        "network interface (loopback included, so a simulated camera on 127.0.0.2 is listed),\n"
        "USB3 Vision cameras on the USB bus. The DEVICE ID column is what `--camera` and the rig\n"
        "file's camera.device_id take.\n"
        "Example: blurmatch cameras");
    cmd.add_flag("--fake", includeFake_, "Also list Aravis' in-process fake camera");
    cmd.add_flag("--json", json_, "Print JSON instead of a table");
  }
  int run() override {
    acquisition::DiscoveryOptions options;
    options.includeFake = includeFake_;
    auto cameras = acquisition::listCameras(options);
    if (!cameras) return reportError(name(), cameras.status());
    if (json_) {
      nlohmann::json out = nlohmann::json::array();
      for (const auto& c : *cameras)
        out.push_back({{"device_id", c.deviceId}, {"vendor", c.vendor}, {"model", c.model}, {"serial", c.serial},
                       {"address", c.address}, {"protocol", c.protocol}});
      std::cout << out.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) << "\n";
      return kExitOk;
    }
    if (cameras->empty()) {
      std::cout << "No camera found (Aravis " << acquisition::aravisVersion() << ").\n"
                << "  GigE Vision: is the camera powered, on this subnet, and not blocked by a firewall (UDP 3956)?\n"
                << "  Simulated:   start one with `blurmatch sim-camera` or `arv-fake-gv-camera-0.8 -i 127.0.0.1`.\n";
      return kExitOk;
    }
    std::cout << std::left << std::setw(34) << "DEVICE ID" << std::setw(12) << "PROTOCOL" << std::setw(18)
              << "ADDRESS" << "VENDOR / MODEL / SERIAL\n";
    for (const auto& c : *cameras)
      std::cout << std::setw(34) << c.deviceId << std::setw(12) << c.protocol << std::setw(18) << c.address << c.vendor
                << " / " << c.model << " / " << c.serial << "\n";
    return kExitOk;
  }

 private:
  bool includeFake_ = false;
  bool json_ = false;
};

BLURMATCH_REGISTER_VERB(CamerasVerb)

}  // namespace
}  // namespace blurmatch::app

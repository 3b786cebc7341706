// blurmatch doctor: which optional parts of a rig this machine has, found at run time.
#include <iostream>

#include <nlohmann/json.hpp>
#include <opencv2/core/version.hpp>

#include "acquisition/discovery.h"
#include "apps/verb.h"
#include "render/gl_probe.h"

namespace blurmatch::app {
namespace {

class DoctorVerb : public Verb {
 public:
  std::string name() const override { return "doctor"; }
  std::string summary() const override { return "Check what this machine offers: cameras, GPIO, OpenGL"; }
  int order() const override { return 90; }
  void configure(CLI::App& cmd) override {
    cmd.description(
        "Reports the parts a rig needs and whether this machine has them, with the reason when not:\n"
        "GenICam cameras (Aravis), GPIO chips for hardware triggers (libgpiod), an OpenGL 3.3 context\n"
        "for live compositing (GLFW; offline compositing falls back to the CPU). Exit 0 whatever is\n"
        "missing: missing parts are found at run time, not build time.");
    cmd.add_flag("--json", json_, "Print JSON");
  }
  int run() override {
    nlohmann::json report;
    report["versions"] = {{"aravis", acquisition::aravisVersion()},
                          {"libgpiod", acquisition::gpiodVersion()},
                          {"opencv", CV_VERSION}};
    auto cameras = acquisition::listCameras();
    if (cameras) {
      report["cameras"] = nlohmann::json::array();
      for (const auto& c : *cameras) report["cameras"].push_back(c.deviceId + " (" + c.address + ")");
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
      for (const auto& c : *cameras) std::cout << "  camera      " << c.deviceId << " at " << c.address << "\n";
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
    return kExitOk;
  }

 private:
  bool json_ = false;
};

BLURMATCH_REGISTER_VERB(DoctorVerb)

}  // namespace
}  // namespace blurmatch::app

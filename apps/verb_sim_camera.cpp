// blurmatch sim-camera: serve the simulated GigE Vision camera until SIGINT/SIGTERM.

#include <atomic>
#include <chrono>
#include <iostream>
#include <thread>

#include "apps/stop_signal.h"
#include "apps/verb.h"
#include "config/files.h"
#include "config/limits.h"
#include "hw_sim/camera/sim_camera.h"
#include "hw_sim/scene.h"
#include "hw_sim/simulate.h"

namespace blurmatch::app {
namespace {

class SimCameraVerb : public Verb {
 public:
  std::string name() const override { return "sim-camera"; }
  std::string summary() const override { return "Serve a simulated GigE Vision camera (hw_sim frames) on loopback"; }
  int order() const override { return 25; }
  void configure(CLI::App& cmd) override {
    cmd.description(
        "Serves a GigE Vision camera (GVCP and GVSP written in hw_sim, with packet resend and chunk data:\n"
        "ChunkExposureTime, ChunkTimestamp, ChunkFrameID, ChunkGain) with blurmatch's GenICam XML (ExposureTime,\n"
        "Gain, TriggerSource Line1/Software, ...). Its frames are a hw_sim scene rendered once per exposure\n"
        "and cached (exposure changes the motion blur), or a cheap test pattern (--pattern WxH). Line1 is\n"
        "the simulated GPIO wire: the rig's `trigger.backend: sim` fires it. Runs until Ctrl-C / SIGTERM.\n"
        "The address must be an interface address: 127.0.0.1, or an alias added (as root) with\n"
        "`ip addr add 127.0.0.2/8 dev lo`; one camera per address.\n"
        "Example: blurmatch sim-camera --scene config/scenes/default.yaml --address 127.0.0.2 --prerender");
    cmd.add_option("--scene", scene_, "hw_sim scene YAML (default: the embedded default scene)");
    cmd.add_option("--pattern", pattern_, "Serve a WxH test pattern instead of a scene, e.g. 1024x768");
    cmd.add_option("--address", options_.address, "IPv4 address to serve on")->capture_default_str();
    cmd.add_option("--serial", options_.serial, "Serial number (device ID Blurmatch-SimCam-SERIAL)")->capture_default_str();
    cmd.add_option("--lost-packets", options_.lostPacketRatio,
                   "Ratio of GVSP packets dropped on purpose (0..1), resent packets too; the host's resend requests "
                   "recover them")->check(CLI::Range(0.0, 1.0));
    cmd.add_option("--loss-seed", options_.lossSeed, "Which packets are dropped (the same from run to run)")
        ->capture_default_str();
    cmd.add_flag("--no-resend", noResend_, "Behave as a camera without packet resend (requests are not answered)");
    cmd.add_flag("--sequencer", options_.sequencer,
                 "Each frame at its scene frame's exposure_us, as a sequencer camera runs: only the chunk says it");
    cmd.add_flag("--chunk-lag", chunkLag_,
                 "Firmware fault: every frame's chunks carry the values of the frame before (capture reports it)");
    cmd.add_flag("--no-noise", noNoise_, "Render the scene without sensor noise");
    cmd.add_flag("--force", force_, "Serve a scene whose frames are beyond the rendering cost bound (60 s of CPU a frame)");
    cmd.add_flag("--prerender", prerender_, "Render every frame at the native exposure before serving");
    cmd.add_option("--prerender-exposure", options_.prerenderExposuresUs,
                   "Also render every frame at these exposures (us) before serving");
  }
  int run() override {
    std::unique_ptr<hwsim::FrameSource> source;
    if (!pattern_.empty()) {
      int w = 0, h = 0;
      if (std::sscanf(pattern_.c_str(), "%dx%d", &w, &h) != 2 || w <= 0 || h <= 0 || w > 4096 || h > 4096)
        return reportError(name(), invalidArgument("--pattern " + pattern_ + ": expected WxH, e.g. 1024x768"));
      source = std::make_unique<hwsim::PatternFrameSource>(w, h);
    } else {
      std::string text;
      std::string where = scene_.empty() ? "default scene" : scene_;
      if (scene_.empty()) {
        text = std::string(hwsim::defaultSceneYaml());
      } else {
        auto t = readFile(scene_, limits::kYamlBytes);
        if (!t) return reportError(name(), t.status());
        text = *t;
      }
      auto scene = hwsim::parseScene(text, where);
      if (!scene) return reportError(name(), scene.status());
      if (Status c = hwsim::checkFrameCosts(*scene, force_); !c.isOk()) return reportError(name(), c);
      auto s = hwsim::SceneFrameSource::create(std::move(*scene), !noNoise_);
      if (!s) return reportError(name(), s.status());
      source = std::move(*s);
    }
    options_.answerResend = !noResend_;
    options_.chunkLagFrames = chunkLag_ ? 1 : 0;
    double native = source->nativeExposureUs();
    auto cam = hwsim::SimCamera::start(std::move(source), options_);
    if (!cam) return reportError(name(), cam.status());
    if (prerender_) {
      Status s = (*cam)->cache().prerender({native});
      if (!s) return reportError(name(), s);
    }
    installStopSignals(false);
    std::cout << "serving " << (*cam)->deviceId() << " on " << (*cam)->address() << " (Ctrl-C stops)" << std::endl;
    while (!stopRequested()) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    auto st = (*cam)->stats();
    std::cout << "served " << st.framesServed << " frames, " << st.triggersAccepted << " triggers ("
              << st.triggersOverrun << " overrun, at most " << st.triggersQueuedMax << " queued), " << st.renders
              << " renders; " << st.network.packetsSent << " packets sent, " << st.network.packetsDropped
              << " dropped on purpose, " << st.network.packetsResent << " resent on " << st.network.resendRequests
              << " requests" << std::endl;
    return kExitOk;
  }

 private:
  std::string scene_, pattern_;
  hwsim::SimCameraOptions options_;
  bool noNoise_ = false, prerender_ = false, noResend_ = false, chunkLag_ = false, force_ = false;
};

BLURMATCH_REGISTER_VERB(SimCameraVerb)

}  // namespace
}  // namespace blurmatch::app

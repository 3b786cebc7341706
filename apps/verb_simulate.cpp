// `blurmatch simulate`: renders a scene (or replays a session's truth) with
// hw_sim into a session folder with truth.jsonl.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "apps/camera_model_use.h"
#include "apps/verb.h"
#include "config/output_guard.h"
#include "config/files.h"
#include "config/limits.h"
#include "hw_sim/effects/plugin.h"
#include "hw_sim/scene.h"
#include "hw_sim/simulate.h"

namespace blurmatch::app {
namespace {

class SimulateVerb : public Verb {
 public:
  std::string name() const override { return "simulate"; }
  std::string summary() const override { return "Render a marker scene (or replay a session) into a session folder"; }
  int order() const override { return 40; }

  void configure(CLI::App& c) override {
    addPluginOption(c, plugins_);
    c.description(
        "Renders frames of a printed marker by brute force (hw_sim: distorted pinhole, defocus disk * motion\n"
        "segment, pixel aperture, the effects of effects.md, Poisson-Gaussian noise, quantisation) and writes\n"
        "a session folder with truth.jsonl. Without --scene or --replay the built-in default scene is used.\n"
        "Scene files: docs/hw_sim.md; examples in config/scenes/.\n"
        "With --model (a camera model from `blurmatch diagnose --save-model`) the scene is seen by that\n"
        "camera: its intrinsics and lens, its response, vignetting, extra blur and other fitted effects,\n"
        "and its noise (docs/camera-model.md).\n"
        "With --plugin FILE.so a plugin's effect with a simulator side (BLURMATCH_PLUGIN_SIM_EFFECT) is\n"
        "rendered like a built-in one (docs/hw_sim.md, \"Effects: one file each\").\n"
        "Example: blurmatch simulate --scene config/scenes/effects_all.yaml --out S --jobs 2\n"
        "         blurmatch simulate --replay S --out S-again\n"
        "         blurmatch simulate --scene my_scene.yaml --model camera.yaml --out S-as-my-camera");
    auto* scene = c.add_option("--scene", scene_, "Scene YAML file")->check(CLI::ExistingFile);
    c.add_option("--replay", replay_, "Re-render the truth.jsonl of this session (folder or truth.jsonl)")
        ->excludes(scene);
    c.add_option("--out", out_, "Session folder to write")->required();
    c.add_flag("--overwrite", overwrite_, "Replace the session in an existing folder (only its own files: session.json, frames.jsonl, truth.jsonl, frames/NNNNNN.png; docs/outputs.md)");
    c.add_option("--jobs", jobs_, "Frames rendered in parallel (each on one core)")->check(CLI::Range(1, 64));
    c.add_flag("--no-noise", noNoise_, "No shot or read noise (the mean signal, quantised)");
    c.add_flag("--force", force_, "Render a scene beyond the cost bounds (about 60 s of CPU a frame, 1200 s a scene)");
    c.add_option("--model", model_, "Camera model (`diagnose --save-model`): render the scene as that camera sees it")
        ->check(CLI::ExistingFile);
  }

  int run() override {
    if (Status s = loadPlugins(plugins_); !s.isOk()) return reportError(name(), s);
    // A plugin's simulator side, when it has one (BLURMATCH_PLUGIN_SIM_EFFECT).
    for (const auto& p : plugins_) {
      auto sim = hwsim::loadSimEffectPlugin(p);
      if (!sim) return reportError(name(), sim.status());
      if (!*sim) std::cerr << "blurmatch simulate: " << p << " has no simulator side (BLURMATCH_PLUGIN_SIM_EFFECT): its effect cannot be rendered\n";
    }
    Expected<hwsim::Scene> scene = internalError("no scene");
    if (!replay_.empty()) {
      scene = hwsim::sceneFromSession(replay_);
    } else if (!scene_.empty()) {
      auto text = readFile(scene_, limits::kYamlBytes);
      if (!text) return reportError(name(), text.status());
      scene = hwsim::parseScene(*text, scene_);
    } else {
      scene = hwsim::parseScene(hwsim::defaultSceneYaml(), "default scene (config/scenes/default.yaml)");
    }
    if (!scene) return reportError(name(), scene.status());
    if (!model_.empty()) {
      auto model = session::readCameraModel(model_);
      if (!model) return reportError(name(), model.status());
      auto used = applyCameraModelToScene(*model, model_, *scene);
      if (!used) return reportError(name(), used.status());
      std::cerr << "blurmatch simulate: camera model " << model_ << ": " << *used << "\n";
    }

    if (!replay_.empty()) {
      const std::filesystem::path r(replay_);
      output_guard::addInput(r.filename() == "truth.jsonl" ? (r.has_parent_path() ? r.parent_path() : ".") : r);
    }
    for (const std::string& in : {scene_, model_}) output_guard::addInput(in);
    if (Status s = claimOutputFolder(out_, "--out"); !s) return reportError(name(), s);

    hwsim::SimulateOptions options;
    options.overwrite = overwrite_;
    options.jobs = jobs_;
    options.noise = !noNoise_;
    options.force = force_;
    const bool tty = stderrIsTty();
    auto last = std::chrono::steady_clock::now();
    options.progress = [&](int done, int total) {
      const auto now = std::chrono::steady_clock::now();
      if (tty && (now - last > std::chrono::seconds(1) || done == total)) {
        std::fprintf(stderr, "\r\033[Ksimulate: %d/%d frames", done, total);
        if (done == total) std::fprintf(stderr, "\n");
        last = now;
      }
    };
    // A large frame takes seconds: its own progress, once a second.
    auto lastWithin = std::chrono::steady_clock::now();
    options.progressWithinFrame = [&](int frame, int total, double fraction) {
      const auto now = std::chrono::steady_clock::now();
      if (tty && now - lastWithin > std::chrono::seconds(1)) {
        std::fprintf(stderr, "\rsimulate: frame %d/%d: %3.0f %%  ", frame, total, 100.0 * fraction);
        lastWithin = now;
      }
    };
    const Status s = hwsim::writeSimulatedSession(*scene, out_, options);
    if (!s.isOk()) return reportError(name(), s);
    std::cout << "wrote " << scene->frames.size() << " frames of " << scene->camera.width << "x"
              << scene->camera.height << " ("
              << (scene->colour() ? std::string(pixelFormatName(*scene->colourFormat)) +
                                        (*scene->colourFormat == PixelFormat::kRGB8 ? "" : " mosaic")
                                  : std::to_string(scene->sensor.bitDepth) + "-bit")
              << ") to " << out_ << "\n";
    return kExitOk;
  }

 private:
  std::vector<std::string> plugins_;
  std::string scene_, replay_, out_, model_;
  bool overwrite_ = false, noNoise_ = false, force_ = false;
  int jobs_ = 1;
};

BLURMATCH_REGISTER_VERB(SimulateVerb);

}  // namespace
}  // namespace blurmatch::app

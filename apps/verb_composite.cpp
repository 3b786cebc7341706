// blurmatch composite SESSION --object ... --out DIR: the virtual object drawn
// into every frame at the estimated pose with the estimated blur (the seed's
// process D), offline. One PNG per frame (DIR/frames/%06d.png by index, the
// session frame's size), DIR/contact.png, and DIR/composite.json: what each frame
// got, marked incomplete until the run finishes.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "apps/camera_model_use.h"
#include "apps/frame_composite.h"
#include "apps/verb.h"
#include "config/output_guard.h"
#include "config/files.h"
#include "render/compositor.h"
#include "render/gl_compositor.h"
#include "render/live_window.h"
#include "session/session.h"

namespace blurmatch::app {
namespace {

namespace fs = std::filesystem;

class CompositeVerb : public Verb {
 public:
  std::string name() const override { return "composite"; }
  std::string summary() const override { return "Draw a virtual object into every frame with the estimated blur"; }
  int order() const override { return 50; }
  void configure(CLI::App& cmd) override {
    addPluginOption(cmd, plugins_);
    cmd.add_option("SESSION", sessionDir_, "The session folder")->required();
    cmd.add_option("--object", object_, "cube, twin, twin:DX,DY, cube:DX,DY (marker units; default 1.6,0) or FILE.obj")
        ->required();
    cmd.add_option("--blur", blur_, "estimated (default) or none")->check(CLI::IsMember({"estimated", "none"}));
    psfOption_ = cmd.add_option("--psf", family_, "PSF family: exact (default) or paper")
                     ->check(CLI::IsMember({"exact", "paper"}));
    cmd.add_option("--estimate", estimatePath_, "Use this `blurmatch estimate --json` output instead of estimating")
        ->check(CLI::ExistingFile);
    cmd.add_option("--out", outDir_, "Folder for the composited frames (DIR/frames/000000.png, by index) and DIR/contact.png")->required();
    cmd.add_flag("--cpu", cpu_, "Use the CPU reference path even where OpenGL is available");
    cmd.add_option("--noise", noise_, "match (default: add noise like the frame's over the object) or none")
        ->check(CLI::IsMember({"match", "none"}));
    cmd.add_option("--model", modelPath_, "Camera model (`diagnose --save-model`, or `diagnose --json` output): "
                                          "estimate and draw through its lens, response curve, vignetting, neighbour "
                                          "mix (taps) and extra blur (docs/camera-model.md)")
        ->check(CLI::ExistingFile);
    cmd.add_flag("--foreign-model", foreignModel_, "Use a --model of another bit depth or pixel format than the "
                                                   "session's camera (never of another size)");
    cmd.add_option("--response", response_, "match (default, with --model) or none: the model's response (its "
                                            "effects with a response hook) left out, for the estimate and the drawing")
        ->check(CLI::IsMember({"match", "none"}));
    cmd.add_option("--vignetting", vignetting_, "match (default, with --model) or none: the model's gain field "
                                                "(vignetting, any effect with a gain hook) left out")
        ->check(CLI::IsMember({"match", "none"}));
    cmd.add_option("--samples", samples_, "Samples per pixel along each axis (default 4)")->check(CLI::Range(1, 16));
    cmd.add_option("--colour-psf", colourPsf_, "A Bayer session: channel (default: each channel with its own PSF "
                                               "and lateral magnification from the estimate) or green (every channel "
                                               "with green's, no lateral shift: for comparison)")
        ->check(CLI::IsMember({"channel", "green"}));
    cmd.add_flag("--force", force_, "Draw frames beyond the CPU path's cost bound (about 20 s of CPU a frame)");
    cmd.description(
        "For every frame: the estimate (run here, or read from --estimate), the real marker's ink and\n"
        "paper levels and noise measured on its flat plateaus, then the object drawn at the estimated\n"
        "pose with the session's intrinsics, blurred with the estimated PSF of the same family, and\n"
        "composited over the frame. Frames that cannot be composited are copied through with a note.\n"
        "Beyond blur: --noise match adds noise like the frame's; with --model (this camera's model from\n"
        "`blurmatch diagnose --save-model`, or its --json output) the frame is estimated and the object\n"
        "drawn through the model's lens and extra blur, composited through its response curve, lit by\n"
        "its gain field (vignetting) and mixed by its taps (charge cross-talk), each from the model's effects (a plugin's too, with --plugin);\n"
        "--response, --vignetting switch those two off. A calibrated lens in\n"
        "session.json is drawn through with or without a model.\n"
        "Without an X display (or with --cpu) the CPU path is used. OBJ coordinates are marker units;\n"
        "an OBJ's mtllib (Kd, map_Kd PNG) colours it.\n"
        "A Bayer session (BayerRG8 ... BayerBG16) is estimated on its mosaic and the object drawn into the\n"
        "mosaic in the camera's own domain: each channel with its own PSF and lateral magnification, lit to\n"
        "the marker's levels of that channel, at its own sites, with its own noise; the frames are the raw\n"
        "mosaic (as the session's), DIR/preview/%06d.png and contact.png demosaiced for people.\n"
        "Example: blurmatch composite S --object twin --out S-composite\n"
        "         blurmatch composite S --object cube:1.6,0 --estimate S-estimate.json --out S-cube");
  }

  int run() override {
    if (Status s = loadPlugins(plugins_); !s.isOk()) return reportError(name(), s);
    session::ReadOptions readOptions;
    readOptions.colour = true;  // a Bayer mosaic is composited on its own sites
    auto reader = session::SessionReader::open(sessionDir_, readOptions);
    if (!reader) return reportError(name(), reader.status());
    for (const std::string& in : {estimatePath_, modelPath_, object_}) output_guard::addInput(in);
    if (Status s = claimOutputFolder(outDir_, "--out"); !s) return reportError(name(), s);
    printWarnings(name(), reader->warnings());
    const session::SessionInfo& info = reader->info();

    auto setup = makeFrameCompositor(info, sessionDir_, object_, render::PsfKind::kExact);
    if (!setup) return reportError(name(), setup.status());
    std::optional<std::map<int64_t, FrameFacts>> given;
    if (!estimatePath_.empty()) {
      std::string fileFamily = "exact";
      auto e = readEstimateFile(estimatePath_, setup->sizeM, fileFamily);
      if (!e) return reportError(name(), e.status());
      if (psfOption_->count() > 0 && fileFamily != family_)
        return reportError(name(), invalidArgument("--psf " + family_ + " but " + estimatePath_ +
                                                   " was estimated with psf " + fileFamily));
      family_ = fileFamily;
      given = std::move(*e);
    }
    if (family_ == "paper") {
      setup->kind = render::PsfKind::kPaper;
      setup->estimator.family = estimation::PsfFamily::kPaper;
    }

    std::error_code ec;
    fs::create_directories(fs::path(outDir_) / "frames", ec);
    if (ec) return reportError(name(), ioError(outDir_ + ": cannot create the folder: " + ec.message()));
    // DIR/composite.json: marked incomplete until the last frame and contact.png
    // are written, then the index of what each frame got. A killed or failed run
    // leaves the mark, never a folder that looks finished.
    const fs::path indexPath = fs::path(outDir_) / "composite.json";
    nlohmann::ordered_json index;
    index["format"] = "blurmatch.composite/1";
    index["session"] = sessionDir_;
    index["incomplete"] = "being written; if this stays, composite was stopped before it finished";
    if (Status s = writeFileAtomic(indexPath, index.dump(1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n");
        !s.isOk())
      return reportError(name(), s);
    nlohmann::ordered_json indexFrames = nlohmann::ordered_json::array();

    std::unique_ptr<render::GlCompositor> gl;
    if (!cpu_) {
      auto g = render::GlCompositor::create();
      if (g) {
        gl = std::move(*g);
      } else {
        std::cerr << "blurmatch composite: no OpenGL (" << g.status().message() << "): using the CPU path\n";
      }
    }
    setup->gl = gl.get();
    setup->options.blur = blur_ == "estimated";
    setup->options.samplesPerPx = samples_;
    setup->options.force = force_;
    setup->options.matchNoise = noise_ == "match";
    setup->perChannelPsf = colourPsf_ == "channel";
    const bool colour = setup->pattern != BayerPattern::kNone;
    if (colour) {
      fs::create_directories(fs::path(outDir_) / "preview", ec);
      if (ec) return reportError(name(), ioError(outDir_ + "/preview: cannot create the folder: " + ec.message()));
    }
    std::string beyond;
    if (!modelPath_.empty()) {
      auto model = loadCameraModel(modelPath_, info, name(), foreignModel_, std::cerr);
      if (!model) return reportError(name(), model.status());
      auto used = useCameraModel(std::move(*model), modelPath_, info, response_ == "match", vignetting_ == "match", *setup);
      if (!used) return reportError(name(), used.status());
      beyond = used->empty() ? "" : ", " + *used;
      if (used->empty())
        std::cerr << "blurmatch composite: " << modelPath_
                  << " knows nothing beyond the base model (or it is switched off): blur and noise only\n";
    }

    std::vector<cv::Mat> thumbs;
    int composited = 0, copied = 0;
    const auto& frames = reader->frames();
    const bool tty = stderrIsTty();
    auto lastProgress = std::chrono::steady_clock::now();
    for (size_t i = 0; i < frames.size(); ++i) {
      const auto& rec = frames[i];
      auto note = [&](const std::string& why) {
        std::cerr << (tty ? "\r" : "") << "blurmatch composite: frame " << rec.index << ": " << why << "\n";
      };
      if (!rec.file) {
        note("capture status \"" + rec.status + "\", no image: skipped");
        indexFrames.push_back({{"index", rec.index}, {"output", nullptr}, {"result", "skipped"},
                               {"why", "capture status \"" + rec.status + "\", no image"}});
        continue;
      }
      auto image = reader->loadImage(rec);
      if (!image) {
        note(image.status().message() + ": skipped");
        indexFrames.push_back({{"index", rec.index}, {"output", nullptr}, {"result", "skipped"},
                               {"why", image.status().message()}});
        continue;
      }
      cv::Mat out = *image;
      std::string why, frameNote;
      if (rec.status != "ok") {
        why = "capture status \"" + rec.status + "\"";
      } else {
        FrameFacts missing;
        const FrameFacts* facts = nullptr;
        if (given) {
          auto it = given->find(rec.index);
          if (it == given->end()) {
            missing.status = "no_estimate";
            missing.message = estimatePath_ + " has no line for this frame";
            facts = &missing;
          } else {
            facts = &it->second;
          }
        }
        FrameComposite done = compositeOneFrame(*setup, *image, rec.index, facts);
        if (!done.glFailure.empty()) note("GL path failed (" + done.glFailure + "): this frame on the CPU path");
        if (!done.note.empty() && done.why.empty()) note(done.note), frameNote = done.note;
        why = done.why;
        out = done.image;
        if (why.empty()) ++composited;
      }
      if (!why.empty()) {
        note(why + ": copied through");
        ++copied;
      }
      // Named by index (frames/%06d.png, as a session names them): two frames
      // can never share an output, nor a frame contact.png.
      const fs::path target = fs::path(outDir_) / session::frameFileName(rec.index);
      if (Status s = writePngGray(target, out); !s.isOk()) return reportError(name(), s);
      indexFrames.push_back({{"index", rec.index},
                             {"output", session::frameFileName(rec.index)},
                             {"result", why.empty() ? "composited" : "copied"},
                             {"why", why.empty() ? nlohmann::ordered_json() : nlohmann::ordered_json(why)}});
      if (!frameNote.empty()) indexFrames.back()["note"] = frameNote;
      if (colour) {
        // For people: the mosaic demosaiced as every display of a frame is (render::displayBgr).
        auto bgr = render::displayBgr(out, info.camera.pixelFormat, setup->fullScale);
        if (!bgr) return reportError(name(), bgr.status());
        const std::string preview = "preview/" + fs::path(session::frameFileName(rec.index)).filename().string();
        if (Status s = writePngBgr(fs::path(outDir_) / preview, *bgr); !s.isOk()) return reportError(name(), s);
        indexFrames.back()["preview"] = preview;
        if (render::onContactSheet(i, frames.size())) thumbs.push_back(render::contactThumbnail(*bgr, 255, 320));
      } else if (render::onContactSheet(i, frames.size())) {
        // contact.png: at most 64 frames spread over the session, each within 320 x 320.
        thumbs.push_back(render::contactThumbnail(out, setup->fullScale, 320));
      }
      if (tty) {
        const auto now = std::chrono::steady_clock::now();
        if (now - lastProgress >= std::chrono::seconds(1) || i + 1 == frames.size()) {
          std::fprintf(stderr, "\rblurmatch composite: %zu/%zu frames, %d composited", i + 1, frames.size(), composited);
          std::fflush(stderr);
          lastProgress = now;
        }
      }
    }
    if (tty && !frames.empty()) std::fprintf(stderr, "\n");
    const cv::Mat sheet = render::contactSheet(thumbs, setup->fullScale, 4, 320);
    if (Status s = sheet.channels() == 3 ? writePngBgr(fs::path(outDir_) / "contact.png", sheet)
                                         : writePngGray(fs::path(outDir_) / "contact.png", sheet);
        !s.isOk())
      return reportError(name(), s);
    index.erase("incomplete");
    index["composited"] = composited;
    index["copied"] = copied;
    index["frames"] = indexFrames;
    if (Status s = writeFileAtomic(indexPath, index.dump(1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n");
        !s.isOk())
      return reportError(name(), s);
    std::cout << "composited " << composited << " of " << frames.size() << " frames (" << setup->object.name
              << ", blur " << blur_ << (setup->options.blur ? ", psf " + family_ : "")
              << (colour ? ", Bayer " + std::string(bayerPatternName(setup->pattern)) + " colour psf " + colourPsf_ : "")
              << ", noise " << noise_ << beyond << ", "
              << (gl ? "GL on " + gl->info().renderer : std::string("CPU")) << ")";
    if (copied > 0) std::cout << ", " << copied << " copied through";
    std::cout << " -> " << outDir_ << "\n";
    return kExitOk;
  }

 private:
  std::vector<std::string> plugins_;
  std::string sessionDir_;
  std::string object_;
  std::string blur_ = "estimated";
  std::string family_ = "exact";
  CLI::Option* psfOption_ = nullptr;
  std::string estimatePath_;
  std::string outDir_;
  bool cpu_ = false;
  std::string noise_ = "match";
  int samples_ = 4;
  bool force_ = false;
  std::string modelPath_;
  bool foreignModel_ = false;
  std::string response_ = "match";
  std::string vignetting_ = "match";
  std::string colourPsf_ = "channel";
};

BLURMATCH_REGISTER_VERB(CompositeVerb)

}  // namespace
}  // namespace blurmatch::app

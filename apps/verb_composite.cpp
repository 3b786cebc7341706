// blurmatch composite SESSION --object ... --out DIR: the virtual object drawn
// into every frame at the estimated pose with the estimated blur (the seed's
// process D), offline. One PNG per frame (the session frame's name and size)
// and contact.png.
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

#include "apps/verb.h"
#include "config/files.h"
#include "estimation/estimator.h"
#include "render/compositor.h"
#include "render/gl_compositor.h"
#include "render/objects.h"
#include "session/session.h"

namespace blurmatch::app {
namespace {

namespace fs = std::filesystem;

// What the compositor needs of one frame's estimate.
struct FrameFacts {
  std::string status = "unreadable";
  std::string message;
  int markerId = -1;
  render::BlurSpec blur;
  std::optional<render::MarkerPose> pose;
  std::array<cv::Point2d, 4> corners{};
};

FrameFacts fromEstimate(const estimation::FrameEstimate& e, double sizeM, render::PsfKind kind) {
  FrameFacts f;
  f.status = e.status;
  f.message = e.message;
  f.markerId = e.markerId;
  f.blur = {kind, e.psf.rPx, e.psf.lPx, e.psf.thetaRad};
  if (e.pose) f.pose = render::MarkerPose{e.pose->rvec, e.pose->tvec, sizeM};
  f.corners = e.corners;
  return f;
}

// `blurmatch estimate --json` output: {"psf_family", "frames": [{index, status, psf, pose, corners_px}]}.
Expected<std::map<int64_t, FrameFacts>> readEstimates(const std::string& path, double sizeM, std::string& family) {
  BM_ASSIGN_OR_RETURN(std::string text, readFile(path));
  std::map<int64_t, FrameFacts> out;
  try {
    const auto j = nlohmann::json::parse(text);
    if (j.contains("psf_family")) family = j.at("psf_family").get<std::string>();
    if (family != "exact" && family != "paper")
      return invalidArgument(path + ": psf_family \"" + family + "\" is not exact or paper");
    const render::PsfKind kind = family == "paper" ? render::PsfKind::kPaper : render::PsfKind::kExact;
    const auto& frames = j.at("frames");
    for (size_t i = 0; i < frames.size(); ++i) {
      const auto& fj = frames[i];
      const std::string where = path + ": frames[" + std::to_string(i) + "]";
      FrameFacts f;
      f.status = fj.at("status").get<std::string>();
      f.message = fj.value("message", "");
      f.markerId = fj.value("marker_id", -1);
      if (f.status == "ok") {
        const auto& psf = fj.at("psf");
        f.blur = {kind, psf.at("r_px").get<double>(), psf.at("l_px").get<double>(), psf.at("theta_rad").get<double>()};
        if (fj.contains("pose")) {
          const auto r = fj.at("pose").at("rvec").get<std::vector<double>>();
          const auto t = fj.at("pose").at("tvec").get<std::vector<double>>();
          if (r.size() != 3 || t.size() != 3) return invalidArgument(where + ".pose: rvec and tvec need 3 numbers");
          f.pose = render::MarkerPose{{r[0], r[1], r[2]}, {t[0], t[1], t[2]}, sizeM};
        }
        const auto c = fj.at("corners_px").get<std::vector<std::vector<double>>>();
        if (c.size() != 4) return invalidArgument(where + ".corners_px: expected 4 corners");
        for (size_t k = 0; k < 4; ++k) {
          if (c[k].size() != 2) return invalidArgument(where + ".corners_px: a corner is [x, y]");
          f.corners[k] = {c[k][0], c[k][1]};
        }
      }
      out[fj.at("index").get<int64_t>()] = f;
    }
  } catch (const nlohmann::json::exception& e) {
    return invalidArgument(path + ": not `blurmatch estimate --json` output: " + e.what());
  }
  return out;
}

class CompositeVerb : public Verb {
 public:
  std::string name() const override { return "composite"; }
  std::string summary() const override { return "Draw a virtual object into every frame with the estimated blur"; }
  int order() const override { return 50; }
  void configure(CLI::App& cmd) override {
    cmd.add_option("session", sessionDir_, "The session folder")->required();
    cmd.add_option("--object", object_, "cube, twin, twin:DX,DY, cube:DX,DY (marker units; default 1.6,0) or FILE.obj")
        ->required();
    cmd.add_option("--blur", blur_, "estimated (default) or none")->check(CLI::IsMember({"estimated", "none"}));
    psfOption_ = cmd.add_option("--psf", family_, "PSF family: exact (default) or paper")
                     ->check(CLI::IsMember({"exact", "paper"}));
    cmd.add_option("--estimate", estimatePath_, "Use this `blurmatch estimate --json` output instead of estimating")
        ->check(CLI::ExistingFile);
    cmd.add_option("--out", outDir_, "Folder for the composited frames and contact.png")->required();
    cmd.add_flag("--cpu", cpu_, "Use the CPU reference path even where OpenGL is available");
    cmd.add_option("--noise", noise_, "match (default: add noise like the frame's over the object) or none")
        ->check(CLI::IsMember({"match", "none"}));
    cmd.add_option("--samples", samples_, "Samples per pixel along each axis (default 4)")->check(CLI::Range(1, 16));
    cmd.description(
        "For every frame: the estimate (run here, or read from --estimate), the real marker's ink and\n"
        "paper levels and noise measured on its flat plateaus, then the object drawn at the estimated\n"
        "pose with the session's intrinsics, blurred with the estimated PSF of the same family, and\n"
        "composited over the frame. Frames that cannot be composited are copied through with a note.\n"
        "Without an X display (or with --cpu) the CPU path is used. OBJ coordinates are marker units.");
  }

  int run() override {
    auto reader = session::SessionReader::open(sessionDir_);
    if (!reader) return reportError(name(), reader.status());
    const session::SessionInfo& info = reader->info();
    if (!info.camera.intrinsics)
      return reportError(name(), invalidArgument(sessionDir_ + "/session.json: camera has no intrinsics (fx, fy, cx, "
                                                               "cy): a virtual object needs a pose"));
    if (!info.marker || !info.marker->sizeM)
      return reportError(name(), invalidArgument(sessionDir_ + "/session.json: marker.size_m is missing: a virtual "
                                                               "object needs the marker's size"));
    const double sizeM = *info.marker->sizeM;
    const auto& in = *info.camera.intrinsics;
    const render::RenderCamera camera{info.camera.width, info.camera.height, in.fx, in.fy, in.cx, in.cy, in.distortion};
    const double fullScale = static_cast<double>((1 << info.camera.bitDepth) - 1);
    auto object = render::makeObject(object_, info.marker->id.value_or(0));
    if (!object) return reportError(name(), object.status());

    std::optional<std::map<int64_t, FrameFacts>> given;
    if (!estimatePath_.empty()) {
      std::string fileFamily = "exact";
      auto e = readEstimates(estimatePath_, sizeM, fileFamily);
      if (!e) return reportError(name(), e.status());
      if (psfOption_->count() > 0 && fileFamily != family_)
        return reportError(name(), invalidArgument("--psf " + family_ + " but " + estimatePath_ +
                                                   " was estimated with psf " + fileFamily));
      family_ = fileFamily;
      given = std::move(*e);
    }
    const render::PsfKind kind = family_ == "paper" ? render::PsfKind::kPaper : render::PsfKind::kExact;
    estimation::EstimatorOptions opt;
    opt.family = kind == render::PsfKind::kPaper ? estimation::PsfFamily::kPaper : estimation::PsfFamily::kExact;
    opt.saturationLevel = fullScale;
    if (info.marker->id) opt.expectedId = info.marker->id;
    const estimation::CameraModel estCamera{in.fx, in.fy, in.cx, in.cy, in.distortion};

    std::error_code ec;
    fs::create_directories(outDir_, ec);
    if (ec) return reportError(name(), ioError(outDir_ + ": cannot create the folder: " + ec.message()));

    std::unique_ptr<render::GlCompositor> gl;
    if (!cpu_) {
      auto g = render::GlCompositor::create();
      if (g) {
        gl = std::move(*g);
      } else {
        std::cerr << "blurmatch composite: no OpenGL (" << g.status().message() << "): using the CPU path\n";
      }
    }

    render::CompositeOptions copt;
    copt.blur = blur_ == "estimated";
    copt.samplesPerPx = samples_;
    copt.matchNoise = noise_ == "match";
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
        continue;
      }
      auto image = reader->loadImage(rec);
      if (!image) {
        note(image.status().message() + ": skipped");
        continue;
      }
      cv::Mat out = *image;
      std::string why;
      if (rec.status != "ok") {
        why = "capture status \"" + rec.status + "\"";
      } else {
        FrameFacts facts;
        if (given) {
          auto it = given->find(rec.index);
          if (it == given->end()) {
            facts.status = "no_estimate";
            facts.message = estimatePath_ + " has no line for this frame";
          } else {
            facts = it->second;
          }
        } else {
          facts = fromEstimate(estimation::estimateFrame(*image, &estCamera, sizeM, opt), sizeM, kind);
        }
        if (facts.status != "ok") {
          why = "estimate " + facts.status + (facts.message.empty() ? "" : " (" + facts.message + ")");
        } else if (!facts.pose) {
          why = "the estimate has no pose";
        } else {
          auto levels = render::measureMarkerLevels(*image, facts.corners, facts.blur.rPx + facts.blur.lPx);
          if (!levels) {
            why = levels.status().message();
          } else {
            render::VirtualObject obj = *object;
            if (obj.name == "twin" && facts.markerId >= 0) obj.twinId = facts.markerId;  // same ID as the real one
            render::CompositeRequest req{camera, *facts.pose, facts.blur, *levels};
            copt.noiseSeed = static_cast<uint64_t>(rec.index) * 0x9E3779B97F4A7C15ull + 1;
            auto result = render::compositeFrame(*image, fullScale, obj, req, copt, gl.get());
            if (!result && gl) {
              note("GL path failed (" + result.status().message() + "): this frame on the CPU path");
              result = render::compositeFrame(*image, fullScale, obj, req, copt, nullptr);
            }
            if (result) {
              out = result->image;
              ++composited;
            } else {
              why = result.status().message();
            }
          }
        }
      }
      if (!why.empty()) {
        note(why + ": copied through");
        ++copied;
      }
      const fs::path target = fs::path(outDir_) / fs::path(*rec.file).filename();
      if (Status s = writePngGray(target, out); !s.isOk()) return reportError(name(), s);
      cv::Mat thumb;
      cv::resize(out, thumb, cv::Size(320, std::max(1, out.rows * 320 / std::max(1, out.cols))), 0, 0, cv::INTER_AREA);
      thumbs.push_back(thumb);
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
    const cv::Mat sheet = render::contactSheet(thumbs, fullScale, 4, 320);
    if (Status s = writePngGray(fs::path(outDir_) / "contact.png", sheet); !s.isOk()) return reportError(name(), s);
    std::cout << "composited " << composited << " of " << frames.size() << " frames (" << object->name << ", blur "
              << blur_ << (copt.blur ? ", psf " + family_ : "") << ", noise " << noise_ << ", "
              << (gl ? "GL on " + gl->info().renderer : std::string("CPU")) << ")";
    if (copied > 0) std::cout << ", " << copied << " copied through";
    std::cout << " -> " << outDir_ << "\n";
    return kExitOk;
  }

 private:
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
};

BLURMATCH_REGISTER_VERB(CompositeVerb)

}  // namespace
}  // namespace blurmatch::app

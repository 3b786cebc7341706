#include "apps/frame_composite.h"

#include <cmath>
#include <limits>
#include <vector>

#include <nlohmann/json.hpp>

#include "apps/camera_model_use.h"
#include "apps/verb.h"
#include "config/failpoint.h"
#include "config/files.h"
#include "config/limits.h"
#include "config/strict_parse.h"
#include "estimation/model/effect.h"
#include "render/frame_levels.h"

namespace blurmatch::app {

FrameFacts factsFromEstimate(const estimation::FrameEstimate& e, double sizeM, render::PsfKind kind) {
  FrameFacts f;
  f.status = e.status;
  f.message = e.message;
  f.markerId = e.markerId;
  f.blur = {kind, e.psf.rPx, e.psf.lPx, e.psf.thetaRad};
  if (e.pose) f.pose = render::MarkerPose{e.pose->rvec, e.pose->tvec, sizeM};
  f.corners = e.corners;
  f.timeUs = e.timeUs;
  return f;
}

FrameFacts factsFromColourEstimate(const estimation::colour::ColourFrameEstimate& e, double sizeM,
                                   render::PsfKind kind) {
  FrameFacts f = factsFromEstimate(e.green, sizeM, kind);
  if (e.colour) {
    auto channel = [](const estimation::colour::ChannelEstimate& c) {
      return ChannelFacts{c.status, c.rPx, c.status == "ok" ? c.lateral : std::numeric_limits<double>::quiet_NaN()};
    };
    f.colour = std::array<ChannelFacts, 2>{channel(e.colour->red), channel(e.colour->blue)};
  }
  return f;
}

Expected<std::map<int64_t, FrameFacts>> readEstimateFile(const std::string& path, double sizeM, std::string& family) {
  BM_ASSIGN_OR_RETURN(std::string text, readFile(path, limits::kReportJsonBytes));
  BM_ASSIGN_OR_RETURN(const nlohmann::json j, parseJsonStrict(text, path));
  std::map<int64_t, FrameFacts> out;
  try {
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
        // A Bayer session's R and B (verb_estimate's colourJson).
        if (fj.contains("colour") && fj.at("colour").is_object()) {
          const auto& cj = fj.at("colour");
          std::array<ChannelFacts, 2> rb;
          for (size_t k = 0; k < 2; ++k) {
            const auto& ch = cj.at(k == 0 ? "R" : "B");
            rb[k].status = ch.at("status").get<std::string>();
            if (rb[k].status != "ok") continue;
            rb[k].rPx = ch.at("r_px").get<double>();
            rb[k].lateral = ch.at("lateral").is_null() ? std::numeric_limits<double>::quiet_NaN()
                                                        : ch.at("lateral").get<double>();
            if (!std::isfinite(rb[k].rPx) || rb[k].rPx < 0)
              return invalidArgument(where + ".colour." + (k == 0 ? "R" : "B") + ".r_px is not a radius");
          }
          f.colour = rb;
        }
      }
      out[fj.at("index").get<int64_t>()] = f;
    }
  } catch (const nlohmann::json::exception& e) {
    return invalidArgument(path + ": not `blurmatch estimate --json` output: " + e.what());
  }
  return out;
}

Expected<FrameCompositor> makeFrameCompositor(const session::SessionInfo& info, const std::string& sessionDir,
                                              const std::string& objectSpec, render::PsfKind kind) {
  if (!info.camera.intrinsics)
    return invalidArgument(sessionDir + "/session.json: camera has no intrinsics (fx, fy, cx, cy): a virtual "
                                        "object needs a pose");
  if (!info.marker || !info.marker->sizeM)
    return invalidArgument(sessionDir + "/session.json: marker.size_m is missing: a virtual object needs the "
                                        "marker's size");
  FrameCompositor c;
  const auto& in = *info.camera.intrinsics;
  c.camera = render::RenderCamera{info.camera.width, info.camera.height, in.fx, in.fy, in.cx, in.cy, in.distortion};
  c.estimationCamera = estimation::CameraModel{in.fx, in.fy, in.cx, in.cy, in.distortion};
  c.sizeM = *info.marker->sizeM;
  c.fullScale = static_cast<double>((1 << info.camera.bitDepth) - 1);
  if (session::isColour(info.camera)) {
    const auto format = pixelFormatFromName(info.camera.pixelFormat);
    c.pattern = format ? pixelFormatBayerPattern(*format) : BayerPattern::kNone;
    if (c.pattern == BayerPattern::kNone)
      return unsupported(sessionDir + "/session.json: camera.pixel_format \"" + info.camera.pixelFormat +
                         "\": a virtual object is drawn into Bayer mosaics (BayerRG8 ... BayerBG16); RGB8 is not "
                         "composited in this build");
    c.colourOptions.pattern = c.pattern;
  }
  BM_ASSIGN_OR_RETURN(c.object, render::makeObject(objectSpec, info.marker->id.value_or(0)));
  c.kind = kind;
  c.estimator.family = kind == render::PsfKind::kPaper ? estimation::PsfFamily::kPaper : estimation::PsfFamily::kExact;
  c.estimator.saturationLevel = c.fullScale;
  c.estimator.intervals = false;  // the drawing needs the estimate, not its intervals
  if (info.marker->id) c.estimator.expectedId = info.marker->id;
  return c;
}

Expected<FrameCompositor> makeLiveCompositor(const session::SessionInfo& info, const std::string& sessionDir,
                                             const std::string& objectSpec, render::PsfKind kind) {
  if (info.camera.intrinsics && info.marker && info.marker->sizeM)
    return makeFrameCompositor(info, sessionDir, objectSpec, kind);
  FrameCompositor c;
  c.hasPose = false;
  c.sizeM = info.marker && info.marker->sizeM ? *info.marker->sizeM : 0.0;
  c.fullScale = static_cast<double>((1 << info.camera.bitDepth) - 1);
  c.kind = kind;
  c.estimator.family = kind == render::PsfKind::kPaper ? estimation::PsfFamily::kPaper : estimation::PsfFamily::kExact;
  c.estimator.saturationLevel = c.fullScale;
  if (info.marker && info.marker->id) c.estimator.expectedId = info.marker->id;
  return c;
}

render::PixelTransfer pixelTransferOf(const std::shared_ptr<const estimation::model::AppliedCameraModel>& model) {
  render::PixelTransfer t;
  if (!model) return t;
  if (model->hasResponse()) {
    t.toLinear = [model](double dn) { return model->linearOf(dn); };
    t.toOutput = [model](double linear) { return model->outputOf(linear); };
  }
  if (model->hasGain()) t.gain = [model](double u, double v) { return model->gainAt(u, v); };
  if (model->mixesPixels()) {
    t.mix = [model](cv::Mat& m) { model->mixTaps(m.ptr<double>(0), m.cols, m.rows, m.step1()); };
    t.unmix = [model](cv::Mat& m) { model->unmixTaps(m.ptr<double>(0), m.cols, m.rows, m.step1()); };
    t.mixReachPx = model->tapReachPx();
    t.mixSum = model->tapSum();
  }
  return t;
}

Expected<std::string> useCameraModel(session::CameraModelFile model, const std::string& path,
                                     const session::SessionInfo& info, bool response, bool gain,
                                     FrameCompositor& setup) {
  // What the switches turn off is left out of the model before it is applied,
  // to the estimate and to the drawing alike.
  namespace em = estimation::model;
  const unsigned leaveOut = (response ? 0u : unsigned(em::Effect::kResponseHook)) | (gain ? 0u : unsigned(em::Effect::kGainHook));
  estimation::CameraModel* camera = setup.hasPose ? &setup.estimationCamera : nullptr;
  auto applied = applyCameraModel(model, info, setup.estimator, camera, leaveOut);
  if (!applied) return applied.status().withContext(path);
  setup.cameraModel = setup.estimator.cameraModel;
  setup.options.transfer = pixelTransferOf(setup.cameraModel);
  if (setup.hasPose) setup.camera.distortion = setup.estimationCamera.distortion;
  return *applied;
}

namespace {

// A Bayer frame: each channel's levels on its own sites, its PSF (R's and
// B's r from their fits, the motion green's), its lateral magnification.
void compositeBayer(const FrameCompositor& setup, const cv::Mat& image, int64_t index, FrameComposite& out) {
  const FrameFacts& facts = out.facts;
  std::string notes;
  auto note = [&](const std::string& n) { notes += (notes.empty() ? "" : "; ") + n; };
  render::BayerRequest req;
  req.camera = setup.camera;
  req.pose = *facts.pose;
  req.pattern = setup.pattern;
  static const char* kNames[3] = {"R", "G", "B"};
  for (int c = 0; c < 3; ++c) {
    render::ChannelRequest& ch = req.channels[static_cast<size_t>(c)];
    ch.blur = facts.blur;
    if (c != 1 && setup.perChannelPsf) {
      const ChannelFacts& rb = (*facts.colour)[c == 0 ? 0 : 1];
      if (rb.status == "ok") {
        ch.blur.rPx = rb.rPx;
        if (std::isfinite(rb.lateral)) ch.lateral = rb.lateral;
        else note(std::string(kNames[c]) + "'s lateral magnification is not told by this frame: drawn as green's");
      } else {
        note(std::string(kNames[c]) + "'s fit is " + rb.status + ": drawn with green's PSF");
      }
    }
    if (setup.cameraModel) ch.blur.gaussianSigmaPx = std::sqrt(setup.cameraModel->extraGaussVarPx2());
    auto levels = render::measureMarkerLevels(image, facts.corners, ch.blur.rPx + ch.blur.lPx,
                                              render::bayerSites(setup.pattern, c));
    if (!levels) {
      out.why = std::string(kNames[c]) + ": " + levels.status().message();
      return;
    }
    ch.levels = *levels;
  }
  render::VirtualObject obj = setup.object;
  if (obj.name == "twin" && facts.markerId >= 0) obj.twinId = facts.markerId;
  render::CompositeOptions copt = setup.options;
  copt.noiseSeed = static_cast<uint64_t>(index) * 0x9E3779B97F4A7C15ull + 1;
  auto result = render::compositeBayerFrame(image, setup.fullScale, obj, req, copt, setup.gl);
  if (!result && setup.gl) {
    out.glFailure = result.status().message();
    result = render::compositeBayerFrame(image, setup.fullScale, obj, req, copt, nullptr);
  }
  if (!result) {
    out.why = result.status().message();
    return;
  }
  out.image = result->image;
  if (!notes.empty()) out.note = out.note.empty() ? notes : out.note + "; " + notes;
}

FrameComposite compositeOneFrameOrThrow(const FrameCompositor& setup, const cv::Mat& image, int64_t index,
                                        const FrameFacts* given) {
  failpoint("composite.frame");
  if (setup.pattern != BayerPattern::kNone) {
    FrameComposite out;
    out.image = image;
    out.facts = given ? *given
                      : factsFromColourEstimate(
                            estimation::colour::estimateBayerFrame(image, &setup.estimationCamera, setup.sizeM,
                                                                   setup.estimator, setup.colourOptions),
                            setup.sizeM, setup.kind);
    const FrameFacts& facts = out.facts;
    if (facts.status != "ok") {
      out.why = "estimate " + facts.status + (facts.message.empty() ? "" : " (" + facts.message + ")");
      return out;
    }
    if (!facts.pose) {
      out.why = "the estimate has no pose";
      return out;
    }
    if (!facts.colour) {
      out.why = "the estimate has no colour fields (R and B) for this Bayer frame";
      return out;
    }
    if (setup.cameraModel && setup.cameraModel->rVariesWithDepth())
      out.note = "the object is drawn with r at the marker centre (r's change across the object is not drawn)";
    compositeBayer(setup, image, index, out);
    return out;
  }
  FrameComposite out;
  out.image = image;
  out.facts = given ? *given
                    : factsFromEstimate(estimation::estimateFrame(image, setup.hasPose ? &setup.estimationCamera : nullptr,
                                                                  setup.sizeM, setup.estimator),
                                        setup.sizeM, setup.kind);
  const FrameFacts& facts = out.facts;
  if (facts.status != "ok") {
    out.why = "estimate " + facts.status + (facts.message.empty() ? "" : " (" + facts.message + ")");
    return out;
  }
  if (!facts.pose) {
    out.why = "the estimate has no pose";
    return out;
  }
  auto levels = render::measureMarkerLevels(image, facts.corners, facts.blur.rPx + facts.blur.lPx);
  if (!levels) {
    out.why = levels.status().message();
    return out;
  }
  render::VirtualObject obj = setup.object;
  if (obj.name == "twin" && facts.markerId >= 0) obj.twinId = facts.markerId;  // same ID as the real one
  render::CompositeRequest req{setup.camera, *facts.pose, facts.blur, *levels};
  if (setup.cameraModel) {
    req.blur.gaussianSigmaPx = std::sqrt(setup.cameraModel->extraGaussVarPx2());
    if (setup.cameraModel->rVariesWithDepth()) {
      std::string names;
      for (const auto& n : setup.cameraModel->depthEffects()) names += (names.empty() ? "" : ", ") + n;
      out.note = names + ": the object is drawn with r at the marker centre (r's change across the object is not drawn)";
    }
  }
  render::CompositeOptions copt = setup.options;
  copt.noiseSeed = static_cast<uint64_t>(index) * 0x9E3779B97F4A7C15ull + 1;
  auto result = render::compositeFrame(image, setup.fullScale, obj, req, copt, setup.gl);
  if (!result && setup.gl) {
    out.glFailure = result.status().message();
    result = render::compositeFrame(image, setup.fullScale, obj, req, copt, nullptr);
  }
  if (!result) {
    out.why = result.status().message();
    return out;
  }
  out.image = result->image;
  return out;
}

}  // namespace

// An exception while drawing (OpenCV, the GL driver's allocations) is this
// frame's failure: it is copied through with the reason, and the session goes on.
FrameComposite compositeOneFrame(const FrameCompositor& setup, const cv::Mat& image, int64_t index,
                                 const FrameFacts* given) {
  try {
    return compositeOneFrameOrThrow(setup, image, index, given);
  } catch (...) {
    FrameComposite out;
    out.image = image;
    if (given) out.facts = *given;
    out.why = statusFromCurrentException("drawing the object").message();
    return out;
  }
}

}  // namespace blurmatch::app

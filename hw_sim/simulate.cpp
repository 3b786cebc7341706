#include "hw_sim/simulate.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <sstream>
#include <thread>
#include <vector>

#include "config/failpoint.h"
#include "config/limits.h"
#include "config/log.h"
#include "config/parallel.h"
#include "hw_sim/key_tree.h"

namespace blurmatch::hwsim {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

uint64_t splitmix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

}  // namespace

Expected<cv::Mat> renderFrameOptical(const Scene& scene, const FrameSpec& f,
                                     const std::function<void(double fraction)>& progress) {
  OpticalFrame of;
  of.rvec = f.rvec;
  of.tvec = f.tvec;
  const SimPsf psf = f.effects.psf();
  of.psf = {f.rPx, f.lPx, f.thetaRad, psf.gaussianSigmaPx};
  of.defocusFocusM = psf.defocusFocusM;
  auto img = renderOptical(renderCamera(scene, f), scene.marker, of, scene.render, progress);
  if (!img) return img.status().withContext(f.where);
  return img;
}

int64_t frameMemoryBytes(const Scene& scene) {
  const int64_t pixels = int64_t(scene.camera.width) * int64_t(scene.camera.height);
  // optical (double) + electrons (double) + read-out (16-bit) + the PNG encoder's copy (16-bit).
  return pixels * (8 + 8 + 2 + 2);
}

Expected<int> jobsWithinMemory(const Scene& scene, int jobs) {
  const int64_t perFrame = frameMemoryBytes(scene);
  if (perFrame > limits::kRenderMemoryBytes)
    return invalidArgument("scene " + scene.name + ": a " + std::to_string(scene.camera.width) + "x" +
                           std::to_string(scene.camera.height) + " frame would need " +
                           std::to_string(perFrame >> 20) + " MiB to render; the budget is " +
                           std::to_string(limits::kRenderMemoryBytes >> 20) +
                           " MiB (docs/input-limits.md): render a smaller camera");
  return static_cast<int>(std::clamp<int64_t>(limits::kRenderMemoryBytes / std::max<int64_t>(perFrame, 1), 1, jobs));
}

Expected<RenderCost> estimateFrameCost(const Scene& scene, const FrameSpec& f) {
  OpticalFrame of;
  of.rvec = f.rvec;
  of.tvec = f.tvec;
  const SimPsf psf = f.effects.psf();
  of.psf = {f.rPx, f.lPx, f.thetaRad, psf.gaussianSigmaPx};
  of.defocusFocusM = psf.defocusFocusM;
  auto c = estimateRenderCost(renderCamera(scene, f), scene.marker, of, scene.render);
  if (!c) return c.status().withContext(f.where);
  return c;
}

namespace {

std::string aboutSeconds(double s) {
  std::ostringstream o;
  if (s >= 1e6)
    o << "about " << std::setprecision(2) << s << " s";
  else if (s >= 10)
    o << "about " << static_cast<int64_t>(std::llround(s)) << " s";
  else
    o << "about " << std::setprecision(2) << s << " s";
  return o.str();
}

// What drives a frame's cost, in the scene's own keys.
std::string costDrivers(const Scene& scene, const FrameSpec& f, const RenderCost& c) {
  std::ostringstream o;
  const int S = scene.render.samplesPerPx;
  const double sigma = f.effects.psf().gaussianSigmaPx;
  auto blur = [&] {
    std::ostringstream b;
    b << "r_px " << f.rPx << ", l_px " << f.lPx;
    if (sigma > 0) b << ", gaussian_blur.sigma_px " << sigma;
    if (c.kernels > 1) b << ", " << c.kernels << " defocus_gradient bins of render.defocus_bin_px " << scene.render.defocusBinPx;
    return b.str();
  };
  if (c.kernelSeconds >= c.scatterSeconds && c.kernelSeconds >= c.samplingSeconds) {
    o << "building the blur kernel (" << blur() << ") on render.samples_per_px " << S << " x " << S
      << " cells a pixel takes " << aboutSeconds(c.kernelSeconds);
  } else if (c.scatterSeconds >= c.samplingSeconds) {
    o << "scattering " << c.sourcePixels << " pixels (camera " << scene.camera.width << "x" << scene.camera.height
      << ", marker size and distance) through a kernel of radius " << c.kernelRadiusPx << " px (" << blur()
      << "), " << c.edgePixels << " of them in render.samples_per_px " << S << " x " << S << " cells, takes "
      << aboutSeconds(c.scatterSeconds);
  } else {
    o << "sampling about " << c.edgePixels << " pixels near an edge at render.samples_per_px " << S << " x " << S
      << " cells and render.edge_subsamples " << scene.render.edgeSubsamples << " x " << scene.render.edgeSubsamples
      << " samples a boundary cell takes " << aboutSeconds(c.samplingSeconds);
  }
  return o.str();
}

}  // namespace

Expected<SceneCost> estimateSceneCost(const Scene& scene) {
  SceneCost total;
  for (size_t i = 0; i < scene.frames.size(); ++i) {
    BM_ASSIGN_OR_RETURN(RenderCost c, estimateFrameCost(scene, scene.frames[i]));
    total.seconds += c.seconds;
    if (i == 0 || c.seconds > total.worstFrameSeconds) {
      total.worstFrameSeconds = c.seconds;
      total.worstFrame = i;
      total.worst = c;
    }
  }
  return total;
}

Status checkFrameCosts(const Scene& scene, bool force) { return checkSceneCost(scene, force, false); }

Status checkSceneCost(const Scene& scene, bool force, bool wholeScene) {
  BM_ASSIGN_OR_RETURN(const SceneCost cost, estimateSceneCost(scene));
  BM_LOG(Sim, Info) << "scene " << scene.name << ": about " << cost.seconds << " s of CPU to render ("
                    << scene.frames.size() << " frames; the costliest, "
                    << scene.frames[cost.worstFrame].where << ", about " << cost.worstFrameSeconds << " s: kernels "
                    << cost.worst.kernelSeconds << " s, sampling " << cost.worst.samplingSeconds << " s, scatter "
                    << cost.worst.scatterSeconds << " s; " << cost.worst.sourcePixels << " source px, about "
                    << cost.worst.edgePixels << " near an edge, kernel radius " << cost.worst.kernelRadiusPx << " px)";
  if (force) return Status::ok();
  const FrameSpec& worst = scene.frames[cost.worstFrame];
  if (cost.worstFrameSeconds > kMaxFrameRenderSeconds)
    return invalidArgument("scene " + scene.name + ": " + worst.where + " would take " +
                           aboutSeconds(cost.worstFrameSeconds) + " of CPU to render, beyond the bound of " +
                           std::to_string(static_cast<int>(kMaxFrameRenderSeconds)) + " s a frame: " +
                           costDrivers(scene, worst, cost.worst) +
                           ". Lower those (docs/hw_sim.md, \"Bounded rendering\"), or give --force to render it anyway");
  if (wholeScene && cost.seconds > kMaxSceneRenderSeconds)
    return invalidArgument("scene " + scene.name + ": its " + std::to_string(scene.frames.size()) + " frames would take " +
                           aboutSeconds(cost.seconds) + " of CPU to render (the costliest, " + worst.where + ", " +
                           aboutSeconds(cost.worstFrameSeconds) + "), beyond the bound of " +
                           std::to_string(static_cast<int>(kMaxSceneRenderSeconds)) +
                           " s a scene: fewer frames (trajectory.frame_count, frames) or cheaper ones (" +
                           costDrivers(scene, worst, cost.worst) + "), or give --force to render it anyway");
  return Status::ok();
}

Expected<cv::Mat> renderFrameImage(const Scene& scene, const FrameSpec& f, bool noise,
                                   const std::function<void(double fraction)>& progress) {
  BM_RETURN_IF_ERROR(jobsWithinMemory(scene, 1).status());
  BM_ASSIGN_OR_RETURN(cv::Mat optical, renderFrameOptical(scene, f, progress));
  SensorEffects se;
  se.effects = renderEffects(scene, f);
  const double effUs = f.effects.effectiveExposureUs(f.exposureUs);
  const double refUs = scene.referenceExposureUs.value_or(f.exposureUs);
  double perAlbedo = scene.paperElectrons / scene.marker.paperAlbedo * (effUs / refUs);
  // An exposure ratio beyond any sensor (a reference exposure of 1e-10 us): the
  // paper's mean far beyond what a Poisson draw or a double takes. The frame is
  // saturated wherever there is light, said once; the signal is held finite.
  const double paperMean = perAlbedo * scene.marker.paperAlbedo;
  if (!std::isfinite(perAlbedo) || paperMean > kPoissonExactMaxMean) {
    std::ostringstream why;
    why << "hw_sim: " << f.where << ": the paper's mean signal would be " << paperMean << " e- ("
        << scene.paperElectrons << " e- x (exposure_us " << f.exposureUs;
    if (effUs != f.exposureUs) why << ", effective " << effUs;
    why << ") / illumination.reference_exposure_us " << refUs << "), beyond the full well of " << scene.sensor.fullWellE
        << " e- by far" << (std::isfinite(perAlbedo) ? "" : " and beyond a double")
        << ": every lit pixel is read out saturated (warned once)";
    warnOnce("simulate.overexposed", why.str());
    perAlbedo = std::isfinite(perAlbedo) ? std::min(perAlbedo, 1e100) : 1e100;
  }
  const cv::Mat e = meanElectrons(optical, perAlbedo, se);
  SensorModel model = scene.sensor;
  model.noise = model.noise && noise;
  return readOut(e, model, se, splitmix64(scene.seed ^ splitmix64(static_cast<uint64_t>(f.index))));
}

session::SessionInfo sessionInfoFor(const Scene& s) {
  session::SessionInfo info;
  info.source = "hw_sim:" + s.name;
  info.camera.width = s.camera.width;
  info.camera.height = s.camera.height;
  info.camera.bitDepth = s.sensor.bitDepth;
  info.camera.pixelFormat = "Mono" + std::to_string(s.sensor.bitDepth);
  info.camera.intrinsics = session::Intrinsics{s.camera.fx, s.camera.fy, s.camera.cx, s.camera.cy, s.camera.distortion};
  session::MarkerInfo m;
  m.sizeM = s.marker.sizeM;
  m.id = s.marker.id;
  info.marker = m;
  json hw = {{"scene", s.name},
             {"seed", s.seed},
             {"marker", {{"ink_albedo", s.marker.inkAlbedo},
                         {"paper_albedo", s.marker.paperAlbedo},
                         {"background_albedo", s.marker.backgroundAlbedo}}},
             {"illumination", {{"paper_electrons", s.paperElectrons}}},
             {"noise", {{"enabled", s.sensor.noise},
                        {"full_well_e", s.sensor.fullWellE},
                        {"read_noise_e", s.sensor.readNoiseE},
                        {"gain_e_per_dn", s.sensor.gain()},
                        {"black_level_dn", s.sensor.blackLevelDn}}},
             {"render", {{"samples_per_px", s.render.samplesPerPx},
                         {"edge_subsamples", s.render.edgeSubsamples},
                         {"defocus_bin_px", s.render.defocusBinPx}}}};
  if (s.referenceExposureUs) hw["illumination"]["reference_exposure_us"] = *s.referenceExposureUs;
  info.extra["hw_sim"] = hw;
  return info;
}

session::FrameRecord frameRecordFor(const FrameSpec& f) {
  session::FrameRecord r;
  r.index = f.index;
  r.timestampNs = f.timestampNs;
  r.exposureUs = f.exposureUs;
  r.gainDb = 0.0;
  r.triggerIndex = f.index;
  r.status = "ok";
  return r;
}

session::TruthRecord truthRecordFor(const Scene& s, const FrameSpec& f) {
  session::TruthRecord t;
  t.index = f.index;
  t.rPx = f.rPx;
  t.lPx = f.lPx;
  t.thetaRad = f.thetaRad;
  t.rvec = f.rvec;
  t.tvec = f.tvec;
  t.effects = truthEffects(s, f);
  t.exposureUs = f.exposureUs;
  return t;
}

Status writeSimulatedSession(const Scene& scene, const fs::path& out, const SimulateOptions& options) {
  session::WriteOptions wo;
  wo.overwrite = options.overwrite;
  // Refused before anything is written when a frame would not fit the memory budget,
  // or the scene's rendering would take beyond its bound (unless forced).
  BM_ASSIGN_OR_RETURN(const int jobs, jobsWithinMemory(scene, std::max(1, options.jobs)));
  BM_RETURN_IF_ERROR(checkSceneCost(scene, options.force));
  BM_ASSIGN_OR_RETURN(auto writer, session::SessionWriter::create(out, sessionInfoFor(scene), wo));
  const int total = static_cast<int>(scene.frames.size());
  // A failure leaves session.json marked incomplete with its reason (info shows it).
  int written = 0;
  auto failed = [&](const Status& s) {
    (void)writer->abandon("simulate failed after " + std::to_string(written) + " of " + std::to_string(total) +
                          " frames: " + s.message());
    return s;
  };
  for (int start = 0; start < total; start += jobs) {
    const int n = std::min(jobs, total - start);
    std::vector<Expected<cv::Mat>> images(static_cast<size_t>(n), Expected<cv::Mat>(internalError("not rendered")));
    parallelFor(static_cast<size_t>(n), n, [&](size_t k) {
      const FrameSpec& f = scene.frames[static_cast<size_t>(start) + k];
      std::function<void(double)> within;
      if (n == 1 && options.progressWithinFrame)
        within = [&, frame = start + 1](double fraction) { options.progressWithinFrame(frame, total, fraction); };
      images[k] = statusFromExceptions("frame " + std::to_string(f.index),
                                       [&] {
                                         failpoint("simulate.render_frame");
                                         return renderFrameImage(scene, f, options.noise, within);
                                       });
    });
    for (int k = 0; k < n; ++k) {
      const FrameSpec& f = scene.frames[static_cast<size_t>(start + k)];
      auto& img = images[static_cast<size_t>(k)];
      if (!img) return failed(img.status());
      if (Status s = writer->writeFrame(frameRecordFor(f), &img.value()); !s) return failed(s);
      if (Status s = writer->writeTruth(truthRecordFor(scene, f)); !s) return failed(s);
      ++written;
      BM_LOG(Sim, Debug) << "frame " << f.index << " written (r " << f.rPx << " px, l " << f.lPx << " px)";
      if (options.progress) options.progress(start + k + 1, total);
    }
  }
  return writer->close();
}

Expected<Scene> sceneFromSession(const fs::path& path) {
  fs::path dir = path;
  if (fs::is_regular_file(path)) dir = path.parent_path();
  if (dir.empty()) dir = ".";
  BM_ASSIGN_OR_RETURN(auto reader, session::SessionReader::open(dir));
  const auto& info = reader.info();
  if (!reader.hasTruth() || reader.truth().empty())
    return invalidArgument((dir / "truth.jsonl").string() + ": missing or empty (nothing to replay)");
  if (!info.camera.intrinsics)
    return invalidArgument((dir / "session.json").string() + ": camera.fx, fy, cx, cy are needed to replay");
  if (!info.marker || !info.marker->sizeM)
    return invalidArgument((dir / "session.json").string() + ": marker.size_m is needed to replay");
  Scene s;
  s.name = info.source.rfind("hw_sim:", 0) == 0 ? info.source.substr(7) : "replay";
  s.camera.width = info.camera.width;
  s.camera.height = info.camera.height;
  const auto& in = *info.camera.intrinsics;
  s.camera.fx = in.fx, s.camera.fy = in.fy, s.camera.cx = in.cx, s.camera.cy = in.cy;
  s.camera.distortion = in.distortion;
  if (info.camera.bitDepth < 8 || info.camera.bitDepth > 16)
    return invalidArgument((dir / "session.json").string() + ": camera.bit_depth " +
                           std::to_string(info.camera.bitDepth) + " cannot be rendered (8..16)");
  s.sensor.bitDepth = info.camera.bitDepth;
  s.marker.sizeM = *info.marker->sizeM;
  s.marker.id = info.marker->id.value_or(0);
  s.paperElectrons = 0.6 * s.sensor.fullWellE;

  // The photometry the original simulation used, when it says.
  if (info.extra.contains("hw_sim") && info.extra["hw_sim"].is_object()) {
    const json& hw = info.extra["hw_sim"];
    BM_RETURN_IF_ERROR(readSimulatorBlock(hw, (dir / "session.json").string() + ": hw_sim", s));
  }

  for (const auto& t : reader.truth()) {
    const std::string where = "truth.jsonl frame " + std::to_string(t.index);
    FrameSpec f;
    f.index = t.index;
    f.where = where;
    f.rPx = t.rPx, f.lPx = t.lPx, f.thetaRad = t.thetaRad;
    f.rvec = t.rvec, f.tvec = t.tvec;
    // frames.jsonl's indices increase (the reader checks it): its line for this
    // frame by binary search, not by a walk over every frame for every truth line.
    const session::FrameRecord* rec = nullptr;
    const auto& frames = reader.frames();
    auto it = std::lower_bound(frames.begin(), frames.end(), t.index,
                               [](const session::FrameRecord& fr, int64_t i) { return fr.index < i; });
    if (it != frames.end() && it->index == t.index) rec = &*it;
    if (rec && rec->exposureUs)
      f.exposureUs = *rec->exposureUs;
    else if (t.exposureUs)
      f.exposureUs = *t.exposureUs;
    else
      return invalidArgument(where + ": no exposure_us in frames.jsonl or truth.jsonl");
    if (rec && rec->timestampNs) f.timestampNs = *rec->timestampNs;
    const KeyTree tree = KeyTree::fromJson(t.effects, (dir / "truth.jsonl").string() + " frame " + std::to_string(t.index));
    BM_ASSIGN_OR_RETURN(f.effects, parseEffects(tree, tree.root(), "effects"));
    if (auto missing = f.effects.missingFromLens()) return tree.error(*missing, "missing");
    Status v = validateFrame(s, f);
    if (!v.isOk()) return invalidArgument(where + ": " + v.message());
    s.frames.push_back(f);
  }
  return s;
}

}  // namespace blurmatch::hwsim

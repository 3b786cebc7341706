#include "hw_sim/simulate.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <iomanip>
#include <sstream>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>

#include "config/bayer.h"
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

namespace {

// What one channel of a frame is rendered with (a monochrome frame: the green
// channel's, which is the base model's): its optics from the colour effects,
// its camera magnified by lateral chromatic aberration (the motion with it),
// its defocus |s r_px + d_c| and the marker's albedos in that channel.
struct ChannelRender {
  ChannelOptics optics;
  OpticalFrame frame;
  PinholeCamera camera;
  MarkerLook look;
};

ChannelRender channelRender(const Scene& scene, const FrameSpec& f, int c) {
  ChannelRender r;
  if (scene.colour()) r.optics = channelOptics(renderEffects(scene, f), static_cast<Channel>(c));
  const SimPsf psf = f.effects.psf();
  r.frame.rvec = f.rvec;
  r.frame.tvec = f.tvec;
  const double rPx = r.optics.axialPx == 0.0 ? f.rPx : std::abs(f.defocusSign * f.rPx + r.optics.axialPx);
  const double lPx = r.optics.lateral == 0.0 ? f.lPx : f.lPx * (1.0 + r.optics.lateral);
  r.frame.psf = {rPx, lPx, f.thetaRad, psf.gaussianSigmaPx};
  r.frame.defocusFocusM = psf.defocusFocusM;
  r.camera = magnified(renderCamera(scene, f), r.optics.lateral);
  r.look = channelLook(scene, c);
  return r;
}

// Two channels whose optical images are the same (a neutral scene's R, G, B).
bool sameOptics(const ChannelRender& a, const ChannelRender& b) {
  return a.frame.psf.rPx == b.frame.psf.rPx && a.frame.psf.lPx == b.frame.psf.lPx && a.camera.fx == b.camera.fx &&
         a.camera.fy == b.camera.fy && a.look.inkAlbedo == b.look.inkAlbedo &&
         a.look.paperAlbedo == b.look.paperAlbedo && a.look.backgroundAlbedo == b.look.backgroundAlbedo;
}

// The channels a frame renders (0 R, 1 G, 2 B; a monochrome frame: G only).
std::vector<int> channelsOf(const Scene& scene) { return scene.colour() ? std::vector<int>{0, 1, 2} : std::vector<int>{1}; }

}  // namespace

Expected<cv::Mat> renderFrameOptical(const Scene& scene, const FrameSpec& f,
                                     const std::function<void(double fraction)>& progress) {
  return renderChannelOptical(scene, f, 1, progress);
}

Expected<cv::Mat> renderChannelOptical(const Scene& scene, const FrameSpec& f, int channel,
                                       const std::function<void(double fraction)>& progress) {
  const ChannelRender r = channelRender(scene, f, channel);
  auto img = renderOptical(r.camera, r.look, r.frame, scene.render, progress);
  if (!img) return img.status().withContext(f.where);
  return img;
}

int64_t frameMemoryBytes(const Scene& scene) {
  const int64_t pixels = int64_t(scene.camera.width) * int64_t(scene.camera.height);
  // optical (double) + electrons (double) + read-out (16-bit) + the PNG encoder's copy (16-bit).
  if (!scene.colour()) return pixels * (8 + 8 + 2 + 2);
  // In colour: three channels' optical and electrons images, the mosaic's
  // electrons and gains, and the read-out (three channels for RGB8) with its copy.
  return pixels * (3 * 8 + 3 * 8 + 8 + 8 + 2 * 6);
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
  // Every channel rendered on its own (a colour frame's channels with the same
  // optics once): their costs add.
  std::vector<ChannelRender> done;
  RenderCost total;
  for (int c : channelsOf(scene)) {
    ChannelRender r = channelRender(scene, f, c);
    if (std::any_of(done.begin(), done.end(), [&](const ChannelRender& d) { return sameOptics(d, r); })) continue;
    auto cost = estimateRenderCost(r.camera, r.look, r.frame, scene.render);
    if (!cost) return cost.status().withContext(f.where);
    if (done.empty()) {
      total = *cost;
    } else {
      total.seconds += cost->seconds;
      total.kernelSeconds += cost->kernelSeconds;
      total.samplingSeconds += cost->samplingSeconds;
      total.scatterSeconds += cost->scatterSeconds;
      total.kernelRadiusPx = std::max(total.kernelRadiusPx, cost->kernelRadiusPx);
      total.kernels += cost->kernels;
    }
    done.push_back(std::move(r));
  }
  return total;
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

namespace {

double paperElectronsPerAlbedo(const Scene& scene, const FrameSpec& f);

// A colour frame (docs/hw_sim.md, "Colour cameras"): R, G and B rendered each
// through its own optics, to mean electrons with the sensor's gain fields; a
// Bayer frame then samples each pixel's own channel (the charge transfer on the
// mosaic, between neighbouring pixels), and reads the mosaic out as one image:
// the noise of each pixel's own signal, white balance's gain of its channel,
// the response, quantisation. RGB8: each channel read out on its own (G with
// the frame's seed, R and B with their own), stored B, G, R (OpenCV's order).
Expected<cv::Mat> renderColourFrame(const Scene& scene, const FrameSpec& f, bool noise,
                                    const std::function<void(double fraction)>& progress, uint64_t seed) {
  SensorEffects se;
  se.effects = renderEffects(scene, f);
  // The brightest channel's paper (under the light's colour) gets the scene's
  // paper_electrons; a neutral scene's every channel is the monochrome frame's.
  double brightest = 0;
  for (size_t c = 0; c < 3; ++c) brightest = std::max(brightest, scene.paperRgb[c] * scene.lightRgb[c]);
  const double perAlbedo = paperElectronsPerAlbedo(scene, f) * scene.marker.paperAlbedo / brightest;
  std::array<ChannelRender, 3> renders;
  std::array<cv::Mat, 3> optical, electrons;
  std::array<double, 3> gains{};
  int rendered = 0;
  for (int c = 0; c < 3; ++c) {
    renders[c] = channelRender(scene, f, c);
    gains[c] = renders[c].optics.gain;
    for (int k = 0; k < c; ++k)
      if (sameOptics(renders[k], renders[c])) optical[c] = optical[k];
    if (optical[c].empty()) {
      std::function<void(double)> within;
      if (progress) within = [&, base = rendered](double fr) { progress((base + fr) / 3.0); };
      BM_ASSIGN_OR_RETURN(optical[c], renderChannelOptical(scene, f, c, within));
      ++rendered;
    }
    electrons[c] = meanElectrons(optical[c], perAlbedo * scene.lightRgb[c], se, /*charge=*/false);
  }
  SensorModel model = scene.sensor;
  model.noise = model.noise && noise;
  const int w = scene.camera.width, h = scene.camera.height;
  if (*scene.colourFormat == PixelFormat::kRGB8) {
    std::vector<cv::Mat> bgr(3);
    for (int c = 0; c < 3; ++c) {
      applyCharge(electrons[c], se);
      const cv::Mat gain(h, w, CV_64FC1, cv::Scalar(gains[c]));
      const uint64_t channelSeed = c == 1 ? seed : splitmix64(seed ^ splitmix64(0x52474238ULL + c));
      bgr[static_cast<size_t>(2 - c)] = readOut(electrons[c], model, se, channelSeed, nullptr,
                                                gains[c] != 1.0 ? &gain : nullptr);
    }
    cv::Mat out;
    cv::merge(bgr, out);
    return out;
  }
  const BayerPattern pattern = pixelFormatBayerPattern(*scene.colourFormat);
  cv::Mat mosaic(h, w, CV_64FC1), gain(h, w, CV_64FC1);
  for (int y = 0; y < h; ++y) {
    double* m = mosaic.ptr<double>(y);
    double* g = gain.ptr<double>(y);
    for (int x = 0; x < w; ++x) {
      // The mosaic's channel (config/bayer.h); kNone: G (a monochrome sensor sees the green channel's image).
      const int c = pattern == BayerPattern::kNone ? 1 : bayerChannelAt(pattern, x, y);
      m[x] = electrons[static_cast<size_t>(c)].ptr<double>(y)[x];
      g[x] = gains[static_cast<size_t>(c)];
    }
  }
  applyCharge(mosaic, se);
  const bool balanced = gains[0] != 1.0 || gains[2] != 1.0;
  return readOut(mosaic, model, se, seed, nullptr, balanced ? &gain : nullptr);
}

}  // namespace

Expected<cv::Mat> renderFrameImage(const Scene& scene, const FrameSpec& f, bool noise,
                                   const std::function<void(double fraction)>& progress) {
  BM_RETURN_IF_ERROR(jobsWithinMemory(scene, 1).status());
  const uint64_t seed = splitmix64(scene.seed ^ splitmix64(static_cast<uint64_t>(f.index)));
  if (scene.colour()) return renderColourFrame(scene, f, noise, progress, seed);
  BM_ASSIGN_OR_RETURN(cv::Mat optical, renderFrameOptical(scene, f, progress));
  SensorEffects se;
  se.effects = renderEffects(scene, f);
  const cv::Mat e = meanElectrons(optical, paperElectronsPerAlbedo(scene, f), se);
  SensorModel model = scene.sensor;
  model.noise = model.noise && noise;
  return readOut(e, model, se, seed);
}

namespace {

// The mean electrons per unit albedo (the green channel's: the paper at its
// paper_electrons), the effective exposure over the reference.
double paperElectronsPerAlbedo(const Scene& scene, const FrameSpec& f) {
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
  return perAlbedo;
}

}  // namespace

session::SessionInfo sessionInfoFor(const Scene& s) {
  session::SessionInfo info;
  info.source = "hw_sim:" + s.name;
  info.camera.width = s.camera.width;
  info.camera.height = s.camera.height;
  info.camera.bitDepth = s.sensor.bitDepth;
  info.camera.pixelFormat =
      s.colour() ? std::string(pixelFormatName(*s.colourFormat)) : "Mono" + std::to_string(s.sensor.bitDepth);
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
  if (s.colour()) {
    // Per channel [R, G, B] (the scene parser reads them back the same way).
    hw["marker"] = {{"ink_albedo", s.inkRgb}, {"paper_albedo", s.paperRgb}, {"background_albedo", s.backgroundRgb}};
    hw["illumination"]["colour"] = s.lightRgb;
  }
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
  // A colour session's focus side (docs/session-format.md, "Colour cameras").
  if (s.colour()) t.extra["defocus_sign"] = f.defocusSign;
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

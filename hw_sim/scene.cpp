#include "hw_sim/scene.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>

#include "config/validators.h"
#include "hw_sim/key_tree.h"
#include "hw_sim/trajectory.h"

extern const std::string_view kHwSimDefaultSceneYaml;

namespace blurmatch::hwsim {

using nlohmann::json;
using R = KeyTree::Range;

std::string_view defaultSceneYaml() { return kHwSimDefaultSceneYaml; }

Status parsePhotometryBlock(const KeyTree& t, const json& j, Scene& s);
Status parseMarkerAlbedos(const KeyTree& t, const json& m, const std::string& p, Scene& s);

Status readSimulatorBlock(const json& hw, const std::string& source, Scene& s) {
  const KeyTree t = KeyTree::fromJson(hw, source);
  BM_RETURN_IF_ERROR(t.checkObject(hw, "", {"scene", "seed", "marker", "illumination", "noise", "render"}));
  if (hw.contains("seed")) {
    if (!hw["seed"].is_number_unsigned()) return t.error("seed", "must be a non-negative integer");
    s.seed = hw["seed"].get<uint64_t>();
  }
  if (hw.contains("marker")) {
    const json& m = hw["marker"];
    BM_RETURN_IF_ERROR(t.checkObject(m, "marker", {"ink_albedo", "paper_albedo", "background_albedo"}));
    BM_RETURN_IF_ERROR(parseMarkerAlbedos(t, m, "marker", s));
  }
  return parsePhotometryBlock(t, hw, s);
}

namespace {

std::array<double, 3> arr3(const std::vector<double>& v) { return {v[0], v[1], v[2]}; }

// A shared validator's finding (config/validators.h) as the scene's error at `block`.
Status refuse(const KeyTree& t, const validators::Check& bad, const std::string& block) {
  return bad ? t.error(block + "." + bad->field, bad->text) : Status::ok();
}

constexpr double kAnyNumber = std::numeric_limits<double>::max();  // finite; the validators judge the value

}  // namespace

// A marker albedo at obj[key]: one number (equal in R, G, B) or a list [R, G, B]
// (a colour camera only), each in [0, 1] (open at 0 for the paper). The green
// value goes to `green`.
Status parseAlbedo(const KeyTree& t, const json& obj, const std::string& p, const std::string& key, double fallback,
                   bool open0, bool colour, Rgb& rgb, double& green) {
  const std::string at = KeyTree::join(p, key);
  if (obj.contains(key) && obj[key].is_array()) {
    BM_ASSIGN_OR_RETURN(auto v, t.vector(obj, p, key, 3, std::nullopt));
    for (size_t c = 0; c < 3; ++c)
      if (!((open0 ? v[c] > 0.0 : v[c] >= 0.0) && v[c] <= 1.0))
        return t.error(at, "[R, G, B]: " + validators::formatValue(v[c]) + " (" + "RGB"[c] + ") is outside " +
                               (open0 ? "(0, 1]" : "[0, 1]"));
    if (!colour && !(v[0] == v[1] && v[1] == v[2]))
      return t.error(at, "a colour ([R, G, B] not all equal) needs a colour camera (camera.pixel_format Bayer.. or RGB8)");
    rgb = {v[0], v[1], v[2]};
  } else {
    BM_ASSIGN_OR_RETURN(double a, t.number(obj, p, key, fallback, R{0.0, 1.0, open0}));
    rgb = {a, a, a};
  }
  green = rgb[1];
  return Status::ok();
}

Status parseMarkerAlbedos(const KeyTree& t, const json& m, const std::string& p, Scene& s) {
  BM_RETURN_IF_ERROR(parseAlbedo(t, m, p, "ink_albedo", s.marker.inkAlbedo, false, s.colour(), s.inkRgb, s.marker.inkAlbedo));
  BM_RETURN_IF_ERROR(
      parseAlbedo(t, m, p, "paper_albedo", s.marker.paperAlbedo, true, s.colour(), s.paperRgb, s.marker.paperAlbedo));
  return parseAlbedo(t, m, p, "background_albedo", s.marker.backgroundAlbedo, false, s.colour(), s.backgroundRgb,
                     s.marker.backgroundAlbedo);
}

MarkerLook channelLook(const Scene& scene, int c) {
  MarkerLook look = scene.marker;
  if (!scene.colour()) return look;
  look.inkAlbedo = scene.inkRgb[static_cast<size_t>(c)];
  look.paperAlbedo = scene.paperRgb[static_cast<size_t>(c)];
  look.backgroundAlbedo = scene.backgroundRgb[static_cast<size_t>(c)];
  return look;
}

namespace {

// A scene's name, in session.json's `source`: far below session.json's 4 MiB.
constexpr size_t kMaxSceneNameBytes = 1024;

Status parseCamera(const KeyTree& t, const json& j, Scene& s) {
  const std::string p = "camera";
  if (!j.contains(p)) return t.error(p, "missing");
  const json& c = j[p];
  BM_RETURN_IF_ERROR(t.checkObject(c, p, {"width", "height", "fx", "fy", "cx", "cy", "distortion", "bit_depth",
                                                "pixel_format"}));
  constexpr int64_t kAnyInt = std::numeric_limits<int32_t>::max();
  BM_ASSIGN_OR_RETURN(int64_t w, t.integer(c, p, "width", std::nullopt, -kAnyInt, kAnyInt));
  BM_ASSIGN_OR_RETURN(int64_t h, t.integer(c, p, "height", std::nullopt, -kAnyInt, kAnyInt));
  BM_RETURN_IF_ERROR(refuse(t, validators::imageSize(double(w), double(h)), p));
  // What the brute-force renderer draws, within the sizes any session may have.
  if (w < 16 || h < 16) return t.error(p + (w < 16 ? ".width" : ".height"), "hw_sim renders frames of 16 px a side or more");
  s.camera.width = static_cast<int>(w);
  s.camera.height = static_cast<int>(h);
  BM_ASSIGN_OR_RETURN(s.camera.fx, t.number(c, p, "fx", std::nullopt, R{-kAnyNumber, kAnyNumber}));
  BM_ASSIGN_OR_RETURN(s.camera.fy, t.number(c, p, "fy", s.camera.fx, R{-kAnyNumber, kAnyNumber}));
  BM_ASSIGN_OR_RETURN(s.camera.cx, t.number(c, p, "cx", (w - 1) / 2.0, R{-kAnyNumber, kAnyNumber}));
  BM_ASSIGN_OR_RETURN(s.camera.cy, t.number(c, p, "cy", (h - 1) / 2.0, R{-kAnyNumber, kAnyNumber}));
  BM_ASSIGN_OR_RETURN(auto d, t.vector(c, p, "distortion", 5, std::vector<double>(5, 0.0)));
  for (size_t i = 0; i < 5; ++i) s.camera.distortion[i] = d[i];
  validators::Intrinsics k;
  k.fx = s.camera.fx, k.fy = s.camera.fy, k.cx = s.camera.cx, k.cy = s.camera.cy;
  for (size_t i = 0; i < 5; ++i) k.distortion[i] = s.camera.distortion[i];
  BM_RETURN_IF_ERROR(refuse(t, validators::intrinsics(k, s.camera.width, s.camera.height), p));
  // camera.pixel_format: a colour camera's PFNC name (its bit depth with it), or Mono<bit_depth>.
  std::optional<std::string> formatName;
  if (c.contains("pixel_format")) {
    BM_ASSIGN_OR_RETURN(formatName, t.string(c, p, "pixel_format", std::nullopt));
  }
  std::optional<PixelFormat> format;
  if (formatName) {
    format = pixelFormatFromName(*formatName);
    if (!format)
      return t.error(p + ".pixel_format", "\"" + *formatName +
                                              "\" is not one hw_sim renders (Mono8, Mono10, Mono12, Mono16, BayerRG8, "
                                              "BayerGR8, BayerGB8, BayerBG8 and their 10-, 12- and 16-bit forms, RGB8)");
  }
  const int64_t formatBits = format ? pixelFormatBitDepth(*format) : 8;
  BM_ASSIGN_OR_RETURN(int64_t bits, t.integer(c, p, "bit_depth", formatBits, -kAnyInt, kAnyInt));
  BM_RETURN_IF_ERROR(refuse(t, validators::bitDepth(double(bits)), p));
  if (format && bits != formatBits)
    return t.error(p + ".bit_depth", std::to_string(bits) + " does not match pixel_format " + *formatName + " (" +
                                         std::to_string(formatBits) + " bits)");
  if (format && pixelFormatIsColour(*format)) s.colourFormat = format;
  if (bits < 8) return t.error(p + ".bit_depth", "hw_sim renders 8 to 16 bits (got " + std::to_string(bits) + ")");
  s.sensor.bitDepth = static_cast<int>(bits);
  return Status::ok();
}

Status parseMarker(const KeyTree& t, const json& j, Scene& s) {
  const std::string p = "marker";
  if (!j.contains(p)) return t.error(p, "missing");
  const json& m = j[p];
  BM_RETURN_IF_ERROR(t.checkObject(m, p, {"size_m", "id", "ink_albedo", "paper_albedo", "background_albedo"}));
  BM_ASSIGN_OR_RETURN(s.marker.sizeM, t.number(m, p, "size_m", std::nullopt, R{-kAnyNumber, kAnyNumber}));
  BM_RETURN_IF_ERROR(refuse(t, validators::markerSize(s.marker.sizeM), p));
  BM_ASSIGN_OR_RETURN(int64_t id, t.integer(m, p, "id", 0, 0, marker::kMaxId));
  s.marker.id = static_cast<int>(id);
  return parseMarkerAlbedos(t, m, p, s);
}

Status parsePhotometry(const KeyTree& t, const json& j, Scene& s) {
  const json empty = json::object();
  const json& il = j.contains("illumination") ? j["illumination"] : empty;
  BM_RETURN_IF_ERROR(t.checkObject(il, "illumination", {"paper_electrons", "reference_exposure_us", "colour"}));
  const json& nz = j.contains("noise") ? j["noise"] : empty;
  BM_RETURN_IF_ERROR(t.checkObject(nz, "noise", {"enabled", "full_well_e", "read_noise_e", "gain_e_per_dn", "black_level_dn"}));
  BM_ASSIGN_OR_RETURN(s.sensor.noise, t.boolean(nz, "noise", "enabled", true));
  BM_ASSIGN_OR_RETURN(s.sensor.fullWellE, t.number(nz, "noise", "full_well_e", 10000.0, R{1.0, 1e7}));
  BM_ASSIGN_OR_RETURN(s.sensor.readNoiseE, t.number(nz, "noise", "read_noise_e", 5.0, R{0.0, 1e4}));
  BM_ASSIGN_OR_RETURN(auto gain, t.optionalNumber(nz, "noise", "gain_e_per_dn", R{0.0, 1e6, true}));
  s.sensor.gainEPerDn = gain.value_or(0.0);
  BM_ASSIGN_OR_RETURN(s.sensor.blackLevelDn, t.number(nz, "noise", "black_level_dn", 0.0, R{0.0, s.sensor.fullScale()}));
  BM_ASSIGN_OR_RETURN(s.paperElectrons,
                      t.number(il, "illumination", "paper_electrons", 0.6 * s.sensor.fullWellE, R{0.0, 1e8, true}));
  BM_ASSIGN_OR_RETURN(s.referenceExposureUs, t.optionalNumber(il, "illumination", "reference_exposure_us", R{0.0, 1e9, true}));
  // The light's colour [R, G, B]: each channel's signal relative to what the
  // paper_electrons give the green one (only the ratios to G matter).
  BM_ASSIGN_OR_RETURN(auto light, t.vector(il, "illumination", "colour", 3, std::vector<double>{1, 1, 1}));
  for (size_t c = 0; c < 3; ++c)
    if (!(light[c] > 0.0 && light[c] <= 1e3))
      return t.error("illumination.colour", "[R, G, B]: " + validators::formatValue(light[c]) + " (" + "RGB"[c] +
                                                ") is outside (0, 1000]");
  if (!s.colour() && !(light[0] == light[1] && light[1] == light[2]))
    return t.error("illumination.colour", "a coloured light needs a colour camera (camera.pixel_format Bayer.. or RGB8)");
  s.lightRgb = {light[0] / light[1], 1.0, light[2] / light[1]};

  const json& rd = j.contains("render") ? j["render"] : empty;
  BM_RETURN_IF_ERROR(t.checkObject(rd, "render", {"samples_per_px", "edge_subsamples", "defocus_bin_px"}));
  BM_ASSIGN_OR_RETURN(int64_t S, t.integer(rd, "render", "samples_per_px", 8, 8, 64));
  BM_ASSIGN_OR_RETURN(int64_t E, t.integer(rd, "render", "edge_subsamples", 8, 1, 32));
  s.render.samplesPerPx = static_cast<int>(S);
  s.render.edgeSubsamples = static_cast<int>(E);
  BM_ASSIGN_OR_RETURN(s.render.defocusBinPx, t.number(rd, "render", "defocus_bin_px", 0.05, R{0.001, 1.0}));
  return Status::ok();
}

double wrapTheta(double theta) {
  double t = std::fmod(theta, std::numbers::pi);
  if (t < 0) t += std::numbers::pi;
  if (t >= std::numbers::pi) t = 0.0;
  return t;
}

Status parseFrames(const KeyTree& t, const json& j, const EffectSet& sceneEffects, int64_t startNs,
                   double periodUs, Scene& s) {
  const json& list = j["frames"];
  if (!list.is_array() || list.empty()) return t.error("frames", "must be a non-empty list of frames");
  int64_t ts = startNs;
  for (size_t i = 0; i < list.size(); ++i) {
    const std::string p = "frames[" + std::to_string(i) + "]";
    const json& f = list[i];
    BM_RETURN_IF_ERROR(t.checkObject(f, p, {"r_px", "l_px", "theta_rad", "rvec", "tvec", "exposure_us", "effects", "dt_ns",
                                             "defocus_sign"}));
    FrameSpec fr;
    fr.index = static_cast<int64_t>(i);
    fr.where = p;
    BM_ASSIGN_OR_RETURN(fr.rPx, t.number(f, p, "r_px", 0.0, R{0.0, 50.0}));
    BM_ASSIGN_OR_RETURN(fr.lPx, t.number(f, p, "l_px", 0.0, R{0.0, 50.0}));
    BM_ASSIGN_OR_RETURN(double theta, t.number(f, p, "theta_rad", 0.0, R{-100.0, 100.0}));
    fr.thetaRad = wrapTheta(theta);
    BM_ASSIGN_OR_RETURN(int64_t sign, t.integer(f, p, "defocus_sign", 1, -1, 1));
    if (sign == 0) return t.error(p + ".defocus_sign", "must be +1 (beyond the plane of best focus) or -1 (in front)");
    fr.defocusSign = static_cast<int>(sign);
    BM_ASSIGN_OR_RETURN(auto rv, t.vector(f, p, "rvec", 3, std::vector<double>{0, 0, 0}));
    BM_ASSIGN_OR_RETURN(auto tv, t.vector(f, p, "tvec", 3, std::nullopt));
    fr.rvec = arr3(rv);
    fr.tvec = arr3(tv);
    BM_ASSIGN_OR_RETURN(fr.exposureUs, t.number(f, p, "exposure_us", 10000.0, R{0.0, 1e8, true}));
    BM_ASSIGN_OR_RETURN(EffectSet own, parseEffects(t, f.contains("effects") ? f["effects"] : json(), p + ".effects"));
    fr.effects = sceneEffects.mergedWith(own);
    if (auto missing = fr.effects.missingFromLens()) return t.error(p + "." + *missing, "missing (needed without a lens)");
    fr.timestampNs = ts;
    // At least 1 ns: the session's timestamps move forward (a repeat is what
    // config/validators.h's timestamp series calls a fault).
    BM_ASSIGN_OR_RETURN(int64_t dt, t.integer(f, p, "dt_ns", static_cast<int64_t>(std::llround(periodUs * 1000.0)), 1,
                                              int64_t{1} << 50));
    ts += dt;
    Status v = validateFrame(s, fr);
    if (!v.isOk()) return t.error(p, v.message());
    s.frames.push_back(fr);
  }
  return Status::ok();
}

}  // namespace

Status parsePhotometryBlock(const KeyTree& t, const json& j, Scene& s) { return parsePhotometry(t, j, s); }

Status validateSensorNoise(const SensorModel& sensor, const std::string& where) {
  auto fmt = [](double v) {
    std::ostringstream o;
    o << v;
    return o.str();
  };
  if (!(sensor.fullWellE >= 1.0 && sensor.fullWellE <= 1e7))
    return invalidArgument(where + ": gives a full well of " + fmt(sensor.fullWellE) +
                           " e-, outside hw_sim's 1..1e7 e- (noise.full_well_e)");
  if (!(sensor.readNoiseE >= 0.0 && sensor.readNoiseE <= 1e4))
    return invalidArgument(where + ": gives a read noise of " + fmt(sensor.readNoiseE) +
                           " e-, outside hw_sim's 0..1e4 e- (noise.read_noise_e)");
  if (sensor.gainEPerDn != 0.0 && !(sensor.gainEPerDn > 0.0 && sensor.gainEPerDn <= 1e6))
    return invalidArgument(where + ": gives a gain of " + fmt(sensor.gainEPerDn) +
                           " e-/DN, outside hw_sim's (0, 1e6] (noise.gain_e_per_dn)");
  return Status::ok();
}

PinholeCamera renderCamera(const Scene& scene, const FrameSpec& frame) {
  PinholeCamera c = scene.camera;
  frame.effects.applyLens(c.distortion);
  return c;
}

PinholeCamera magnified(const PinholeCamera& camera, double lateral) {
  // p0 + (1 + m) (p - p0) about the principal point: the focal lengths scaled
  // (the distortion acts on normalized coordinates, before them).
  PinholeCamera c = camera;
  c.fx *= 1.0 + lateral;
  c.fy *= 1.0 + lateral;
  return c;
}

EffectSet renderEffects(const Scene& scene, const FrameSpec& frame) {
  return frame.effects.withPrincipalPoint(scene.camera.cx, scene.camera.cy);
}

json truthEffects(const Scene& scene, const FrameSpec& frame) { return renderEffects(scene, frame).toJson(); }

Status validateFrame(const Scene& scene, const FrameSpec& f) {
  auto bad = [&](const std::string& m) { return invalidArgument(m); };
  if (!(f.rPx >= 0.0)) return bad("r_px must be >= 0 (got " + std::to_string(f.rPx) + ")");
  if (!(f.lPx >= 0.0)) return bad("l_px must be >= 0 (got " + std::to_string(f.lPx) + ")");
  if (!(f.exposureUs > 0.0)) return bad("exposure_us must be > 0");
  for (size_t i = 0; i < 3; ++i) {
    // A rotation vector is an angle (radians) about an axis: beyond a few turns it
    // is a typing error, and beyond ~1e15 its cosine and sine are noise.
    if (!std::isfinite(f.rvec[i]) || std::abs(f.rvec[i]) > 100.0)
      return bad("rvec[" + std::to_string(i) + "]: " + validators::formatValue(f.rvec[i]) +
                 " is out of range [-100, 100] (radians: an angle about an axis)");
    if (!std::isfinite(f.tvec[i]) || std::abs(f.tvec[i]) > 1e4)
      return bad("tvec[" + std::to_string(i) + "]: " + validators::formatValue(f.tvec[i]) +
                 " is out of range [-10000, 10000] (metres)");
  }
  const PlanePose pose = PlanePose::fromRvecTvec(f.rvec, f.tvec, scene.marker.sizeM);
  const double n0 = pose.R[2], n1 = pose.R[5], n2 = pose.R[8];
  const double zc = pose.toCamera(0, 0)[2];
  if (!(zc > 0.0)) return bad("tvec: the marker is behind the camera (centre depth " + std::to_string(zc) + " m)");
  if (!(n0 * f.tvec[0] + n1 * f.tvec[1] + n2 * f.tvec[2] < 0.0))
    return bad("rvec: the marker's printed side faces away from the camera");
  // Each effect's own checks against this frame (hw_sim/effects/).
  const SimFrameFacts facts{f.exposureUs, f.rPx, zc, scene.camera.width, scene.camera.height};
  const EffectSet effects = renderEffects(scene, f);
  if (auto m = effects.checkFrame(facts)) return bad(*m);
  // Colour (docs/hw_sim.md, "Colour cameras"): each channel's defocus and magnification.
  std::vector<double> magnifications{0.0};
  for (const auto& e : effects.effects())
    if (isColourEffect(e.effect) && !scene.colour())
      return bad("effects." + e.effect->name() +
                 ": a colour effect needs a colour camera (camera.pixel_format Bayer.. or RGB8)");
  if (scene.colour()) {
    for (Channel c : {Channel::kR, Channel::kB}) {
      const ChannelOptics o = channelOptics(effects, c);
      const double rc = std::abs(f.defocusSign * f.rPx + o.axialPx);
      const std::string name = c == Channel::kR ? "R" : "B";
      if (rc > 50.0)
        return bad("effects.chromatic_aberration.axial_px: " + name + "'s defocus radius |" +
                   std::to_string(f.defocusSign) + " * r_px + d| = " + validators::formatValue(rc) +
                   " px is too large to render (at most 50)");
      if (o.axialPx != 0.0 && effects.psf().defocusFocusM)
        return bad("effects.chromatic_aberration.axial_px: axial chromatic aberration with defocus_gradient is not "
                   "rendered in this build (give one of them)");
      magnifications.push_back(o.lateral);
    }
  }
  const double q = marker::kQuietHalfSide;
  constexpr int kSamples = 64;
  for (double m : magnifications) {
  const PinholeCamera cam = magnified(renderCamera(scene, f), m);
  for (int side = 0; side < 4; ++side)
    for (int i = 0; i <= kSamples; ++i) {
      const double s = -q + 2.0 * q * i / kSamples;
      const double x = side == 0 ? s : side == 1 ? q : side == 2 ? -s : -q;
      const double y = side == 0 ? q : side == 1 ? -s : side == 2 ? -q : s;
      const auto pc = pose.toCamera(x, y);
      Vec2 px;
      if (!cam.project(pc, px))
        return bad("tvec: part of the marker's quiet zone is behind the camera (depth " + std::to_string(pc[2]) + " m)");
      if (px.x < -0.5 || px.y < -0.5 || px.x > cam.width - 0.5 || px.y > cam.height - 0.5)
        return bad("the marker's quiet zone leaves the " + std::to_string(cam.width) + "x" + std::to_string(cam.height) +
                   " frame (its border reaches pixel (" + std::to_string(px.x) + ", " + std::to_string(px.y) + ")" +
                   (m != 0.0 ? " in a colour channel magnified by chromatic_aberration's lateral" : "") + ")");
    }
  }
  return Status::ok();
}

Expected<Scene> parseScene(std::string_view text, const std::string& source) {
  BM_ASSIGN_OR_RETURN(KeyTree t, KeyTree::fromYaml(text, source));
  const json& j = t.root();
  BM_RETURN_IF_ERROR(t.checkObject(j, "", {"name", "seed", "camera", "marker", "illumination", "noise", "render",
                                           "timing", "effects", "frames", "trajectory"}));
  Scene s;
  BM_ASSIGN_OR_RETURN(s.name, t.string(j, "", "name", std::string("scene")));
  // The name goes into session.json's `source` (and the hw_sim block): bounded so
  // that the session stays far within session.json's own limit (docs/input-limits.md).
  if (s.name.size() > kMaxSceneNameBytes)
    return t.error("name", std::to_string(s.name.size()) + " bytes long; a scene's name is at most " +
                               std::to_string(kMaxSceneNameBytes) + " bytes");
  BM_ASSIGN_OR_RETURN(int64_t seed, t.integer(j, "", "seed", static_cast<int64_t>(kDefaultSeed), 0,
                                              std::numeric_limits<int64_t>::max()));
  s.seed = static_cast<uint64_t>(seed);
  BM_RETURN_IF_ERROR(parseCamera(t, j, s));
  BM_RETURN_IF_ERROR(parseMarker(t, j, s));
  BM_RETURN_IF_ERROR(parsePhotometry(t, j, s));
  const json empty = json::object();
  const json& tm = j.contains("timing") ? j["timing"] : empty;
  BM_RETURN_IF_ERROR(t.checkObject(tm, "timing", {"start_ns", "frame_period_us"}));
  BM_ASSIGN_OR_RETURN(int64_t startNs, t.integer(tm, "timing", "start_ns", kDefaultStartNs, 0,
                                                 std::numeric_limits<int64_t>::max() / 2));
  BM_ASSIGN_OR_RETURN(double periodUs, t.number(tm, "timing", "frame_period_us", 33333.0, R{0.0, 1e9, true}));
  BM_ASSIGN_OR_RETURN(EffectSet effects, parseEffects(t, j.contains("effects") ? j["effects"] : json(), "effects"));

  const bool hasFrames = j.contains("frames"), hasTrajectory = j.contains("trajectory");
  if (hasFrames == hasTrajectory) return t.error("", "give exactly one of `frames` (a list) and `trajectory`");
  if (hasFrames) {
    BM_RETURN_IF_ERROR(parseFrames(t, j, effects, startNs, periodUs, s));
  } else {
    BM_RETURN_IF_ERROR(expandTrajectory(t, j["trajectory"], effects, startNs, periodUs, s));
  }
  return s;
}

}  // namespace blurmatch::hwsim

// The diagnose loop's power, measured (docs/diagnose.md, "Power, measured"): hw_sim
// sessions with one or two hidden session-scope effects drawn at random from a fixed
// seed, each run through the loop as a user would (diagnose, then diagnose --effects
// +named as its verdict directs, at most 3 steps, --save-model at every step, then
// estimate --model against truth.jsonl), everything through the blurmatch binary.
//
// Header-only so that bench_sweep.cpp (the on-demand bench) and
// tests/integration/test_bench_sweep.cpp (a few of its sessions) run the same code;
// the caller gives the way to run the binary.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <numbers>
#include <optional>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "bench/estimation_bench_support.h"

namespace blurmatch::bench::sweep {

namespace fs = std::filesystem;

struct RunResult {
  int exitCode = -1;
  std::string out, err;
};
// Runs the blurmatch binary with these arguments (no shell).
using Runner = std::function<RunResult(const std::vector<std::string>& args)>;

// The camera every session is rendered for (the model-loop tests' camera).
constexpr int kWidth = 640, kHeight = 480;
constexpr double kFx = 800.0, kCx = 319.5, kCy = 239.5;

// One hidden effect: its kind, its parameters as a scene writes them, and one
// number that says how strong it is (the table's "strength").
struct HiddenEffect {
  std::string kind;
  nlohmann::json params;  // {"gamma": 1.6}, {"coeffs": [...]}, ...
  double strength = 0;    // |gamma - 1|, |k1|, sigma_px, |k1| of the lens, fraction, r's change over 10 cm
  std::string label;      // "gamma 1.60", for the tables
};

// The effects hw_sim renders that a session may hide, and whether diagnose can
// name them (sensor_crosstalk is outside the vocabulary: the loop must end
// "unexplained" instead). exposure_offset is left out: it needs --motion
// exposure and a trajectory, which this sweep does not render.
inline const std::vector<std::string>& kinds() {
  static const std::vector<std::string> k{"response_curve", "vignetting",       "gaussian_blur",
                                          "lens_distortion", "defocus_gradient", "sensor_crosstalk"};
  return k;
}
inline bool nameable(const std::string& kind) { return kind != "sensor_crosstalk"; }

struct SessionSpec {
  int index = 0;
  uint32_t seed = 0;
  std::vector<HiddenEffect> effects;
  int frames = 0;
  std::string yaml;
};

inline std::string fmt(double v, int digits = 3) {
  char b[48];
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

// Whether the marker's quiet zone (0.15 m square) at pose (rvec, tvec) projects
// at least `margin` px inside the frame (Rodrigues' formula; a pinhole with
// radial distortion k1, k2).
inline bool quietZoneInside(const std::array<double, 3>& rvec, const std::array<double, 3>& t, double margin,
                            double k1 = 0, double k2 = 0) {
  const double th = std::sqrt(rvec[0] * rvec[0] + rvec[1] * rvec[1] + rvec[2] * rvec[2]);
  const double k[3] = {rvec[0] / th, rvec[1] / th, rvec[2] / th}, c = std::cos(th), s = std::sin(th);
  for (double a : {-0.075, 0.075})
    for (double b : {-0.075, 0.075}) {
      const double p[3] = {a, b, 0};
      const double kp = k[0] * p[0] + k[1] * p[1] + k[2] * p[2];
      const double kxp[3] = {k[1] * p[2] - k[2] * p[1], k[2] * p[0] - k[0] * p[2], k[0] * p[1] - k[1] * p[0]};
      double q[3];
      for (int i = 0; i < 3; ++i) q[i] = p[i] * c + kxp[i] * s + k[i] * kp * (1 - c) + t[i];
      if (q[2] <= 0) return false;
      // Through a hidden lens (radial k1, k2): its corners move out or in.
      const double x = q[0] / q[2], y = q[1] / q[2], r2 = x * x + y * y, g = 1 + k1 * r2 + k2 * r2 * r2;
      const double u = kFx * g * x + kCx, v = kFx * g * y + kCy;
      if (u < margin || v < margin || u > kWidth - 1 - margin || v > kHeight - 1 - margin) return false;
    }
  return true;
}

// Session `index` of the sweep with base seed `seed`: one or two distinct
// effects, their strengths, 8-12 frames with the marker anywhere in the frame
// (mostly whole; a frame that cuts it is `partial` and not counted).
inline SessionSpec drawSession(uint32_t seed, int index) {
  std::mt19937 rng(seed * 1000003u + static_cast<uint32_t>(index) * 7919u + 17u);
  auto uni = [&](double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng); };
  SessionSpec s;
  s.index = index;
  s.seed = seed + static_cast<uint32_t>(index);
  const int count = uni(0, 1) < 0.5 ? 1 : 2;
  std::vector<std::string> pool = kinds();
  std::shuffle(pool.begin(), pool.end(), rng);
  for (int e = 0; e < count; ++e) {
    HiddenEffect h;
    h.kind = pool[e];
    if (h.kind == "response_curve") {
      // Brighter and darker responses, never within 10 % of linear.
      const double g = uni(0, 1) < 0.75 ? uni(1.1, 2.5) : uni(0.55, 0.9);
      h.params = {{"gamma", g}};
      h.strength = std::abs(g - 1);
      h.label = "gamma " + fmt(g, 2);
    } else if (h.kind == "vignetting") {
      const double cx = uni(0.2, 0.8) * kWidth, cy = uni(0.2, 0.8) * kHeight;
      // hw_sim wants the gain above 0.05 out to the farthest corner.
      const double halfDiag = 0.5 * std::hypot(kWidth, kHeight);
      const double far = std::hypot(std::max(cx, kWidth - 1 - cx), std::max(cy, kHeight - 1 - cy)) / halfDiag;
      const double k1 = -uni(0.05, std::min(0.5, 0.85 / (far * far)));
      h.params = {{"k1", k1}, {"k2", 0.0}, {"cx", cx}, {"cy", cy}};
      h.strength = -k1;
      h.label = "k1 " + fmt(k1, 3) + " at (" + fmt(cx, 0) + ", " + fmt(cy, 0) + ")";
    } else if (h.kind == "gaussian_blur") {
      const double sg = uni(0.3, 1.5);
      h.params = {{"sigma_px", sg}};
      h.strength = sg;
      h.label = "sigma " + fmt(sg, 2) + " px";
    } else if (h.kind == "lens_distortion") {
      const double k1 = (uni(0, 1) < 0.6 ? -1 : 1) * uni(0.03, 0.3), k2 = uni(-0.05, 0.05);
      h.params = {{"coeffs", {k1, k2, 0.0, 0.0, 0.0}}};
      h.strength = std::abs(k1);
      h.label = "k1 " + fmt(k1, 3) + " k2 " + fmt(k2, 3);
    } else if (h.kind == "defocus_gradient") {
      // Focus nearer or farther than the marker (0.55-0.8 m).
      const double f = uni(0, 1) < 0.5 ? uni(0.3, 0.45) : uni(1.2, 3.0);
      h.params = {{"focus_m", f}};
      const double z = 0.65;  // r's relative change over 10 cm of depth at the sweep's mid depth
      h.strength = 0.1 / (z * z * std::abs(1 / f - 1 / z));
      h.label = "focus " + fmt(f, 2) + " m";
    } else {
      const double fr = uni(0.05, 0.3);
      h.params = {{"fraction", fr}};
      h.strength = fr;
      h.label = "fraction " + fmt(fr, 3);
    }
    s.effects.push_back(h);
  }
  s.frames = 8 + static_cast<int>(uni(0, 5) * 0.99999);
  std::ostringstream y;
  y << "# bench_sweep session " << index << " (base seed " << seed << ")\n"
    << "name: sweep_" << index << "\nseed: " << s.seed << "\n"
    << "camera: {width: " << kWidth << ", height: " << kHeight << ", fx: " << kFx << ", fy: " << kFx
    << ", cx: " << kCx << ", cy: " << kCy << ", distortion: [0, 0, 0, 0, 0], bit_depth: 8}\n"
    << "marker: {size_m: 0.10, id: 7, ink_albedo: 0.05, paper_albedo: 0.85, background_albedo: 0.30}\n"
    << "illumination: {paper_electrons: 6000, reference_exposure_us: 8000}\n"
    << "noise: {enabled: true, full_well_e: 10000, read_noise_e: 5.0}\n";
  nlohmann::json effects = nlohmann::json::object();
  for (const auto& h : s.effects) effects[h.kind] = h.params;
  y << "effects: " << effects.dump() << "\nframes:\n";
  double lensK1 = 0, lensK2 = 0;
  for (const auto& h : s.effects)
    if (h.kind == "lens_distortion") lensK1 = h.params["coeffs"][0].get<double>(), lensK2 = h.params["coeffs"][1].get<double>();
  for (int f = 0; f < s.frames; ++f) {
    const double r = uni(0.3, 3.0), l = uni(0, 1) < 0.3 ? 0.0 : uni(0.2, 3.0), th = uni(0, std::numbers::pi);
    // The marker's centre anywhere its quiet zone (half side 0.75 x 0.10 m) stays
    // 8 px inside the frame (hw_sim refuses a quiet zone that leaves it): drawn
    // again until it does.
    double z = 0, u = 0, v = 0, rx = 0, ry = 0, rz = 0;
    for (int attempt = 0; attempt < 1000; ++attempt) {
      z = uni(0.55, 0.8), u = uni(0, kWidth), v = uni(0, kHeight);
      rx = std::numbers::pi - uni(0, 0.3), ry = uni(-0.3, 0.3), rz = uni(-0.6, 0.6);
      if (quietZoneInside({rx, ry, rz}, {(u - kCx) * z / kFx, (v - kCy) * z / kFx, z}, 8.0, lensK1, lensK2)) break;
    }
    y << "  - {r_px: " << fmt(r, 4) << ", l_px: " << fmt(l, 4) << ", theta_rad: " << fmt(th, 4) << ", rvec: ["
      << fmt(rx, 4) << ", " << fmt(ry, 4) << ", " << fmt(rz, 4) << "], tvec: [" << fmt((u - kCx) * z / kFx, 5) << ", "
      << fmt((v - kCy) * z / kFx, 5) << ", " << fmt(z, 4) << "], exposure_us: 8000}\n";
  }
  s.yaml = y.str();
  return s;
}

struct Step {
  std::vector<std::string> model;  // the effects added to the base model
  std::optional<std::string> missing;
  bool unexplained = false;
  double chi2Dof = 0, bound = 0;
  bool ok = false;  // diagnose ran and wrote its JSON
};

struct ZScore {
  std::string param;  // effect.param (coeffs[i])
  double fitted = 0, sigma = 0, truth = 0, z = 0;
};

// One ok frame's truth against its 95 % intervals (-1: no interval).
struct FrameHit {
  double trueR = 0, trueL = 0;
  int rHit = -1, lHit = -1;
  double sdModelR = NAN;  // the camera model's share of r's sd (psf.sd_model), where the estimate gives it
};

struct SessionResult {
  SessionSpec spec;
  std::vector<Step> steps;
  std::vector<std::string> named, falseNamed, missed;
  double chi2DofAfter = NAN, boundAfter = NAN;
  bool unexplainedAfter = false;
  // estimate --model (the last step's model) against truth: medians of |error| over
  // the ok frames, the worst distance error (%), the 95 % intervals' hits.
  int okFrames = 0, partialFrames = 0, otherFrames = 0;
  double medR = NAN, medL = NAN, worstDistPct = NAN;
  double plainMedR = NAN, plainMedL = NAN, plainWorstDistPct = NAN;  // without a model
  int coverRHits = 0, coverLHits = 0, coverRN = 0, coverLN = 0;
  std::vector<FrameHit> frames, plainFrames;  // with the model, and without
  std::vector<ZScore> z;
  std::string error;  // a step that failed to run, with its stderr
  double wallS = 0;
};

inline std::string joinNames(const std::vector<std::string>& v, const char* sep = ",") {
  std::string s;
  for (size_t i = 0; i < v.size(); ++i) s += (i ? sep : "") + v[i];
  return s;
}

inline std::string readFile(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

struct Accuracy {
  int ok = 0, partial = 0, other = 0;
  double medR = NAN, medL = NAN, worstDistPct = NAN;
  int rHits = 0, lHits = 0, rN = 0, lN = 0;
  std::vector<FrameHit> frames;
};

// An estimate JSON against truth.jsonl.
inline Accuracy accuracy(const nlohmann::json& est, const std::vector<nlohmann::json>& truth) {
  Accuracy a;
  std::vector<double> er, el;
  double worst = 0;
  for (const auto& f : est.at("frames")) {
    const std::string status = f.value("status", "");
    if (status == "partial") ++a.partial;
    if (status != "ok") {
      if (status != "partial") ++a.other;
      continue;
    }
    const size_t i = f.at("index").get<size_t>();
    if (i >= truth.size()) continue;
    const auto& t = truth[i];
    const double tr = t.at("r_px").get<double>(), tl = t.at("l_px").get<double>();
    const auto& psf = f.at("psf");
    er.push_back(std::abs(psf.at("r_px").get<double>() - tr));
    el.push_back(std::abs(psf.at("l_px").get<double>() - tl));
    const auto tv = t.at("tvec").get<std::vector<double>>(), ev = f.at("pose").at("tvec").get<std::vector<double>>();
    const double dt = std::hypot(tv[0], tv[1], tv[2]), de = std::hypot(ev[0], ev[1], ev[2]);
    worst = std::max(worst, 100 * std::abs(de - dt) / dt);
    ++a.ok;
    FrameHit fh;
    fh.trueR = tr, fh.trueL = tl;
    if (psf.contains("interval95") && psf["interval95"].is_object()) {
      const auto& iv = psf["interval95"];
      auto hit = [](const nlohmann::json& range, double v) {
        return range.is_array() && range.size() == 2 && range[0].get<double>() <= v && v <= range[1].get<double>();
      };
      if (iv.contains("r_px") && iv["r_px"].is_array()) ++a.rN, a.rHits += fh.rHit = hit(iv["r_px"], tr);
      if (iv.contains("l_px") && iv["l_px"].is_array()) ++a.lN, a.lHits += fh.lHit = hit(iv["l_px"], tl);
    }
    if (psf.contains("sd_model") && psf["sd_model"].is_object()) fh.sdModelR = psf["sd_model"].value("r_px", NAN);
    a.frames.push_back(fh);
  }
  if (a.ok) a.medR = median(er), a.medL = median(el), a.worstDistPct = worst;
  return a;
}

// The z-scores of every session parameter the model fitted, against the hidden
// value (a falsely named effect's truth is its neutral value).
inline std::vector<ZScore> zScores(const nlohmann::json& diagnosis, const SessionSpec& spec) {
  std::vector<ZScore> out;
  if (!diagnosis.contains("params")) return out;
  auto truthOf = [&](const std::string& effect) -> nlohmann::json {
    for (const auto& h : spec.effects)
      if (h.kind == effect) return h.params;
    return nlohmann::json();
  };
  const std::set<std::string> base{"defocus", "motion", "pixel_aperture", "photometry"};
  for (const auto& [effect, params] : diagnosis["params"].items()) {
    if (base.count(effect) || !params.is_object()) continue;
    const nlohmann::json t = truthOf(effect);
    for (const auto& [name, value] : params.items()) {
      if (name.size() > 6 && name.compare(name.size() - 6, 6, "_sigma") == 0) continue;
      const std::string sname = name + "_sigma";
      if (!params.contains(sname)) continue;
      auto neutral = [&](const std::string& n) {
        if (effect == "response_curve" && n == "gamma") return 1.0;
        if (effect == "vignetting" && n == "cx") return kCx;
        if (effect == "vignetting" && n == "cy") return kCy;
        return 0.0;
      };
      if (value.is_array()) {
        for (size_t i = 0; i < value.size(); ++i) {
          ZScore z;
          z.param = effect + "." + name + "[" + std::to_string(i) + "]";
          z.fitted = value[i].get<double>();
          z.sigma = params[sname][i].get<double>();
          z.truth = t.is_object() && t.contains(name) ? t[name][i].get<double>() : neutral(name);
          z.z = z.sigma > 0 ? (z.fitted - z.truth) / z.sigma : NAN;
          out.push_back(z);
        }
      } else if (value.is_number()) {
        ZScore z;
        z.param = effect + "." + name;
        z.fitted = value.get<double>();
        z.sigma = params[sname].get<double>();
        z.truth = t.is_object() && t.contains(name) ? t[name].get<double>() : neutral(name);
        z.z = z.sigma > 0 ? (z.fitted - z.truth) / z.sigma : NAN;
        out.push_back(z);
      }
    }
  }
  return out;
}

// Renders the session (unless `dir` already holds this very scene) and runs the
// loop. `run` runs the binary; `estimateJobs` frames estimated at once.
// `reuse`: the outputs a previous run left in `dir` are read again and nothing is
// run (a session without them is an error: "not run").
inline SessionResult runSession(const SessionSpec& spec, const fs::path& dir, const Runner& run,
                                int estimateJobs = 1, bool reuse = false) {
  SessionResult res;
  res.spec = spec;
  const fs::path scene = dir / "scene.yaml", sdir = dir / "session", loop = dir / "loop";
  const bool cached = fs::exists(sdir / "session.json") && fs::exists(scene) && readFile(scene) == spec.yaml;
  if (reuse && (!cached || !fs::exists(loop / "estimate-plain.json"))) {
    res.error = "not run (no complete outputs in " + dir.string() + ")";
    return res;
  }
  if (!cached) {
    fs::remove_all(dir);
    fs::create_directories(dir);
    std::ofstream(scene, std::ios::binary) << spec.yaml;
    const RunResult r = run({"simulate", "--scene", scene.string(), "--out", sdir.string()});
    if (r.exitCode != 0) {
      res.error = "simulate: exit " + std::to_string(r.exitCode) + ": " + r.err;
      return res;
    }
  }
  if (!reuse) {
    fs::remove_all(loop);
    fs::create_directories(loop);
  }
  std::vector<nlohmann::json> truth;
  {
    std::istringstream lines(readFile(sdir / "truth.jsonl"));
    for (std::string line; std::getline(lines, line);)
      if (!line.empty()) truth.push_back(nlohmann::json::parse(line));
  }
  std::set<std::string> hidden;
  for (const auto& h : spec.effects) hidden.insert(h.kind);
  std::vector<std::string> added;
  nlohmann::json last;
  fs::path model;
  for (int k = 0; k < 3; ++k) {
    Step st;
    st.model = added;
    const fs::path json = loop / ("d" + std::to_string(k) + ".json"), m = loop / ("m" + std::to_string(k) + ".yaml");
    std::vector<std::string> args{"diagnose", sdir.string(), "--json", json.string(), "--save-model", m.string()};
    if (!added.empty()) {
      std::string list;
      for (const auto& e : added) list += (list.empty() ? "+" : ",+") + e;
      args.push_back("--effects");
      args.push_back(list);
    }
    const RunResult r = run(args);
    if (r.exitCode != 0 || !fs::exists(json)) {
      res.error = "diagnose step " + std::to_string(k) + ": exit " + std::to_string(r.exitCode) + ": " + r.err;
      res.steps.push_back(st);
      break;
    }
    last = nlohmann::json::parse(readFile(json));
    model = m;
    const auto& v = last.at("verdict");
    st.ok = true;
    if (v.contains("missing_effect") && v["missing_effect"].is_string()) st.missing = v["missing_effect"].get<std::string>();
    st.unexplained = v.value("unexplained", false);
    st.chi2Dof = last.value("chi2_dof", NAN);
    st.bound = v.value("bound_chi2_dof", NAN);
    res.steps.push_back(st);
    if (!st.missing || std::find(added.begin(), added.end(), *st.missing) != added.end()) break;
    added.push_back(*st.missing);
    (hidden.count(*st.missing) ? res.named : res.falseNamed).push_back(*st.missing);
  }
  for (const auto& h : spec.effects)
    if (nameable(h.kind) && std::find(res.named.begin(), res.named.end(), h.kind) == res.named.end())
      res.missed.push_back(h.kind);
  if (!res.steps.empty() && res.steps.back().ok) {
    res.chi2DofAfter = res.steps.back().chi2Dof;
    res.boundAfter = res.steps.back().bound;
    res.unexplainedAfter = res.steps.back().unexplained;
    res.z = zScores(last, spec);
  }
  if (!res.error.empty()) return res;
  // The estimate with the model the loop ended on (the base model's file when nothing was added), and without.
  const std::string jobs = std::to_string(std::max(1, estimateJobs));
  const fs::path e1 = loop / "estimate-model.json", e0 = loop / "estimate-plain.json";
  RunResult r = run({"estimate", sdir.string(), "--model", model.string(), "--json", e1.string(), "--jobs", jobs});
  if (r.exitCode != 0 || !fs::exists(e1)) {
    res.error = "estimate --model: exit " + std::to_string(r.exitCode) + ": " + r.err;
    return res;
  }
  const Accuracy a = accuracy(nlohmann::json::parse(readFile(e1)), truth);
  res.okFrames = a.ok, res.partialFrames = a.partial, res.otherFrames = a.other;
  res.medR = a.medR, res.medL = a.medL, res.worstDistPct = a.worstDistPct;
  res.coverRHits = a.rHits, res.coverLHits = a.lHits, res.coverRN = a.rN, res.coverLN = a.lN;
  res.frames = a.frames;
  r = run({"estimate", sdir.string(), "--json", e0.string(), "--jobs", jobs});
  if (r.exitCode == 0 && fs::exists(e0)) {
    const Accuracy p = accuracy(nlohmann::json::parse(readFile(e0)), truth);
    res.plainMedR = p.medR, res.plainMedL = p.medL, res.plainWorstDistPct = p.worstDistPct;
    res.plainFrames = p.frames;
  }
  return res;
}

// The bar for one session: every hidden effect named (crosstalk left
// "unexplained"), no false effect, chi2/dof <= 1.05 (crosstalk: unexplained), and
// the estimate back to r 0.05 / l 0.08 px / distance 0.03 %.
inline bool hasCrosstalk(const SessionResult& s) {
  for (const auto& h : s.spec.effects)
    if (!nameable(h.kind)) return true;
  return false;
}
inline bool namedAll(const SessionResult& s) {
  return s.error.empty() && s.missed.empty() && s.falseNamed.empty() && (!hasCrosstalk(s) || s.unexplainedAfter);
}
inline bool accurate(const SessionResult& s) {
  return s.okFrames > 0 && s.medR <= 0.05 && s.medL <= 0.08 && s.worstDistPct <= 0.03;
}

inline nlohmann::json toJson(const SessionResult& s) {
  nlohmann::json j;
  j["index"] = s.spec.index;
  j["seed"] = s.spec.seed;
  j["frames"] = s.spec.frames;
  for (const auto& h : s.spec.effects)
    j["hidden"].push_back({{"effect", h.kind}, {"params", h.params}, {"strength", h.strength}, {"label", h.label}});
  for (const auto& st : s.steps)
    j["steps"].push_back({{"model", st.model},
                          {"missing_effect", st.missing ? nlohmann::json(*st.missing) : nlohmann::json()},
                          {"unexplained", st.unexplained},
                          {"chi2_dof", st.chi2Dof},
                          {"bound_chi2_dof", st.bound}});
  j["named"] = s.named;
  j["false_named"] = s.falseNamed;
  j["missed"] = s.missed;
  j["chi2_dof_after"] = s.chi2DofAfter;
  j["bound_after"] = s.boundAfter;
  j["unexplained_after"] = s.unexplainedAfter;
  j["estimate"] = {{"ok_frames", s.okFrames},
                   {"partial_frames", s.partialFrames},
                   {"other_frames", s.otherFrames},
                   {"median_abs_r_px", s.medR},
                   {"median_abs_l_px", s.medL},
                   {"worst_distance_pct", s.worstDistPct},
                   {"without_model", {{"median_abs_r_px", s.plainMedR},
                                      {"median_abs_l_px", s.plainMedL},
                                      {"worst_distance_pct", s.plainWorstDistPct}}},
                   {"r_interval_hits", s.coverRHits},
                   {"r_intervals", s.coverRN},
                   {"l_interval_hits", s.coverLHits},
                   {"l_intervals", s.coverLN}};
  for (const auto& z : s.z)
    j["z"].push_back({{"param", z.param}, {"fitted", z.fitted}, {"sigma", z.sigma}, {"truth", z.truth}, {"z", z.z}});
  j["error"] = s.error;
  j["wall_s"] = s.wallS;
  return j;
}

inline double meanOf(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? NAN : s / static_cast<double>(v.size());
}
inline double sdOf(const std::vector<double>& v) {
  if (v.size() < 2) return NAN;
  const double m = meanOf(v);
  double s = 0;
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / static_cast<double>(v.size() - 1));
}

// The 95 % intervals' coverage of r and l in cells of true r (the sweep draws r
// 0.3 to 3 px), with the loop's model: over the sessions with each effect, over
// the sessions whose loop named exactly their effects (no crosstalk: the model
// is then the true one), and, for comparison, the same sessions without a model.
inline std::string coverageByCell(const std::vector<SessionResult>& all) {
  constexpr int kCells = 6;
  constexpr double kR0 = 0.3, kWidth = 0.45;
  auto cellOf = [&](double r) { return std::clamp(static_cast<int>((r - kR0) / kWidth), 0, kCells - 1); };
  struct Count {
    int rh = 0, rn = 0, lh = 0, ln = 0;
  };
  auto add = [&](std::array<Count, kCells + 1>& c, const std::vector<FrameHit>& frames) {
    for (const auto& f : frames) {
      for (int k : {cellOf(f.trueR), kCells}) {
        if (f.rHit >= 0) ++c[k].rn, c[k].rh += f.rHit;
        if (f.lHit >= 0) ++c[k].ln, c[k].lh += f.lHit;
      }
    }
  };
  auto cell = [](int h, int n) { return n ? fmt(100.0 * h / n, 0) + " % (" + std::to_string(n) + ")" : std::string("-"); };
  std::ostringstream o;
  o << "### 95 % coverage of r / l by cell of true r (frames in brackets)\n\n| sessions | estimate |";
  for (int k = 0; k < kCells; ++k) o << " r " << fmt(kR0 + k * kWidth, 2) << "-" << fmt(kR0 + (k + 1) * kWidth, 2) << " |";
  o << " all |\n| --- | --- |";
  for (int k = 0; k <= kCells; ++k) o << " --- |";
  o << "\n";
  auto row = [&](const std::string& label, const std::function<bool(const SessionResult&)>& take, bool plain) {
    std::array<Count, kCells + 1> c{};
    for (const auto& s : all)
      if (take(s)) add(c, plain ? s.plainFrames : s.frames);
    if (!c[kCells].rn && !c[kCells].ln) return;
    o << "| " << label << " | " << (plain ? "without model" : "with the model") << " |";
    for (int k = 0; k <= kCells; ++k) o << " " << cell(c[k].rh, c[k].rn) << " / " << cell(c[k].lh, c[k].ln) << " |";
    o << "\n";
  };
  for (const auto& kind : kinds()) {
    auto has = [&](const SessionResult& s) {
      for (const auto& h : s.spec.effects)
        if (h.kind == kind) return true;
      return false;
    };
    row(kind, has, false);
    row(kind + ", named exactly", [&](const SessionResult& s) { return has(s) && namedAll(s) && !hasCrosstalk(s); },
        false);
  }
  auto exact = [](const SessionResult& s) { return namedAll(s) && !hasCrosstalk(s); };
  row("every session", [](const SessionResult&) { return true; }, false);
  row("named exactly, no crosstalk", exact, false);
  row("named exactly, no crosstalk", exact, true);
  return o.str();
}

// The markdown the docs need: one line a session, then per effect, per
// parameter's z-scores, the intervals' coverage, the bar.
inline std::string tables(const std::vector<SessionResult>& all) {
  std::ostringstream o;
  auto num = [](double v, int d) { return std::isfinite(v) ? fmt(v, d) : std::string("-"); };
  o << "### Sessions\n\n| # | frames | hidden | named in order | false | chi2/dof after (bound) | r err | l err "
       "| dist % | without model r / l / dist % | ok / partial |\n"
       "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n";
  for (const auto& s : all) {
    std::string hidden;
    for (const auto& h : s.spec.effects) hidden += (hidden.empty() ? "" : "; ") + h.kind + " " + h.label;
    o << "| " << s.spec.index << " | " << s.spec.frames << " | " << hidden << " | "
      << (s.named.empty() ? "none" : joinNames(s.named, ", ")) << " | "
      << (s.falseNamed.empty() ? "-" : joinNames(s.falseNamed, ", ")) << " | " << num(s.chi2DofAfter, 3) << " ("
      << num(s.boundAfter, 3) << ")" << (s.unexplainedAfter ? " unexplained" : "") << " | " << num(s.medR, 3) << " | "
      << num(s.medL, 3) << " | " << num(s.worstDistPct, 4) << " | " << num(s.plainMedR, 3) << " / "
      << num(s.plainMedL, 3) << " / " << num(s.plainWorstDistPct, 3) << " | " << s.okFrames << " / "
      << s.partialFrames << (s.error.empty() ? "" : " | error: " + s.error.substr(0, 120)) << " |\n";
  }
  // Per effect.
  o << "\n### Per effect\n\n| effect | sessions | named | smallest named | largest missed | sessions with a false "
       "effect | median r err | median l err | median worst dist % | r / l 95 % coverage |\n"
       "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n";
  for (const auto& kind : kinds()) {
    int n = 0, named = 0, withFalse = 0, rh = 0, rn = 0, lh = 0, ln = 0;
    const HiddenEffect *smallest = nullptr, *largestMissed = nullptr;
    std::vector<double> r, l, d;
    for (const auto& s : all) {
      for (const auto& h : s.spec.effects) {
        if (h.kind != kind) continue;
        ++n;
        const bool hit = nameable(kind) ? std::find(s.named.begin(), s.named.end(), kind) != s.named.end()
                                        : s.unexplainedAfter;
        if (hit) {
          ++named;
          if (!smallest || h.strength < smallest->strength) smallest = &h;
        } else if (!largestMissed || h.strength > largestMissed->strength) {
          largestMissed = &h;
        }
        withFalse += s.falseNamed.empty() ? 0 : 1;
        if (std::isfinite(s.medR)) r.push_back(s.medR), l.push_back(s.medL), d.push_back(s.worstDistPct);
        rh += s.coverRHits, rn += s.coverRN, lh += s.coverLHits, ln += s.coverLN;
      }
    }
    if (!n) continue;
    o << "| " << kind << (nameable(kind) ? "" : " (left unexplained)") << " | " << n << " | " << named << " ("
      << fmt(100.0 * named / n, 0) << " %) | " << (smallest ? smallest->label : "-") << " | "
      << (largestMissed ? largestMissed->label : "-") << " | " << withFalse << " | " << num(median(r), 3) << " | "
      << num(median(l), 3) << " | " << num(median(d), 4) << " | " << num(rn ? 100.0 * rh / rn : NAN, 1) << " / "
      << num(ln ? 100.0 * lh / ln : NAN, 1) << " % |\n";
  }
  // False effects.
  std::map<std::string, int> falses;
  for (const auto& s : all)
    for (const auto& f : s.falseNamed) ++falses[f];
  o << "\nFalse effects named: ";
  if (falses.empty()) o << "none";
  for (auto it = falses.begin(); it != falses.end(); ++it)
    o << (it == falses.begin() ? "" : ", ") << it->first << " " << it->second << "x";
  o << ".\n";
  // z-scores of the sessions whose loop named exactly the hidden effects (the model
  // is the true one, so its parameters have a truth).
  std::map<std::string, std::vector<double>> zs;
  for (const auto& s : all) {
    if (!namedAll(s) || hasCrosstalk(s)) continue;
    for (const auto& z : s.z)
      if (std::isfinite(z.z)) zs[z.param].push_back(z.z);
  }
  o << "\n### z-scores (fitted - true) / sigma, sessions without crosstalk whose loop named exactly the hidden effects\n\n"
       "| parameter | n | mean | spread (sd) | median | worst abs | within +-0.3 and 0.7-1.4 |\n"
       "| --- | --- | --- | --- | --- | --- | --- |\n";
  for (const auto& [p, v] : zs) {
    double worst = 0;
    for (double x : v) worst = std::max(worst, std::abs(x));
    const double m = meanOf(v), sd = sdOf(v);
    const bool okZ = v.size() >= 2 && std::abs(m) <= 0.3 && sd >= 0.7 && sd <= 1.4;
    o << "| " << p << " | " << v.size() << " | " << num(m, 2) << " | " << num(sd, 2) << " | " << num(median(v), 2)
      << " | " << num(worst, 1) << " | " << (v.size() < 2 ? "too few" : okZ ? "yes" : "**no**") << " |\n";
  }
  o << "\n" << coverageByCell(all);
  // Coverage and the bar.
  int rh = 0, rn = 0, lh = 0, ln = 0, sessions = 0, namedOk = 0, chi2Ok = 0, accOk = 0, counted = 0;
  for (const auto& s : all) {
    rh += s.coverRHits, rn += s.coverRN, lh += s.coverLHits, ln += s.coverLN;
    ++sessions;
    namedOk += namedAll(s) ? 1 : 0;
    if (!hasCrosstalk(s)) {
      ++counted;
      chi2Ok += namedAll(s) && s.chi2DofAfter <= 1.05 ? 1 : 0;
      accOk += namedAll(s) && accurate(s) ? 1 : 0;
    }
  }
  o << "\n### Intervals and the bar\n\n"
    << "- r's 95 % interval holds the truth in " << rh << " of " << rn << " frames ("
    << num(rn ? 100.0 * rh / rn : NAN, 1) << " %), l's in " << lh << " of " << ln << " ("
    << num(ln ? 100.0 * lh / ln : NAN, 1) << " %), with the loop's model, ok frames of every session.\n"
    << "- Every hidden effect named, no false effect (crosstalk: left unexplained counts as found): " << namedOk
    << " of " << sessions << " sessions.\n"
    << "- Sessions without crosstalk, named exactly and chi2/dof <= 1.05 after: " << chi2Ok << " of " << counted
    << "; and the estimate back to r 0.05 / l 0.08 px (medians) / distance 0.03 % (worst ok frame): " << accOk
    << " of " << counted << ".\n";
  return o.str();
}

}  // namespace blurmatch::bench::sweep

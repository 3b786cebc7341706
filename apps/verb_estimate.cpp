// blurmatch estimate SESSION: the PSF (r, l, theta) and the blur-free pose of
// every frame, as JSON (the contract in docs/estimation.md) and/or CSV.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <array>
#include <atomic>
#include <system_error>
#include <thread>
#include <iostream>
#include <map>
#include <optional>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core/utility.hpp>

#include "apps/camera_model_use.h"
#include "estimation/lens.h"
#include "apps/rig_capture.h"
#include "apps/verb.h"
#include "config/atomic_append.h"
#include "config/output_guard.h"
#include "session/rig_index.h"
#include "config/files.h"
#include "config/parallel.h"
#include "estimation/colour/bayer_estimate.h"
#include "estimation/estimator.h"
#include "estimation/model/model_uncertainty.h"
#include "session/session.h"

namespace blurmatch::app {
namespace {

using nlohmann::ordered_json;

double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// The same rotation written as rvec r (angle |r| about r/|r|) or as the rvec of
// angle 2 pi - |r| about the opposite axis: near a rotation of pi the solver gives
// either from one frame to the next. The one nearer the previous frame's is kept.
cv::Vec3d continuousRvec(const cv::Vec3d& r, const std::optional<cv::Vec3d>& previous) {
  const double angle = std::hypot(r[0], r[1], r[2]);
  if (angle < 1e-9) return r;
  const double k = 1.0 - 2.0 * std::numbers::pi / angle;
  const cv::Vec3d other(r[0] * k, r[1] * k, r[2] * k);
  if (!previous) return angle > std::numbers::pi ? other : r;  // the first frame: the angle at most pi
  auto dist = [&](const cv::Vec3d& a) {
    return std::hypot(a[0] - (*previous)[0], a[1] - (*previous)[1], a[2] - (*previous)[2]);
  };
  return dist(other) < dist(r) ? other : r;
}

// (w, x, y, z) of the rotation rvec, with w >= 0 (one of the two signs, fixed).
std::array<double, 4> quaternionOf(const cv::Vec3d& r) {
  const double angle = std::hypot(r[0], r[1], r[2]);
  if (angle < 1e-12) return {1, 0, 0, 0};
  const double s = std::sin(0.5 * angle) / angle;
  std::array<double, 4> q{std::cos(0.5 * angle), r[0] * s, r[1] * s, r[2] * s};
  if (q[0] < 0)
    for (double& v : q) v = -v;
  return q;
}

// What the frames came to, in the session's order: the statuses, the pose's
// continuous rotation vector, and the errors against truth.jsonl where it is.
struct Tally {
  std::map<std::string, int> byStatus;
  std::optional<cv::Vec3d> previousRvec;
  std::vector<double> errR, errL, errTheta, errDistance, times;
  int focusRight = 0, focusWrong = 0, focusUnknown = 0;  // a colour session's focus side against truth
  int ok = 0;

  // Counts frame `e` (its rvec made continuous with the frame before) against `truth`.
  void add(estimation::FrameEstimate& e, const std::optional<estimation::colour::ColourEstimate>& colour,
           const session::TruthRecord* t) {
    if (e.pose) {
      e.pose->rvec = continuousRvec(e.pose->rvec, previousRvec);
      previousRvec = e.pose->rvec;
    }
    ++byStatus[e.status];
    if (e.status != "ok") return;
    ++ok;
    times.push_back(e.timeUs);
    if (!t) return;
    errR.push_back(std::abs(e.psf.rPx - t->rPx));
    errL.push_back(std::abs(e.psf.lPx - t->lPx));
    const double trueDistance = std::hypot(t->tvec[0], t->tvec[1], t->tvec[2]);
    if (e.pose && trueDistance > 0)
      errDistance.push_back(std::abs(std::hypot(e.pose->tvec[0], e.pose->tvec[1], e.pose->tvec[2]) - trueDistance) /
                            trueDistance);
    if (t->lPx >= 1.0) {
      double d = std::fmod(std::abs(e.psf.thetaRad - t->thetaRad), std::numbers::pi);
      errTheta.push_back(std::min(d, std::numbers::pi - d));
    }
    if (colour && t->extra.contains("defocus_sign") && t->extra["defocus_sign"].is_number_integer()) {
      const int sign = t->extra["defocus_sign"].get<int>();
      if (colour->defocusSign == 0) ++focusUnknown;
      else if (colour->defocusSign == sign) ++focusRight;
      else ++focusWrong;
    }
  }

  // The summary lines: frames by status, speed, and the errors against truth.
  void print(std::ostream& report, const std::string& family, size_t frameCount, double wallS, int jobs) const {
    report << "estimated " << ok << " of " << frameCount << " frames (psf " << family;
    for (const auto& [status, count] : byStatus) report << "; " << count << " " << status;
    report << ")";
    if (!times.empty()) report << ", median " << median(times) / 1000.0 << " ms per frame";
    if (frameCount > 0)
      report << "; " << frameCount / std::max(wallS, 1e-9) << " frames/s on " << jobs
             << (jobs == 1 ? " thread" : " threads");
    report << "\n";
    if (!errR.empty()) {
      report << "against truth.jsonl (" << errR.size() << " frames): median |error| r " << median(errR) << " px, l "
             << median(errL) << " px";
      if (!errTheta.empty()) report << ", theta " << median(errTheta) << " rad (" << errTheta.size() << " frames with l >= 1)";
      if (!errDistance.empty())
        report << ", distance worst " << 100.0 * *std::max_element(errDistance.begin(), errDistance.end()) << " %";
      if (focusRight + focusWrong + focusUnknown > 0)
        report << "; focus side " << focusRight << " right, " << focusWrong << " wrong, " << focusUnknown << " unknown";
      report << "\n";
    }
  }
};

ordered_json frameJson(const session::FrameRecord& rec, const estimation::FrameEstimate& e) {
  ordered_json j;
  j["index"] = rec.index;
  j["timestamp_ns"] = rec.timestampNs ? ordered_json(*rec.timestampNs) : ordered_json();
  j["exposure_us"] = rec.exposureUs ? ordered_json(*rec.exposureUs) : ordered_json();
  j["status"] = e.status;
  j["message"] = e.message;
  if (e.markerId >= 0) j["marker_id"] = e.markerId;
  if (e.status != "ok" && e.status != "ambiguous_pose") return j;
  ordered_json psf;
  psf["r_px"] = e.psf.rPx;
  psf["l_px"] = e.psf.lPx;
  psf["theta_rad"] = e.psf.thetaRad;
  if (e.psf.covValid) {
    psf["cov"] = ordered_json::array();
    for (const auto& row : e.psf.cov) psf["cov"].push_back({row[0], row[1], row[2]});
  } else {
    psf["cov"] = nullptr;
  }
  if (e.psf.interval95.valid) {
    const auto& iv = e.psf.interval95;
    psf["interval95"] = {{"r_px", {iv.r[0], iv.r[1]}},
                         {"l_px", {iv.l[0], iv.l[1]}},
                         {"theta_rad", iv.theta ? ordered_json({(*iv.theta)[0], (*iv.theta)[1]}) : ordered_json()},
                         {"method", {{"r_px", iv.rProfiled ? "profile" : "covariance"},
                                     {"l_px", iv.lProfiled ? "profile" : "covariance"}}}};
  } else {
    psf["interval95"] = nullptr;
  }
  if (e.psf.modelCarried) {
    // The camera model's share of the covariance (and of the intervals): its
    // sd in each, and what one sigma of each of its parameters moves.
    const auto& c = e.psf.covModel;
    psf["sd_model"] = {{"r_px", std::sqrt(std::max(0.0, c[0][0]))},
                       {"l_px", std::sqrt(std::max(0.0, c[1][1]))},
                       {"theta_rad", std::sqrt(std::max(0.0, c[2][2]))}};
    psf["model_shifts"] = ordered_json::array();
    for (const auto& m : e.psf.modelEffects)
      psf["model_shifts"].push_back(
          {{"parameter", m.name}, {"sigma", m.sigma}, {"r_px", m.shift[0]}, {"l_px", m.shift[1]}, {"theta_rad", m.shift[2]}});
  }
  j["psf"] = psf;
  if (e.pose) {
    const auto q = quaternionOf(e.pose->rvec);
    j["pose"] = {{"rvec", {e.pose->rvec[0], e.pose->rvec[1], e.pose->rvec[2]}},
                 {"tvec", {e.pose->tvec[0], e.pose->tvec[1], e.pose->tvec[2]}},
                 {"quaternion_wxyz", ordered_json::array({q[0], q[1], q[2], q[3]})},
                 {"reprojection_rms_px", e.pose->reprojectionRmsPx},
                 {"ambiguity_ratio", e.pose->ambiguityRatio}};
    if (e.pose->covValid) {
      // 95 %: each component +- 1.96 sd (the corners' covariance through the projection).
      ordered_json rv = ordered_json::array(), tv = ordered_json::array();
      for (int i = 0; i < 3; ++i) {
        const double sr = 1.96 * std::sqrt(std::max(0.0, e.pose->cov(i, i)));
        const double st = 1.96 * std::sqrt(std::max(0.0, e.pose->cov(i + 3, i + 3)));
        rv.push_back({e.pose->rvec[i] - sr, e.pose->rvec[i] + sr});
        tv.push_back({e.pose->tvec[i] - st, e.pose->tvec[i] + st});
      }
      j["pose"]["interval95"] = {{"rvec", rv}, {"tvec", tv}};
    } else {
      j["pose"]["interval95"] = nullptr;
    }
    if (e.pose->alternative) {
      const auto& a = *e.pose->alternative;
      j["pose"]["alternative"] = {{"rvec", {a.rvec[0], a.rvec[1], a.rvec[2]}},
                                  {"tvec", {a.tvec[0], a.tvec[1], a.tvec[2]}},
                                  {"reprojection_rms_px", a.reprojectionRmsPx},
                                  {"rotation_difference_rad", a.rotationDifferenceRad}};
    } else {
      j["pose"]["alternative"] = nullptr;
    }
  }
  j["corners_px"] = ordered_json::array();
  for (const auto& c : e.corners) j["corners_px"].push_back({c.x, c.y});
  auto mtf = [](const estimation::Mtf50& m) {
    return ordered_json{{"normal_rad", m.normalRad},
                        {"cy_per_px", std::isfinite(m.cyclesPerPx) ? ordered_json(m.cyclesPerPx) : ordered_json()},
                        {"sd", std::isfinite(m.sd) ? ordered_json(m.sd) : ordered_json()}};
  };
  j["mtf50"] = {{"sides", ordered_json::array()},
                {"along_motion", mtf(e.mtf50AlongMotion)},
                {"across_motion", mtf(e.mtf50AcrossMotion)}};
  for (const auto& m : e.sideMtf50) j["mtf50"]["sides"].push_back(mtf(m));
  j["edges"] = ordered_json::array();
  for (const auto& edge : e.edges)
    j["edges"].push_back({{"normal_rad", edge.normalRad}, {"width_px", edge.widthPx}, {"rms", edge.rms}});
  j["compute_us"] = e.timeUs;
  return j;
}

// A Bayer frame's colour fields (docs/outputs.md, "Colour cameras"): R's and
// B's defocus, the lateral magnification, the focus side.
ordered_json colourJson(const estimation::colour::ColourEstimate& c) {
  auto num = [](double v) { return std::isfinite(v) ? ordered_json(v) : ordered_json(); };
  auto channel = [&](const estimation::colour::ChannelEstimate& e) {
    ordered_json j;
    j["status"] = e.status;
    if (!e.message.empty()) j["message"] = e.message;
    if (e.status != "ok") {
      j["r_px"] = nullptr;
      j["r_interval95"] = nullptr;
      j["lateral"] = nullptr;
      j["lateral_interval95"] = nullptr;
      return j;
    }
    j["r_px"] = e.rPx;
    j["r_interval95"] = e.rIntervalValid ? ordered_json({e.rInterval95[0], e.rInterval95[1]}) : ordered_json();
    j["lateral"] = num(e.lateral);
    j["lateral_interval95"] = std::isfinite(e.lateral) && std::isfinite(e.lateralSd)
                                  ? ordered_json({e.lateral - 1.96 * e.lateralSd, e.lateral + 1.96 * e.lateralSd})
                                  : ordered_json();
    j["corners_px"] = ordered_json::array();
    for (const auto& p : e.corners) j["corners_px"].push_back({p.x, p.y});
    return j;
  };
  ordered_json j;
  j["R"] = channel(c.red);
  j["B"] = channel(c.blue);
  j["focus_side"] = c.focusSide;
  j["defocus_sign"] = c.defocusSign != 0 ? ordered_json(c.defocusSign) : ordered_json();
  j["focus_note"] = c.focusReason;
  return j;
}

// A CSV field: quoted when it holds a comma, a quote or a line break.
// The estimate file's layout: one space an indentation level, invalid UTF-8 replaced.
std::string dumpJson(const ordered_json& j) { return j.dump(1, ' ', false, nlohmann::json::error_handler_t::replace); }

// `text` with `prefix` before each of its lines.
std::string indented(const std::string& text, const std::string& prefix) {
  std::string out = prefix;
  out.reserve(text.size() + text.size() / 8);
  for (char c : text) {
    out += c;
    if (c == '\n') out += prefix;
  }
  return out;
}

// estimate's --json and --csv, written as the frames come (config/atomic_append.h):
// each into a temporary renamed over its path once the last frame is in, so
// that memory stays bounded whatever the session's length (a nlohmann tree of
// every frame held to the end cost about 35 kB a frame, their texts 9.5 kB)
// and a killed run leaves the old file or none, never a part. The JSON is the
// document head.dump(1) would write with "frames" last. (claimOutputFile has
// refused both on standard output.)
struct EstimateOutputs {
  std::unique_ptr<AtomicAppendFile> json, csv;
  size_t jsonFrames = 0;

  Status open(const std::string& jsonPath, const std::string& csvPath, const ordered_json& head, bool colour) {
    if (!jsonPath.empty()) {
      BM_ASSIGN_OR_RETURN(json, AtomicAppendFile::open(jsonPath));
      std::string text = dumpJson(head);
      text.erase(text.size() - 2);  // the closing "\n}"
      BM_RETURN_IF_ERROR(json->append(text + ",\n \"frames\": ["));
    }
    if (!csvPath.empty()) {
      BM_ASSIGN_OR_RETURN(csv, AtomicAppendFile::open(csvPath));
      std::string header = "index,timestamp_ns,exposure_us,status,message,marker_id,r_px,l_px,theta_rad,"
                           "sd_r_px,sd_l_px,sd_theta_rad,rvec0,rvec1,rvec2,tvec0,tvec1,tvec2,compute_us,"
                           "mtf50_side0,mtf50_side1,mtf50_side2,mtf50_side3";
      if (colour) header += ",r_R_px,r_B_px,lateral_R,lateral_B,focus_side";
      BM_RETURN_IF_ERROR(csv->append(header + "\n"));
    }
    return Status::ok();
  }
  // One frame's JSON object (dumpJson's text) into "frames".
  Status appendFrame(const std::string& frame) {
    return json->append((jsonFrames++ ? ",\n" : "\n") + indented(frame, "  "));
  }
  Status appendCsv(const std::string& line) { return csv ? csv->append(line + "\n") : Status::ok(); }
  Status commit() {
    if (json) {
      BM_RETURN_IF_ERROR(json->append(jsonFrames == 0 ? "]\n}\n" : "\n ]\n}\n"));
      BM_RETURN_IF_ERROR(json->commit());
    }
    return csv ? csv->commit() : Status::ok();
  }
};


std::string csvField(const std::string& text) {
  if (text.find_first_of(",\"\n\r") == std::string::npos) return text;
  std::string out = "\"";
  for (char c : text) out += c == '"' ? std::string("\"\"") : std::string(1, c == '\n' || c == '\r' ? ' ' : c);
  return out + "\"";
}

std::string csvLine(const session::FrameRecord& rec, const estimation::FrameEstimate& e,
                    const std::optional<estimation::colour::ColourEstimate>* colour = nullptr) {
  std::ostringstream s;
  s.precision(9);
  s << rec.index << "," << (rec.timestampNs ? std::to_string(*rec.timestampNs) : "") << ",";
  if (rec.exposureUs) s << *rec.exposureUs;
  s << "," << e.status << "," << csvField(e.message) << "," << (e.markerId >= 0 ? std::to_string(e.markerId) : "");
  if (e.status == "ok") {
    const auto& p = e.psf;
    s << "," << p.rPx << "," << p.lPx << "," << p.thetaRad;
    for (int i = 0; i < 3; ++i) {
      s << ",";
      if (p.covValid) s << std::sqrt(std::max(0.0, p.cov[i][i]));
    }
    for (int i = 0; i < 3; ++i) {
      s << ",";
      if (e.pose) s << e.pose->rvec[i];
    }
    for (int i = 0; i < 3; ++i) {
      s << ",";
      if (e.pose) s << e.pose->tvec[i];
    }
    s << "," << e.timeUs;
    for (const auto& m : e.sideMtf50) {
      s << ",";
      if (std::isfinite(m.cyclesPerPx)) s << m.cyclesPerPx;
    }
  } else {
    s << ",,,,,,,,,,,,,,,,,";
  }
  if (colour) {  // a Bayer session's columns: r_R_px,r_B_px,lateral_R,lateral_B,focus_side
    const auto& c = *colour;
    auto channel = [&](const estimation::colour::ChannelEstimate& ch, bool lateral) {
      s << ",";
      if (ch.status == "ok" && (lateral ? std::isfinite(ch.lateral) : true)) s << (lateral ? ch.lateral : ch.rPx);
    };
    if (e.status == "ok" && c) {
      channel(c->red, false), channel(c->blue, false), channel(c->red, true), channel(c->blue, true);
      s << "," << c->focusSide;
    } else {
      s << ",,,,,";
    }
  }
  return s.str();
}

class EstimateVerb : public Verb {
 public:
  std::string name() const override { return "estimate"; }
  std::string summary() const override { return "Estimate the blur (r, l, theta) and the pose in every frame of a session"; }
  int order() const override { return 40; }
  void configure(CLI::App& cmd) override {
    addPluginOption(cmd, plugins_);
    cmd.add_option("SESSION", sessionDir_, "The session folder (or a rig folder: one result per camera)")->required();
    cmd.add_option("--psf", family_, "PSF family: exact (disk * segment * pixel, default) or paper (the seed's Eq. 7-12)")
        ->check(CLI::IsMember({"exact", "paper"}));
    cmd.add_option("--json", jsonOut_, "Write the estimates as JSON to this file ('-' for stdout)");
    cmd.add_option("--csv", csvOut_, "Write one CSV line per frame to this file ('-' for stdout)");
    cmd.add_option("--model", modelPath_,
                   "A camera model (`diagnose --save-model`), applied through its effects: linearise the "
                   "response, undo the neighbour mix (taps: charge cross-talk), divide out the gain field (vignetting), add the extra Gaussian to the PSF, vary r "
                   "with depth across the marker (defocus_gradient) and fit edges, sides and pose through its "
                   "lens; what it cannot apply is said (a `diagnose --json` file is taken too)");
    cmd.add_flag("--foreign-model", foreignModel_, "Use a --model of another bit depth or pixel format than the "
                                                   "session's camera (never of another size)");
    cmd.add_option("--axial-ca", axialCa_,
                   "Colour (Bayer) sessions: the lens's axial chromatic aberration d_R,d_B in px (docs/effects.md "
                   "chromatic_aberration axial_px), from which each frame's focus side is told; without it the "
                   "focus side is unknown")
        ->expected(2)
        ->delimiter(',');
    cmd.add_option("--directions", directions_, "Profiles across the circular edge (default 64)")->check(CLI::Range(8, 4096));
    cmd.add_option("--jobs", jobs_, "Frames estimated at once, each on one thread (default: the cores); the output "
                                    "order is the session's")
        ->check(CLI::Range(1, 256));
    cmd.description(
        "Runs processes A-C on every frame whose capture status is ok: marker detection, edge\n"
        "profiles and the PSF fit, blur-free corners and (with intrinsics) the pose. Frames that\n"
        "cannot be estimated get a status and a message; the command still exits 0. If the\n"
        "session has truth.jsonl, a short accuracy summary is printed. Through a distorting lens (the\n"
        "calibration's or the model's) edges and sides are fitted in undistorted geometry. Per frame:\n"
        "r, l, theta with covariance and 95 % intervals, MTF50, corners, pose (docs/estimation.md).\n"
        "A Bayer session (BayerRG8 ... BayerBG16) is estimated on its raw mosaic, each channel from its own\n"
        "pixels: r, l, theta, corners and pose from green; R's and B's defocus radius, their lateral\n"
        "magnification against green and, with --axial-ca, the focus side (docs/estimation.md, \"Colour\n"
        "cameras\"). RGB8 sessions are not estimated in this build.\n"
        "Example: blurmatch estimate S --json S-estimate.json --csv S-estimate.csv\n"
        "         blurmatch estimate S --model camera.yaml --json S-estimate.json");
  }

  int run() override {
    if (Status s = loadPlugins(plugins_); !s.isOk()) return reportError(name(), s);
    if (session::isRigIndex(sessionDir_)) return runRig();
    return runOne();
  }

 private:
  // A rig folder (rig.json): one result per camera, in files named after the
  // camera (--json est.json gives est.<camera>.json).
  int runRig() {
    if (jsonOut_ == "-" || csvOut_ == "-")
      return reportError(name(), invalidArgument("a rig folder gives one result per camera: name files for --json and "
                                                 "--csv (each camera's goes to FILE.<camera>.json / .csv)"));
    const std::string json = jsonOut_, csv = csvOut_;
    return forEachRigCamera(name(), sessionDir_, [&](const session::RigCamera& c, const std::string& dir) {
      sessionDir_ = dir;
      jsonOut_ = session::rigOutputPath(json, c.name);
      csvOut_ = session::rigOutputPath(csv, c.name);
      return runOne();
    });
  }

  // A Bayer session's options for estimation/colour (none for a monochrome
  // one); RGB8, or --axial-ca on a monochrome session, is refused.
  Status colourOptionsFor(const session::SessionInfo& info,
                          std::optional<estimation::colour::ColourOptions>& colourOptions) const {
    if (!session::isColour(info.camera)) {
      if (!axialCa_.empty())
        return invalidArgument("--axial-ca is for a colour (Bayer) session; " + sessionDir_ + " is monochrome (" +
                               info.camera.pixelFormat + ")");
      return Status::ok();
    }
    const auto format = pixelFormatFromName(info.camera.pixelFormat);
    const BayerPattern pattern = format ? pixelFormatBayerPattern(*format) : BayerPattern::kNone;
    if (pattern == BayerPattern::kNone)
      return unsupported(sessionDir_ + "/session.json: camera.pixel_format \"" + info.camera.pixelFormat +
                         "\": colour sessions: estimate reads Bayer mosaics (BayerRG8 ... BayerBG16) on their raw "
                         "sites; RGB8 is not estimated in this build");
    colourOptions.emplace();
    colourOptions->pattern = pattern;
    if (!axialCa_.empty()) colourOptions->axialPx = std::array<double, 2>{axialCa_[0], axialCa_[1]};
    return Status::ok();
  }

  // The estimator's options from the command line and session.json.
  estimation::EstimatorOptions estimatorOptionsFor(const session::SessionInfo& info) const {
    estimation::EstimatorOptions opt;
    estimation::parsePsfFamily(family_, opt.family);
    opt.directions = directions_;
    opt.saturationLevel = static_cast<double>((1 << info.camera.bitDepth) - 1);
    if (info.marker) opt.expectedId = info.marker->id;
    return opt;
  }

  // --model: the camera model applied through its effects, and its own
  // uncertainty (its parameters' sigmas) carried into r, l and theta; what is
  // used and what is not goes to stderr.
  Status applyModel(const session::SessionInfo& info, estimation::EstimatorOptions& opt,
                    estimation::CameraModel* camera) const {
    BM_ASSIGN_OR_RETURN(auto model, loadCameraModel(modelPath_, info, name(), foreignModel_, std::cerr));
    auto used = applyCameraModel(model, info, opt, camera);
    if (!used) return used.status().withContext(modelPath_);
    std::cerr << "blurmatch estimate: camera model " << modelPath_ << ": "
              << (used->empty() ? std::string("nothing beyond the base model") : *used) << "\n";
    if (!opt.cameraModel) return Status::ok();
    namespace em = estimation::model;
    std::vector<em::ModelEffect> effects;
    std::vector<std::vector<double>> sigmas;
    for (const auto& fx : model.effects) effects.push_back({fx.name, fx.values}), sigmas.push_back(fx.sigmas);
    auto uncertainty =
        std::make_shared<em::ModelUncertainty>(em::modelUncertainty(effects, sigmas, opt.cameraModel->context()));
    if (!uncertainty->empty()) {
      std::ostringstream carried;
      for (const auto& sh : uncertainty->shifts)
        carried << (carried.tellp() > 0 ? ", " : "") << sh.name << " +- " << sh.sigma;
      std::cerr << "blurmatch estimate: camera model " << modelPath_
                << ": its uncertainty is carried into r, l and theta (" << carried.str() << ")"
                << (family_ == "exact" ? "" : "; not by the paper family") << "\n";
    }
    bool distortionSigma = false;
    for (double v : model.distortionSigma) distortionSigma = distortionSigma || v > 0;
    if (distortionSigma)
      uncertainty->notes.push_back("its distortion's sigmas are not carried (the lens is taken as exact)");
    for (const auto& n : uncertainty->notes)
      std::cerr << "blurmatch estimate: note: camera model " << modelPath_ << ": " << n << "\n";
    if (!uncertainty->empty()) opt.modelUncertainty = std::move(uncertainty);
    return Status::ok();
  }

  int runOne() {
    session::ReadOptions readOptions;
    readOptions.colour = true;  // a Bayer mosaic is estimated on its own sites (estimation/colour/)
    auto reader = session::SessionReader::open(sessionDir_, readOptions);
    if (!reader) return reportError(name(), reader.status());
    std::optional<estimation::colour::ColourOptions> colourOptions;
    if (Status s = colourOptionsFor(reader->info(), colourOptions); !s.isOk()) return reportError(name(), s);
    output_guard::addInput(modelPath_);
    for (const auto& [path, option] : {std::pair{jsonOut_, "--json"}, std::pair{csvOut_, "--csv"}})
      if (Status s = claimOutputFile(path, option); !s) return reportError(name(), s);
    printWarnings(name(), reader->warnings());
    cv::setNumThreads(1);  // compute_us is stages A-C on one thread
    const session::SessionInfo& info = reader->info();
    estimation::EstimatorOptions opt = estimatorOptionsFor(info);
    const double sizeM = info.marker ? info.marker->sizeM.value_or(0.0) : 0.0;
    std::optional<estimation::CameraModel> camera;
    if (info.camera.intrinsics) {
      const auto& in = *info.camera.intrinsics;
      camera = estimation::CameraModel{in.fx, in.fy, in.cx, in.cy, in.distortion};
    }

    if (!modelPath_.empty())
      if (Status s = applyModel(info, opt, camera ? &*camera : nullptr); !s.isOk()) return reportError(name(), s);

    // The lens's undistortion table, built once before the frames (so that no
    // frame's compute_us carries it).
    if (camera) (void)estimation::lensFor(*camera, info.camera.width, info.camera.height);

    ordered_json out;
    out["format"] = "blurmatch.estimate/1";
    out["session"] = sessionDir_;
    out["psf_family"] = family_;
    // Every field with its unit is in docs/estimation.md ("The estimate file").
    out["cov_order"] = {"r_px", "l_px", "theta_rad"};
    if (colourOptions) {
      out["colour"] = {{"pixel_format", info.camera.pixelFormat},
                       {"psf_channel", "G"},
                       {"axial_ca_px", colourOptions->axialPx ? ordered_json({(*colourOptions->axialPx)[0],
                                                                             (*colourOptions->axialPx)[1]})
                                                              : ordered_json()}};
    }
    // The JSON and the CSV are written as the frames are estimated, a block of
    // frames at a time, each into a temporary renamed over its path once the
    // last frame is in (config/atomic_append.h): memory stays bounded whatever
    // the session's length (a nlohmann tree of every frame held to the end cost
    // about 35 kB a frame, their texts 9.5 kB), and a killed run leaves the
    // old file or none, never a part. The JSON is the document out.dump(1) would
    // write with "frames" last.
    EstimateOutputs outputs;
    if (Status st = outputs.open(jsonOut_, csvOut_, out, colourOptions.has_value()); !st.isOk())
      return reportError(name(), st);
    Tally tally;
    const auto& frames = reader->frames();
    const bool tty = stderrIsTty();
    const int jobs = std::max(1, std::min<int>(jobs_ > 0 ? jobs_ : static_cast<int>(std::thread::hardware_concurrency()),
                                               static_cast<int>(std::max<size_t>(frames.size(), 1))));
    // Frames are estimated a block at a time on `jobs` threads (each frame on
    // one: compute_us stays one thread's time), then written in the session's
    // order and let go. A block of 64 frames a thread keeps the threads' wait
    // for a block's slowest frame under 2 % of the time.
    const size_t block = std::max<size_t>(256, 64 * static_cast<size_t>(jobs));
    std::vector<estimation::FrameEstimate> estimates;
    std::vector<std::optional<estimation::colour::ColourEstimate>> colours;
    size_t blockStart = 0;
    std::atomic<size_t> done{0};
    auto work = [&](size_t k) {
      const size_t i = blockStart + k;
      const auto& rec = frames[i];
      estimation::FrameEstimate& e = estimates[k];
      if (rec.status != "ok") {
        e.status = "not_captured";
        e.message = "capture status \"" + rec.status + "\": not estimated";
        if (rec.status == session::kBadMetadataStatus && rec.extra.contains("message") &&
            rec.extra["message"].is_string())
          e.message = rec.extra["message"].get<std::string>() + ": not estimated";
      } else {
        auto image = reader->loadImage(rec);
        if (!image) {
          e.status = session::statusForLoadError(image.status());
          e.message = image.status().message();
        } else if (colourOptions) {
          auto c = estimation::colour::estimateBayerFrame(*image, camera ? &*camera : nullptr, sizeM, opt,
                                                          *colourOptions);
          e = std::move(c.green);
          colours[k] = std::move(c.colour);
        } else {
          e = estimation::estimateFrame(*image, camera ? &*camera : nullptr, sizeM, opt);
        }
      }
      ++done;
    };
    // One frame's line in the tables, its JSON and its CSV row, in order.
    auto record = [&](size_t i, estimation::FrameEstimate& e,
                      const std::optional<estimation::colour::ColourEstimate>& colour) -> Status {
      const auto& rec = frames[i];
      tally.add(e, colour, reader->truthFor(rec.index));
      if (outputs.json) {
        ordered_json fj = frameJson(rec, e);
        if (colourOptions && (e.status == "ok" || e.status == "ambiguous_pose")) {
          if (colour) fj["colour"] = colourJson(*colour);
          else fj["colour"] = nullptr;
        }
        BM_RETURN_IF_ERROR(outputs.appendFrame(dumpJson(fj)));
      }
      return outputs.appendCsv(csvLine(rec, e, colourOptions ? &colour : nullptr));
    };
    double wallS = 0;  // the estimates' own wall time, without the writes
    const std::optional<estimation::colour::ColourEstimate> noColour;
    {
      std::thread progress;
      std::atomic<bool> finished{false};
      // The progress line is a convenience: where the system will not create its
      // thread (its limit on threads), the frames are estimated without it.
      if (tty) {
        try {
          progress = std::thread([&] {
            while (!finished) {
              std::fprintf(stderr, "\rblurmatch estimate: %zu/%zu frames", done.load(), frames.size());
              std::fflush(stderr);
              for (int k = 0; k < 10 && !finished; ++k) std::this_thread::sleep_for(std::chrono::milliseconds(100));
            }
          });
        } catch (const std::system_error&) {
        }
      }
      Status written = Status::ok();
      for (blockStart = 0; blockStart < frames.size() && written.isOk(); blockStart += block) {
        const size_t n = std::min(block, frames.size() - blockStart);
        estimates.assign(n, estimation::FrameEstimate{});
        colours.assign(colourOptions ? n : 0, std::nullopt);
        const auto t0 = std::chrono::steady_clock::now();
        parallelFor(n, jobs, work);
        wallS += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        for (size_t k = 0; k < n && written.isOk(); ++k)
          written = record(blockStart + k, estimates[k], colourOptions ? colours[k] : noColour);
      }
      finished = true;
      if (progress.joinable()) progress.join();
      if (tty && !frames.empty()) std::fprintf(stderr, "\r\033[K");
      if (!written.isOk()) return reportError(name(), written);
    }

    if (Status st = outputs.commit(); !st.isOk()) return reportError(name(), st);
    tally.print(jsonOut_ == "-" || csvOut_ == "-" ? std::cerr : std::cout, family_, frames.size(), wallS, jobs);
    return kExitOk;
  }

  std::vector<std::string> plugins_;
  std::string sessionDir_;
  std::string family_ = "exact";
  std::string jsonOut_;
  std::string csvOut_;
  std::string modelPath_;
  bool foreignModel_ = false;
  std::vector<double> axialCa_;
  int directions_ = 64;
  int jobs_ = 0;  // 0: the cores
};

BLURMATCH_REGISTER_VERB(EstimateVerb)

}  // namespace
}  // namespace blurmatch::app

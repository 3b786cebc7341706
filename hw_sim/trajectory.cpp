#include "hw_sim/trajectory.h"

#include <cmath>
#include <functional>
#include <numbers>

#include <opencv2/calib3d.hpp>

namespace blurmatch::hwsim {

using nlohmann::json;
using R = KeyTree::Range;

double ThinLens::radiusPx(double depthM) const {
  const double F = focalLengthMm * 1e-3, wf = focusDistanceM;
  const double aperture = F / fNumber;                   // diameter
  const double image = F * wf / (wf - F);                // sensor distance when focused at wf
  const double blurDiameter = aperture * image * std::abs(1.0 / wf - 1.0 / depthM);
  return 0.5 * blurDiameter / (pixelPitchUm * 1e-6);
}

namespace {

struct Pose {
  std::array<double, 3> rvec, tvec;
};

std::array<double, 3> composeRotation(const std::array<double, 3>& omegaT, const std::array<double, 3>& rvec0) {
  cv::Mat a(3, 1, CV_64F), b(3, 1, CV_64F), Ra, Rb, out;
  for (int i = 0; i < 3; ++i) a.at<double>(i) = omegaT[static_cast<size_t>(i)], b.at<double>(i) = rvec0[static_cast<size_t>(i)];
  cv::Rodrigues(a, Ra);
  cv::Rodrigues(b, Rb);
  cv::Mat Rc = Ra * Rb;
  cv::Rodrigues(Rc, out);
  return {out.at<double>(0), out.at<double>(1), out.at<double>(2)};
}

}  // namespace

Status expandTrajectory(const KeyTree& t, const json& tr, const EffectSet& sceneEffects, int64_t startNs,
                        double periodUs, Scene& scene) {
  const std::string p = "trajectory";
  if (!tr.is_object()) return t.error(p, "must be a mapping");
  BM_ASSIGN_OR_RETURN(std::string kind, t.string(tr, p, "kind", std::nullopt));
  const std::vector<std::string> common = {"kind", "frame_count", "exposure_us", "defocus_r_px", "defocus_sign", "lens"};
  std::vector<std::string> keys = common;
  if (kind == "linear") {
    for (const char* k : {"tvec0", "velocity_mps", "rvec0", "angular_velocity_radps"}) keys.emplace_back(k);
  } else if (kind == "circular") {
    for (const char* k : {"centre_m", "radius_m", "angular_speed_radps", "phase_rad", "rvec"}) keys.emplace_back(k);
  } else {
    return t.error(p + ".kind", "must be linear or circular (got \"" + kind + "\")");
  }
  BM_RETURN_IF_ERROR(t.checkObject(tr, p, keys));
  BM_ASSIGN_OR_RETURN(int64_t count, t.integer(tr, p, "frame_count", std::nullopt, 1, 100000));

  std::vector<double> exposures;
  if (tr.contains("exposure_us") && tr["exposure_us"].is_array()) {
    const json& list = tr["exposure_us"];
    for (size_t i = 0; i < list.size(); ++i) {
      json one = {{"v", list[i]}};
      BM_ASSIGN_OR_RETURN(double e, t.number(one, p + ".exposure_us[" + std::to_string(i) + "]", "v", std::nullopt,
                                             R{0.0, 1e8, true}));
      exposures.push_back(e);
    }
    if (exposures.size() != static_cast<size_t>(count))
      return t.error(p + ".exposure_us", "a list must have frame_count (" + std::to_string(count) + ") entries");
  } else {
    BM_ASSIGN_OR_RETURN(double e, t.number(tr, p, "exposure_us", std::nullopt, R{0.0, 1e8, true}));
    exposures.assign(static_cast<size_t>(count), e);
  }

  std::optional<ThinLens> lens;
  BM_ASSIGN_OR_RETURN(auto fixedR, t.optionalNumber(tr, p, "defocus_r_px", R{0.0, 50.0}));
  if (tr.contains("lens")) {
    const std::string lp = p + ".lens";
    const json& l = tr["lens"];
    BM_RETURN_IF_ERROR(t.checkObject(l, lp, {"focal_length_mm", "f_number", "focus_distance_m", "pixel_pitch_um"}));
    ThinLens L;
    BM_ASSIGN_OR_RETURN(L.focalLengthMm, t.number(l, lp, "focal_length_mm", std::nullopt, R{0.1, 2000.0}));
    BM_ASSIGN_OR_RETURN(L.fNumber, t.number(l, lp, "f_number", std::nullopt, R{0.5, 128.0}));
    BM_ASSIGN_OR_RETURN(L.focusDistanceM, t.number(l, lp, "focus_distance_m", std::nullopt, R{0.0, 1e5, true}));
    BM_ASSIGN_OR_RETURN(L.pixelPitchUm, t.number(l, lp, "pixel_pitch_um", std::nullopt, R{0.1, 100.0}));
    if (!(L.focusDistanceM > 1.01 * L.focalLengthMm * 1e-3))
      return t.error(lp + ".focus_distance_m", "must exceed the focal length");
    lens = L;
  }
  if (fixedR && lens) return t.error(p, "give defocus_r_px or lens, not both");
  // The focus side: from the lens (the marker centre beyond its focus distance
  // or in front of it), else given with defocus_r_px (+1 beyond, -1 in front).
  BM_ASSIGN_OR_RETURN(int64_t fixedSign, t.integer(tr, p, "defocus_sign", 1, -1, 1));
  if (fixedSign == 0) return t.error(p + ".defocus_sign", "must be +1 (beyond the plane of best focus) or -1 (in front)");
  if (lens && tr.contains("defocus_sign"))
    return t.error(p + ".defocus_sign", "comes from the lens (the marker's depth against focus_distance_m)");

  std::function<Pose(double)> poseAt;
  if (kind == "linear") {
    BM_ASSIGN_OR_RETURN(auto t0, t.vector(tr, p, "tvec0", 3, std::nullopt));
    BM_ASSIGN_OR_RETURN(auto v, t.vector(tr, p, "velocity_mps", 3, std::vector<double>{0, 0, 0}));
    BM_ASSIGN_OR_RETURN(auto r0, t.vector(tr, p, "rvec0", 3, std::vector<double>{0, 0, 0}));
    BM_ASSIGN_OR_RETURN(auto w, t.vector(tr, p, "angular_velocity_radps", 3, std::vector<double>{0, 0, 0}));
    poseAt = [=](double ts) {
      Pose q;
      for (size_t i = 0; i < 3; ++i) q.tvec[i] = t0[i] + v[i] * ts;
      q.rvec = composeRotation({w[0] * ts, w[1] * ts, w[2] * ts}, {r0[0], r0[1], r0[2]});
      return q;
    };
  } else {
    BM_ASSIGN_OR_RETURN(auto c, t.vector(tr, p, "centre_m", 3, std::nullopt));
    BM_ASSIGN_OR_RETURN(double radius, t.number(tr, p, "radius_m", std::nullopt, R{0.0, 1e3}));
    BM_ASSIGN_OR_RETURN(double speed, t.number(tr, p, "angular_speed_radps", std::nullopt, R{-1e4, 1e4}));
    BM_ASSIGN_OR_RETURN(double phase, t.number(tr, p, "phase_rad", 0.0, R{-100.0, 100.0}));
    BM_ASSIGN_OR_RETURN(auto rv, t.vector(tr, p, "rvec", 3, std::vector<double>{0, 0, 0}));
    poseAt = [=](double ts) {
      const double a = phase + speed * ts;
      return Pose{{rv[0], rv[1], rv[2]}, {c[0] + radius * std::cos(a), c[1] + radius * std::sin(a), c[2]}};
    };
  }

  for (int64_t i = 0; i < count; ++i) {
    FrameSpec f;
    f.index = static_cast<int64_t>(scene.frames.size());
    f.where = "trajectory frame " + std::to_string(i);
    f.effects = sceneEffects;
    if (auto missing = f.effects.missingFromLens()) {
      if (!lens) return t.error(*missing, "missing (needed without a trajectory lens)");
      f.effects = f.effects.withLensFocus(lens->focusDistanceM);
    }
    f.exposureUs = exposures[static_cast<size_t>(i)];
    const double effUs = f.effects.effectiveExposureUs(f.exposureUs);
    if (!(effUs > 0.0))
      return t.error(p + ".exposure_us", f.where + ": exposure + exposure_offset must be > 0");
    const double startS = static_cast<double>(i) * periodUs * 1e-6;
    f.timestampNs = startNs + static_cast<int64_t>(std::llround(startS * 1e9));
    const double endS = startS + effUs * 1e-6;
    const Pose mid = poseAt(0.5 * (startS + endS));
    f.rvec = mid.rvec;
    f.tvec = mid.tvec;
    // The centre's image motion over the exposure, through the rendering camera.
    const PinholeCamera cam = renderCamera(scene, f);
    Vec2 a, b;
    const Pose p0 = poseAt(startS), p1 = poseAt(endS);
    if (!cam.project(p0.tvec, a) || !cam.project(p1.tvec, b))
      return t.error(p, f.where + ": the marker is behind the camera during the exposure");
    const double dx = b.x - a.x, dy = b.y - a.y;
    f.lPx = 0.5 * std::hypot(dx, dy);
    double theta = f.lPx > 0 ? std::atan2(dy, dx) : 0.0;
    if (theta < 0) theta += std::numbers::pi;
    if (theta >= std::numbers::pi) theta -= std::numbers::pi;
    f.thetaRad = theta;
    f.rPx = lens ? lens->radiusPx(mid.tvec[2]) : fixedR.value_or(0.0);
    f.defocusSign = lens ? (mid.tvec[2] >= lens->focusDistanceM ? 1 : -1) : static_cast<int>(fixedSign);
    if (f.lPx > 50.0 || f.rPx > 50.0)
      return t.error(p, f.where + ": blur too large to render (r = " + std::to_string(f.rPx) +
                            " px, l = " + std::to_string(f.lPx) + " px; at most 50 each)");
    Status v = validateFrame(scene, f);
    if (!v.isOk()) return t.error(p, f.where + ": " + v.message());
    scene.frames.push_back(f);
  }
  return Status::ok();
}

}  // namespace blurmatch::hwsim

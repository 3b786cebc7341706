#include <cmath>

#include "report/diagnosis_report.h"

#include "config/effect_vocabulary.h"

namespace blurmatch::estimation::diagnose {
namespace {

nlohmann::ordered_json num(double v) { return std::isfinite(v) ? nlohmann::ordered_json(v) : nlohmann::ordered_json(); }

}  // namespace

nlohmann::ordered_json toJson(const DiagnoseResult& r) {
  using J = nlohmann::ordered_json;
  J j;
  j["model"] = r.model;
  j["noise"] = {{"read_dn", r.noise.readDn}, {"shot_dn2_per_dn", r.noise.shotDn2PerDn}, {"samples", r.noise.samples}};
  j["noise_sigma_dn"] = r.noiseSigmaMidDn;
  if (r.noiseLinear)
    j["noise_linear"] = {{"read_dn", r.noiseLinear->readDn}, {"shot_dn2_per_dn", r.noiseLinear->shotDn2PerDn},
                         {"samples", r.noiseLinear->samples}};
  j["chi2_dof"] = r.fit.chi2Dof;
  j["rms_dn"] = r.fit.rmsDn;
  J params = J::object();
  for (const auto& [effect, rows] : r.params) {
    std::vector<double> values, sigmas;
    for (const auto& [name, value, sigma] : rows) values.push_back(value), sigmas.push_back(sigma);
    J p = J::object();
    if (const vocab::EffectSpec* spec = vocab::Vocabulary::instance().find(effect)) {
      p = vocab::paramsToJson(*spec, values);
      p.update(vocab::paramsToJson(*spec, sigmas, "_sigma"));
    }
    params[effect] = p;
  }
  j["params"] = params;
  J cands = J::array();
  for (const auto& c : r.candidates) {
    J p = J::object();
    if (const vocab::EffectSpec* spec = vocab::Vocabulary::instance().find(c.effect)) {
      p = vocab::paramsToJson(*spec, c.values);
      p.update(vocab::paramsToJson(*spec, c.sigmas, "_sigma"));
    }
    cands.push_back({{"effect", c.effect}, {"delta_bic", num(c.deltaBic)}, {"chi2_dof_after", num(c.chi2DofAfter)},
                     {"params", p}, {"excess_removed", num(c.excessRemoved)},
                     {"excess_beyond_floor_removed", num(excessBeyondFloorRemoved(c, r.candidateBaseChi2Dof))},
                     {"converged", c.converged},
                     {"iterations", c.iterations}, {"screened", c.screened}});
  }
  j["candidates"] = cands;
  j["candidate_frames"] = r.candidateFrames;
  j["verdict"] = {{"missing_effect", r.verdict.missingEffect ? J(*r.verdict.missingEffect) : J()},
                  {"unexplained", r.verdict.unexplained},
                  {"reason", r.verdict.reason},
                  {"chi2_dof", num(r.verdict.chi2Dof)},
                  {"dof", num(r.verdict.dof)},
                  {"noise_samples", r.verdict.noiseSamples},
                  {"bound_chi2_dof", num(r.verdict.boundChi2Dof)}};
  J frames = J::array();
  for (const auto& f : r.frames) {
    J fj{{"index", f.index}, {"status", f.status}};
    if (!f.message.empty()) fj["message"] = f.message;
    if (f.status == "ok") {
      fj["pixels"] = f.pixels;
      fj["chi2_dof"] = f.chi2Dof;
      fj["rms_dn"] = f.rmsDn;
      J p = J::object();
      for (const auto& [name, value] : f.params) p[name] = value;
      fj["params"] = p;
      if (r.motionFromExposure) {
        fj["l_measured_px"] = num(f.lMeasuredPx);
        fj["l_predicted_px"] = num(f.lPredictedPx);
      }
    }
    frames.push_back(fj);
  }
  j["frames"] = frames;
  J ladder = J::array();
  for (const auto& s : r.ladder) ladder.push_back({{"step", s.label}, {"model", s.model}, {"chi2_dof", s.chi2Dof}});
  j["ladder"] = ladder;
  const auto& s = r.analysis.scores;
  j["structure"] = {{"profile_asymmetry", s.profileAsymmetry}, {"tail_excess", s.tailExcess},
                    {"width_vs_position", s.widthVsPosition}, {"side_curvature", s.sideCurvature},
                    {"level_variation", s.levelVariation}, {"horizontal_asymmetry", s.horizontalAsymmetry}};
  J worst = J::array();
  for (size_t k = 0; k < r.analysis.profiles.size() && k < 10; ++k) {
    const auto& p = r.analysis.profiles[k];
    worst.push_back({{"frame", p.frameIndex}, {"edge", p.edge}, {"sector", p.sector}, {"normal_rad", p.normalRad},
                     {"chi2_per_pixel", p.chi2PerPixel}});
  }
  j["worst_edges"] = worst;
  j["thresholds"] = {{"delta_bic", kVerdictDeltaBic}, {"excess_fraction", kVerdictExcessFraction},
                     {"min_chi2_dof_drop", kVerdictMinChi2DofDrop}, {"complete_chi2_dof", kCompleteChi2Dof},
                     {"noise_bound_sigmas", kNoiseBoundSigmas}, {"model_floor_chi2_dof", kModelFloorChi2Dof}};
  return j;
}

}  // namespace blurmatch::estimation::diagnose

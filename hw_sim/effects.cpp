#include "hw_sim/effects.h"

namespace blurmatch::hwsim {

using nlohmann::json;

const std::vector<std::string>& knownEffectNames() {
  static const std::vector<std::string> names = {"defocus_gradient", "gaussian_blur", "lens_distortion",
                                                 "vignetting",       "sensor_crosstalk", "exposure_offset",
                                                 "response_curve"};
  return names;
}

json EffectSet::toJson() const {
  json j = json::object();
  if (defocusGradient) {
    j["defocus_gradient"] = json::object();
    if (defocusFocusM) j["defocus_gradient"]["focus_m"] = *defocusFocusM;
  }
  if (gaussianSigmaPx) j["gaussian_blur"] = {{"sigma_px", *gaussianSigmaPx}};
  if (lensDistortion) j["lens_distortion"] = {{"coeffs", *lensDistortion}};
  if (vignetting) {
    json v = {{"k1", vignetting->k1}, {"k2", vignetting->k2}};
    if (vignetting->cx) v["cx"] = *vignetting->cx;
    if (vignetting->cy) v["cy"] = *vignetting->cy;
    j["vignetting"] = v;
  }
  if (crosstalkFraction) j["sensor_crosstalk"] = {{"fraction", *crosstalkFraction}};
  if (exposureOffsetUs) j["exposure_offset"] = {{"offset_us", *exposureOffsetUs}};
  if (responseGamma) j["response_curve"] = {{"gamma", *responseGamma}};
  return j;
}

EffectSet EffectSet::mergedWith(const EffectSet& o) const {
  EffectSet m = *this;
  if (o.responseGamma) m.responseGamma = o.responseGamma;
  if (o.vignetting) m.vignetting = o.vignetting;
  if (o.defocusGradient) {
    m.defocusGradient = true;
    m.defocusFocusM = o.defocusFocusM ? o.defocusFocusM : defocusFocusM;
  }
  if (o.gaussianSigmaPx) m.gaussianSigmaPx = o.gaussianSigmaPx;
  if (o.lensDistortion) m.lensDistortion = o.lensDistortion;
  if (o.exposureOffsetUs) m.exposureOffsetUs = o.exposureOffsetUs;
  if (o.crosstalkFraction) m.crosstalkFraction = o.crosstalkFraction;
  return m;
}

Expected<EffectSet> parseEffects(const KeyTree& t, const json& obj, const std::string& path) {
  EffectSet e;
  if (obj.is_null()) return e;
  if (!obj.is_object()) return t.error(path, "must be a mapping of effect names to their parameters");
  using R = KeyTree::Range;
  for (const auto& [name, params] : obj.items()) {
    const std::string p = KeyTree::join(path, name);
    const json& q = params.is_null() ? json::object() : params;
    if (name == "response_curve") {
      BM_RETURN_IF_ERROR(t.checkObject(q, p, {"gamma"}));
      BM_ASSIGN_OR_RETURN(e.responseGamma, t.number(q, p, "gamma", std::nullopt, R{0.1, 10.0}));
    } else if (name == "vignetting") {
      BM_RETURN_IF_ERROR(t.checkObject(q, p, {"k1", "k2", "cx", "cy"}));
      VignettingSpec v;
      BM_ASSIGN_OR_RETURN(v.k1, t.number(q, p, "k1", std::nullopt, R{-1.0, 1.0}));
      BM_ASSIGN_OR_RETURN(v.k2, t.number(q, p, "k2", 0.0, R{-1.0, 1.0}));
      BM_ASSIGN_OR_RETURN(v.cx, t.optionalNumber(q, p, "cx"));
      BM_ASSIGN_OR_RETURN(v.cy, t.optionalNumber(q, p, "cy"));
      // The gain must stay positive out to rho = 2 (an off-centre corner).
      for (double rho = 0.0; rho <= 2.0; rho += 0.01) {
        const double r2 = rho * rho;
        if (1.0 + v.k1 * r2 + v.k2 * r2 * r2 <= 0.05)
          return t.error(p, "gain 1 + k1 rho^2 + k2 rho^4 falls to " + std::to_string(1.0 + v.k1 * r2 + v.k2 * r2 * r2) +
                                " at rho = " + std::to_string(rho) + " (must stay > 0.05 up to rho = 2)");
      }
      e.vignetting = v;
    } else if (name == "defocus_gradient") {
      BM_RETURN_IF_ERROR(t.checkObject(q, p, {"focus_m"}));
      e.defocusGradient = true;
      BM_ASSIGN_OR_RETURN(e.defocusFocusM, t.optionalNumber(q, p, "focus_m", R{0.0, 1e6, true}));
    } else if (name == "gaussian_blur") {
      BM_RETURN_IF_ERROR(t.checkObject(q, p, {"sigma_px"}));
      BM_ASSIGN_OR_RETURN(e.gaussianSigmaPx, t.number(q, p, "sigma_px", std::nullopt, R{0.0, 10.0}));
    } else if (name == "lens_distortion") {
      BM_RETURN_IF_ERROR(t.checkObject(q, p, {"coeffs"}));
      BM_ASSIGN_OR_RETURN(auto c, t.vector(q, p, "coeffs", 5, std::nullopt));
      std::array<double, 5> a{};
      for (size_t i = 0; i < 5; ++i) {
        if (std::abs(c[i]) > 10.0)
          return t.error(p + ".coeffs[" + std::to_string(i) + "]", "must be within [-10, 10]");
        a[i] = c[i];
      }
      e.lensDistortion = a;
    } else if (name == "exposure_offset") {
      BM_RETURN_IF_ERROR(t.checkObject(q, p, {"offset_us"}));
      BM_ASSIGN_OR_RETURN(e.exposureOffsetUs, t.number(q, p, "offset_us", std::nullopt, R{-1e7, 1e7}));
    } else if (name == "sensor_crosstalk") {
      BM_RETURN_IF_ERROR(t.checkObject(q, p, {"fraction"}));
      BM_ASSIGN_OR_RETURN(e.crosstalkFraction, t.number(q, p, "fraction", std::nullopt, R{0.0, 0.5}));
    } else if (name == "defocus" || name == "motion" || name == "pixel_aperture") {
      return t.error(p, "is part of the base model, not an effect (give r_px, l_px, theta_rad per frame)");
    } else {
      std::string list;
      for (const auto& n : knownEffectNames()) list += (list.empty() ? "" : ", ") + n;
      return t.error(p, "unknown effect (known: " + list + ")");
    }
  }
  return e;
}

}  // namespace blurmatch::hwsim

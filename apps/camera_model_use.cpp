#include "apps/camera_model_use.h"

#include <cmath>
#include <sstream>

#include "config/config_text.h"
#include "config/effect_vocabulary.h"

namespace blurmatch::app {

session::CameraModelFile cameraModelFromDiagnosis(const estimation::diagnose::DiagnoseResult& result,
                                                  const session::SessionInfo& info, const std::string& sessionDir) {
  session::CameraModelFile m;
  m.session = sessionDir;
  m.width = info.camera.width, m.height = info.camera.height, m.bitDepth = info.camera.bitDepth;
  if (info.camera.intrinsics) {
    const auto& k = *info.camera.intrinsics;
    m.fx = k.fx, m.fy = k.fy, m.cx = k.cx, m.cy = k.cy;
    m.distortion = k.distortion;
  }
  m.model = result.model;
  const auto& vocabulary = vocab::Vocabulary::instance();
  for (const auto& [effect, rows] : result.params) {
    const vocab::EffectSpec* spec = vocabulary.find(effect);
    if (!spec || spec->base || spec->scope != vocab::Scope::kSession || spec->plugin) continue;
    session::CameraModelFile::Effect e{effect, {}, {}};
    for (const auto& [name, value, sigma] : rows) e.values.push_back(value), e.sigmas.push_back(sigma);
    if (spec->stage == vocab::Stage::kGeometry && e.values.size() == 5) {
      // A fitted distortion adds to the calibration's: folded into the intrinsics.
      for (size_t i = 0; i < 5; ++i) m.distortion[i] += e.values[i], m.distortionSigma[i] = e.sigmas[i];
      continue;
    }
    m.effects.push_back(std::move(e));
  }
  m.readDn = result.noise.readDn, m.shotDn2PerDn = result.noise.shotDn2PerDn;
  if (result.noiseLinear) m.noiseLinear = std::array<double, 2>{result.noiseLinear->readDn, result.noiseLinear->shotDn2PerDn};
  m.chi2Dof = result.fit.chi2Dof;
  m.frames = static_cast<int>(result.fit.residualsDn.size());
  m.pixels = result.fit.residualCount;
  return m;
}

Expected<std::string> applyCameraModel(const session::CameraModelFile& model, const session::SessionInfo& info,
                                       estimation::EstimatorOptions& options, estimation::CameraModel* camera) {
  if (model.width != info.camera.width || model.height != info.camera.height)
    return invalidArgument("the camera model is of a " + std::to_string(model.width) + "x" +
                           std::to_string(model.height) + " camera, the session's is " +
                           std::to_string(info.camera.width) + "x" + std::to_string(info.camera.height));
  std::ostringstream used;
  auto sep = [&] { return used.tellp() > 0 ? ", " : ""; };
  if (auto gamma = model.value("response_curve", "gamma")) {
    options.responseGamma = *gamma;
    used << sep() << "response_curve gamma " << formatNumber(*gamma);
  }
  if (model.values("vignetting")) {
    estimation::EstimatorOptions::Vignetting v;
    v.k1 = model.value("vignetting", "k1").value_or(0.0);
    v.k2 = model.value("vignetting", "k2").value_or(0.0);
    v.cx = model.value("vignetting", "cx").value_or(model.cx);
    v.cy = model.value("vignetting", "cy").value_or(model.cy);
    options.vignetting = v;
    used << sep() << "vignetting k1 " << formatNumber(v.k1) << " k2 " << formatNumber(v.k2) << " centre ("
         << formatNumber(v.cx) << ", " << formatNumber(v.cy) << ")";
  }
  if (auto sigma = model.value("gaussian_blur", "sigma_px")) {
    options.gaussianSigmaPx = std::max(0.0, *sigma);
    used << sep() << "gaussian_blur sigma " << formatNumber(*sigma) << " px";
  }
  if (camera && model.hasDistortion()) {
    camera->distortion = model.distortion;
    used << sep() << "distortion [";
    for (size_t i = 0; i < 5; ++i) used << (i ? ", " : "") << formatNumber(model.distortion[i]);
    used << "]";
  }
  for (const auto& e : model.effects)
    if (e.name != "response_curve" && e.name != "vignetting" && e.name != "gaussian_blur")
      used << sep() << e.name << " (not used by the estimate)";
  return used.str();
}

Expected<std::string> applyCameraModelToScene(const session::CameraModelFile& model, const std::string& source,
                                              hwsim::Scene& scene) {
  if (model.width != scene.camera.width || model.height != scene.camera.height)
    return invalidArgument(source + ": the camera model is of a " + std::to_string(model.width) + "x" +
                           std::to_string(model.height) + " camera, the scene's is " +
                           std::to_string(scene.camera.width) + "x" + std::to_string(scene.camera.height));
  std::ostringstream used;
  scene.camera.fx = model.fx, scene.camera.fy = model.fy, scene.camera.cx = model.cx, scene.camera.cy = model.cy;
  scene.camera.distortion = model.distortion;
  used << "intrinsics fx " << formatNumber(model.fx) << " fy " << formatNumber(model.fy) << " cx "
       << formatNumber(model.cx) << " cy " << formatNumber(model.cy);
  if (model.hasDistortion()) {
    used << ", distortion [";
    for (size_t i = 0; i < 5; ++i) used << (i ? ", " : "") << formatNumber(model.distortion[i]);
    used << "]";
  }
  const double levelBefore = scene.paperElectrons / scene.sensor.gain();
  scene.sensor.bitDepth = model.bitDepth;
  // The model's effects, in their vocabulary form, read by hw_sim's own parser.
  nlohmann::json effects = nlohmann::json::object();
  const auto& vocabulary = vocab::Vocabulary::instance();
  for (const auto& e : model.effects) {
    const vocab::EffectSpec* spec = vocabulary.find(e.name);
    if (!spec) return invalidArgument(source + ": effects." + e.name + ": not an effect");
    effects[e.name] = vocab::paramsToJson(*spec, e.values);
    used << ", " << e.name;
  }
  const hwsim::KeyTree tree = hwsim::KeyTree::fromJson(effects, source);
  BM_ASSIGN_OR_RETURN(const hwsim::EffectSet modelEffects, hwsim::parseEffects(tree, tree.root(), "effects"));
  for (auto& f : scene.frames) f.effects = f.effects.mergedWith(modelEffects);
  // The noise: Poisson-Gaussian in the linear signal, var = read^2 + shot * level.
  const double readDn = model.noiseLinear ? (*model.noiseLinear)[0] : model.readDn;
  const double shot = model.noiseLinear ? (*model.noiseLinear)[1] : model.shotDn2PerDn;
  // Refused with the field named: a negative coefficient, or one so small that
  // its gain (1 / shot e-/DN) and full well (fs / shot e-) leave hw_sim's ranges.
  const std::string shotKey = source + ": " + (model.noiseLinear ? "noise_linear" : "noise") + ".shot_dn2_per_dn " +
                              formatNumber(shot);
  if (!std::isfinite(shot) || shot < 0)
    return invalidArgument(shotKey + ": a shot-noise coefficient must be >= 0 (0: the scene's noise)");
  if (shot > 0 && std::isfinite(readDn)) {
    const double gain = 1.0 / shot;  // electrons per DN
    scene.sensor.gainEPerDn = gain;
    scene.sensor.readNoiseE = std::max(0.0, readDn) * gain;
    scene.sensor.fullWellE = scene.sensor.fullScale() * gain;
    BM_RETURN_IF_ERROR(hwsim::validateSensorNoise(
        scene.sensor, shotKey + " (at least " + formatNumber(std::max(scene.sensor.fullScale() / 1e7, 1e-6)) +
                          " for a " + std::to_string(scene.sensor.bitDepth) + "-bit camera)"));
    used << ", noise gain " << formatNumber(gain) << " e-/DN, read " << formatNumber(scene.sensor.readNoiseE) << " e-";
  }
  // The same paper level in DN as the scene gave it (the lab's exposure).
  scene.paperElectrons = std::max(1.0, levelBefore * scene.sensor.gain());
  for (const auto& f : scene.frames) BM_RETURN_IF_ERROR(hwsim::validateFrame(scene, f));
  return used.str();
}

}  // namespace blurmatch::app

#include "apps/camera_model_use.h"

#include <cmath>
#include <sstream>

#include "config/config_text.h"
#include "config/effect_vocabulary.h"
#include "estimation/model/applied_model.h"
#include "estimation/model/effect.h"

namespace blurmatch::app {

session::CameraModelFile cameraModelFromDiagnosis(const estimation::diagnose::DiagnoseResult& result,
                                                  const session::SessionInfo& info, const std::string& sessionDir) {
  session::CameraModelFile m;
  m.session = sessionDir;
  m.width = info.camera.width, m.height = info.camera.height, m.bitDepth = info.camera.bitDepth;
  m.record = session::cameraRecordOf(info);
  if (info.camera.intrinsics) {
    const auto& k = *info.camera.intrinsics;
    m.fx = k.fx, m.fy = k.fy, m.cx = k.cx, m.cy = k.cy;
    m.distortion = k.distortion;
  }
  m.model = result.model;
  const auto& vocabulary = vocab::Vocabulary::instance();
  for (const auto& [effect, rows] : result.params) {
    const vocab::EffectSpec* spec = vocabulary.find(effect);
    if (!spec || spec->base || spec->scope != vocab::Scope::kSession) continue;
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

CameraMatch matchCameraModel(const session::CameraModelFile& model, const session::SessionInfo& info) {
  CameraMatch out;
  const auto& cam = info.camera;
  if (model.width != cam.width || model.height != cam.height)
    out.refusals.push_back("the camera model is of a " + std::to_string(model.width) + "x" +
                           std::to_string(model.height) + " camera, the session's is " + std::to_string(cam.width) +
                           "x" + std::to_string(cam.height));
  if (model.bitDepth != cam.bitDepth)
    out.refusals.push_back("the camera model is of a " + std::to_string(model.bitDepth) + "-bit camera, the session's is " +
                           std::to_string(cam.bitDepth) + "-bit (its response curve is relative to another full scale)");
  if (model.record && model.record->pixelFormat != cam.pixelFormat)
    out.refusals.push_back("the camera model is of a " + model.record->pixelFormat + " camera, the session's is " +
                           cam.pixelFormat);
  if (model.record) {
    const auto here = session::cameraRecordOf(info);
    if (!model.record->serial.empty() && !here.serial.empty() && model.record->serial != here.serial)
      out.warnings.push_back("the camera model is of the camera with serial " + model.record->serial +
                             ", the session's has serial " + here.serial);
    else if ((model.record->serial.empty() || here.serial.empty()) && !model.record->deviceId.empty() &&
             !here.deviceId.empty() && model.record->deviceId != here.deviceId)
      out.warnings.push_back("the camera model is of device " + model.record->deviceId + ", the session's is " +
                             here.deviceId);
  } else if (model.createdBy == "blurmatch diagnose --json") {
    out.notes.push_back("a diagnosis JSON records no camera: its effects are taken as this session's camera's");
    return out;  // its size, bit depth and intrinsics are the session's own
  } else {
    out.notes.push_back("it records no camera beyond its size, bit depth and intrinsics (written before models "
                        "recorded their camera): its pixel format and serial are not checked");
  }
  if (!cam.intrinsics) {
    out.notes.push_back("the session has no calibration: the model's intrinsics are not compared");
    return out;
  }
  const auto& k = *cam.intrinsics;
  std::ostringstream differ;
  auto focal = [&](const char* name, double m, double s) {
    if (std::abs(m - s) > kModelFocalTolerance * std::abs(s))
      differ << (differ.tellp() > 0 ? ", " : "") << name << " " << formatNumber(m) << " against the session's "
             << formatNumber(s);
  };
  auto centre = [&](const char* name, double m, double s) {
    if (std::abs(m - s) > kModelCentreTolerancePx)
      differ << (differ.tellp() > 0 ? ", " : "") << name << " " << formatNumber(m) << " against the session's "
             << formatNumber(s);
  };
  focal("fx", model.fx, k.fx), focal("fy", model.fy, k.fy), centre("cx", model.cx, k.cx), centre("cy", model.cy, k.cy);
  if (differ.tellp() > 0)
    out.warnings.push_back("the camera model's intrinsics are another camera's (" + differ.str() + "; tolerance " +
                           formatNumber(100 * kModelFocalTolerance) + " % in focal length, " +
                           formatNumber(kModelCentreTolerancePx) + " px in the principal point)");
  return out;
}

Expected<session::CameraModelFile> loadCameraModel(const std::string& path, const session::SessionInfo& info,
                                                   const std::string& verb, bool acceptForeign, std::ostream& messages) {
  BM_ASSIGN_OR_RETURN(session::CameraModelFile model, session::readModelArgument(path, info));
  const CameraMatch match = matchCameraModel(model, info);
  // A size of another camera is never taken: every per-pixel field would be
  // somewhere else. Bit depth and pixel format are refused unless accepted.
  const bool sizeDiffers = model.width != info.camera.width || model.height != info.camera.height;
  if (!match.refusals.empty() && (sizeDiffers || !acceptForeign)) {
    std::string why;
    for (const auto& r : match.refusals) why += (why.empty() ? "" : "; ") + r;
    return invalidArgument(path + ": " + why +
                           (sizeDiffers ? "" : " (--foreign-model uses it anyway)"));
  }
  for (const auto& r : match.refusals)
    messages << "blurmatch " << verb << ": warning: camera model " << path << ": " << r
             << " (used anyway: --foreign-model)\n";
  for (const auto& w : match.warnings)
    messages << "blurmatch " << verb << ": warning: camera model " << path << ": " << w
             << (acceptForeign ? " (used anyway: --foreign-model)" : "; the session's own camera is used for the geometry, "
                                                                      "the model for the rest: is it this camera's?")
             << "\n";
  for (const auto& n : match.notes) messages << "blurmatch " << verb << ": note: camera model " << path << ": " << n << "\n";
  return model;
}

Expected<std::string> applyCameraModel(const session::CameraModelFile& model, const session::SessionInfo& info,
                                       estimation::EstimatorOptions& options, estimation::CameraModel* camera,
                                       unsigned leaveOut) {
  if (model.width != info.camera.width || model.height != info.camera.height)
    return invalidArgument("the camera model is of a " + std::to_string(model.width) + "x" +
                           std::to_string(model.height) + " camera, the session's is " +
                           std::to_string(info.camera.width) + "x" + std::to_string(info.camera.height));
  namespace em = estimation::model;
  std::vector<em::ModelEffect> effects;
  std::vector<std::string> switchedOff;
  for (const auto& e : model.effects) {
    if (leaveOut) {
      auto made = em::EffectRegistry::instance().make(e.name);
      if (made && ((*made)->hooks() & leaveOut)) {
        switchedOff.push_back(e.name);
        continue;
      }
    }
    effects.push_back({e.name, e.values});
  }
  em::ApplyContext context;
  context.width = info.camera.width, context.height = info.camera.height;
  context.cx = info.camera.intrinsics ? info.camera.intrinsics->cx : model.cx;
  context.cy = info.camera.intrinsics ? info.camera.intrinsics->cy : model.cy;
  context.fullScale = static_cast<double>((1 << info.camera.bitDepth) - 1);
  BM_ASSIGN_OR_RETURN(std::shared_ptr<const em::AppliedCameraModel> applied,
                      em::AppliedCameraModel::create(effects, context, ""));
  std::ostringstream used;
  used << applied->describe();
  auto sep = [&] { return used.tellp() > 0 ? ", " : ""; };
  if (camera && (model.hasDistortion() || applied->distorts())) {
    camera->distortion = applied->distortion(model.distortion);
    used << sep() << "distortion [";
    for (size_t i = 0; i < 5; ++i) used << (i ? ", " : "") << formatNumber(camera->distortion[i]);
    used << "]";
  }
  for (const auto& n : switchedOff) used << sep() << n << " (switched off)";
  std::string notApplied;
  for (const auto& n : applied->notApplied()) notApplied += (notApplied.empty() ? "" : "; ") + n;
  if (!notApplied.empty()) used << "; not applied: " << notApplied;
  options.cameraModel = std::move(applied);
  return used.str();
}

Expected<std::string> applyCameraModelToScene(const session::CameraModelFile& model, const std::string& source,
                                              hwsim::Scene& scene) {
  if (model.width != scene.camera.width || model.height != scene.camera.height)
    return invalidArgument(source + ": the camera model is of a " + std::to_string(model.width) + "x" +
                           std::to_string(model.height) + " camera, the scene's is " +
                           std::to_string(scene.camera.width) + "x" + std::to_string(scene.camera.height));
  std::ostringstream used;
  // The scene is rendered as the model's camera: what of the scene's own camera
  // that replaces is said (beyond the tolerances of matchCameraModel).
  std::ostringstream replaced;
  auto replacing = [&](const std::string& what) { replaced << (replaced.tellp() > 0 ? ", " : "") << what; };
  if (scene.sensor.bitDepth != model.bitDepth) replacing(std::to_string(scene.sensor.bitDepth) + "-bit");
  if (std::abs(scene.camera.fx - model.fx) > kModelFocalTolerance * model.fx ||
      std::abs(scene.camera.fy - model.fy) > kModelFocalTolerance * model.fy)
    replacing("fx " + formatNumber(scene.camera.fx) + " fy " + formatNumber(scene.camera.fy));
  if (std::abs(scene.camera.cx - model.cx) > kModelCentreTolerancePx ||
      std::abs(scene.camera.cy - model.cy) > kModelCentreTolerancePx)
    replacing("cx " + formatNumber(scene.camera.cx) + " cy " + formatNumber(scene.camera.cy));
  if (replaced.tellp() > 0) used << "the scene's camera (" << replaced.str() << ") replaced by the model's: ";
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

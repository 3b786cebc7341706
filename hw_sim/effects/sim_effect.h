// hw_sim's physical effects, one class per file (hw_sim/effects/*.cpp), found
// by name in one registry. An effect's name, parameters, bounds, defaults and
// JSON form are the vocabulary's (config/effect_vocabulary.h, docs/effects.md);
// its formulas are hw_sim's own, brute force, never the estimation model's
// (hw_sim never includes estimation/ code: its truth would check the model
// against itself).
//
// Each effect acts at its place in image formation through hooks, in this
// order (docs/hw_sim.md, "Image formation"):
//
//   1. lens()       geometry: adds to the camera's OpenCV distortion coefficients
//   2. psf()        optics: what the renderer's PSF kernel takes beyond the
//                   base model (an extra Gaussian, a depth-dependent defocus)
//   3. exposureUs() sensor: the effective exposure from the reported one
//   4. gain()       sensor: a gain field on the mean electrons, at pixel centres
//   5. charge()     sensor: charge moved between neighbouring pixels
//   6. response()   camera: the response curve on the read-out DN, before rounding
//
// A hook an effect does not override changes nothing; has*() say which of the
// per-pixel hooks an effect has, so that an image without them is untouched.
//
// Adding a built-in effect: one file in hw_sim/effects/ with the class and
// one line BLURMATCH_REGISTER_SIM_EFFECT(Class), and the file in
// hw_sim/CMakeLists.txt. A user's plugin brings its simulator side the same
// way with BLURMATCH_PLUGIN_SIM_EFFECT(Class) beside its model side
// (estimation/model/plugin.h; `blurmatch simulate --plugin FILE.so`;
// docs/tutorial-add-an-effect.md). This header needs no OpenCV.
#pragma once

#include <array>
#include <cstddef>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "config/effect_vocabulary.h"
#include "config/status.h"

namespace blurmatch::hwsim {

// An effect's parameter values, in the order of its description's params;
// NaN for an optional one a scene left out (a principal point, the lens's focus).
using SimParams = std::vector<double>;

// What the renderer's PSF kernel takes beyond r, l and theta (psf_kernel.h).
struct SimPsf {
  double gaussianSigmaPx = 0;           // an extra Gaussian convolved with the optical PSF
  std::optional<double> defocusFocusM;  // r varies with depth: r(w) = r_px |1/w_f - 1/w| / |1/w_f - 1/z_c|
};

// The frame an effect's check sees.
struct SimFrameFacts {
  double exposureUs = 0;    // reported
  double rPx = 0;           // the defocus radius at the marker centre
  double centreDepthM = 0;  // the marker centre's depth z_c
  int width = 0, height = 0;
};

class SimEffect {
 public:
  virtual ~SimEffect();
  virtual std::string name() const = 0;
  // The description its parameters are read by: the vocabulary's entry of
  // name() unless the effect brings its own (an effect the vocabulary lacks).
  // nullptr when there is none.
  virtual const vocab::EffectSpec* spec() const;

  // A check of the parsed values beyond their bounds: an error message for the
  // parameter `param` (its JSON key), or nullopt when they are fine.
  struct ParamError {
    std::string param, message;
  };
  virtual std::optional<ParamError> checkParams(const SimParams&) const { return std::nullopt; }
  // A check against the frame it renders (a message naming the scene key), or nullopt.
  virtual std::optional<std::string> checkFrame(const SimParams&, const SimFrameFacts&) const { return std::nullopt; }

  // 1. Geometry.
  virtual void lens(const SimParams&, std::array<double, 5>& /*distortion*/) const {}
  // 2. Optics.
  virtual void psf(const SimParams&, SimPsf&) const {}
  // 3. The effective exposure.
  virtual double exposureUs(const SimParams&, double reportedUs) const { return reportedUs; }
  // 4. Gain at pixel centre (x, y); halfDiagPx: half the image diagonal.
  virtual bool hasGain() const { return false; }
  virtual double gain(const SimParams&, double /*x*/, double /*y*/, double /*halfDiagPx*/) const { return 1.0; }
  // 5. Charge moved between pixels of the mean electrons: `pixels` is row-major,
  // width x height, row y at pixels + y * rowStride (in doubles).
  virtual bool hasCharge(const SimParams&) const { return false; }
  virtual void charge(const SimParams&, double* /*pixels*/, int /*width*/, int /*height*/, size_t /*rowStride*/) const {}
  // 6. Response: read-out DN (before rounding) to output DN; fs = full scale.
  virtual bool hasResponse() const { return false; }
  virtual double response(const SimParams&, double dn, double /*fs*/) const { return dn; }
};

// One effect of a frame with its values.
struct ActiveEffect {
  const SimEffect* effect = nullptr;
  SimParams params;
};

// The effects hw_sim renders, by name, in the order they were registered
// (built-in: the vocabulary's order of image formation; then plugins').
class SimEffectRegistry {
 public:
  static SimEffectRegistry& instance();
  // InvalidArgument when the name is taken or the effect has no description.
  Status add(std::unique_ptr<SimEffect> effect);
  const SimEffect* find(const std::string& name) const;
  std::vector<std::string> names() const;
  // Its place among the registered effects (for ordering); -1 when absent.
  int order(const SimEffect* effect) const;

 private:
  std::vector<std::unique_ptr<SimEffect>> effects_;
};

// Registers an effect at start-up; logs (category Sim) when it is refused.
bool registerSimEffect(std::unique_ptr<SimEffect> effect);

}  // namespace blurmatch::hwsim

#define BLURMATCH_REGISTER_SIM_EFFECT(Class) \
  const bool kSimEffectRegistered##Class = ::blurmatch::hwsim::registerSimEffect(std::make_unique<Class>());

// In a plugin, beside BLURMATCH_PLUGIN_EFFECT (which carries the version tag):
// exports the function `simulate --plugin` calls to register the simulator side.
#define BLURMATCH_PLUGIN_SIM_EFFECT(Class)                                                         \
  extern "C" __attribute__((visibility("default"))) bool blurmatch_plugin_register_sim() {         \
    return ::blurmatch::hwsim::SimEffectRegistry::instance().add(std::make_unique<Class>()).isOk(); \
  }

// The image-formation model as named effects (docs/effects.md): the plugin
// interface every effect implements, built in or a user's own.
//
// An effect is one class in one file. Its description (name, parameters with
// units, bounds and neutral values, scope, JSON form) lives once, in the
// vocabulary (config/effect_vocabulary.h): a built-in effect takes it from
// there by name; a plugin's effect returns its own from spec(), and the
// registry adds it to the vocabulary. The class contributes to the prediction
// through hooks, each called at its place in the order of image formation:
//
//   distortion  (lens)      adds to OpenCV's (k1, k2, p1, p2, k3) of the session's intrinsics
//   psf         (optics)    sets or changes the local PSF: r, l, theta, pixel box, extra Gaussian variance
//   linear      (signal)    maps the edge spread E (0 dark .. 1 bright) to a linear signal (DN)
//   gain        (sensor)    multiplies the linear signal (a field over the image)
//   taps        (sensor)    mixes the linear signal of neighbouring pixels (charge cross-talk ...)
//   response    (camera)    maps the linear signal to the output DN (non-linear response)
//
// The hooks are templates in the effect class (one body for double and for the
// Ceres Jets the fit differentiates with): derive from EffectBase<YourClass> and
// define only the hooks you need, as `template <typename T> void psfT(...) const`.
// EffectBase finds which ones the class declares (hooks()): the per-pixel hooks
// of the others are not called at all, and nothing about them is declared by
// hand (a distortion hook is what makes the model undistort).
//
// Checklist: adding an effect (built in or your own)
//   1. Built in: describe it in the vocabulary (config/effect_vocabulary.cpp)
//      and in docs/effects.md: a row in the table of effects (its cause and
//      what it does, word for word) and one per parameter in "Every parameter"
//      (a unit test holds the page to the table field by field). Your own:
//      return its description from spec() (vocab::EffectSpec).
//   2. Write one file with one class deriving from EffectBase<Class>: name()
//      and the hooks it contributes (templates); starts() where one start is
//      not enough. At its neutral parameters the effect must change nothing.
//   3. Add one registration line after the class: BLURMATCH_REGISTER_EFFECT(Class)
//      (inside an anonymous namespace of your own namespace).
//   4. Built in: add the file to EFFECT_SOURCES in estimation/CMakeLists.txt.
//      A user's own: compile the file into your program (not into a static
//      library nobody references) and link blurmatch::estimation_effects.
//   5. Run the generic test (tests/unit/test_model_effects.cpp): it finds the
//      new effect in the registry and checks derivatives against finite
//      differences, the neutral parameters and the JSON round trip.
//   6. `blurmatch diagnose SESSION --effects +yourname` fits it; a built-in
//      session-scope effect is also tried as a candidate automatically.
#pragma once

#include <array>
#include <cmath>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <type_traits>
#include <vector>

#include <ceres/jet.h>
#include <nlohmann/json.hpp>

#include "config/effect_vocabulary.h"
#include "config/status.h"

namespace blurmatch::estimation::model {

// The Jet type the session fit differentiates with (ceres::DynamicAutoDiffCostFunction's stride).
inline constexpr int kJetStride = 16;
using Jet = ceres::Jet<double, kJetStride>;

using vocab::Scope;

// A parameter as the fit uses it: the vocabulary's own description (name,
// unit, bounds, neutral value, finite-difference step, start).
using ParamSpec = vocab::Param;

// What an effect's starting points may depend on.
struct StartContext {
  double typicalDepthM = 1;  // the marker's typical depth over the session
  double cx = 0, cy = 0;     // the principal point, px
  int width = 0, height = 0;
};

// Where the pixel's light comes from (inputs of the psf hook).
template <typename T>
struct PsfContext {
  T depthM = T(1);        // camera-frame depth of the marker point seen at the pixel
  T centreDepthM = T(1);  // depth of the marker centre
  double exposureUs = 0;  // the frame's reported exposure (0 when unknown)
  bool motionFromExposure = false;  // --motion exposure: l from the image velocity
  double speedPxPerUs = 0;          // the marker centre's image speed (motionFromExposure)
  double velocityRad = 0;           // its direction, image axes
};

// The local PSF at the pixel: defocus * motion * pixel box * Gaussian.
template <typename T>
struct PsfState {
  T rPx = T(0);
  T lPx = T(0);
  T thetaRad = T(0);
  bool pixelAperture = false;
  T gaussVarPx2 = T(0);
};

// Where the pixel is (inputs of the gain hook).
struct PixelContext {
  double u = 0, v = 0;  // pixel centre (integer coordinates)
  int width = 0, height = 0;
  double cx = 0, cy = 0;  // principal point
  double fullScale = 255;
};

// One tap of a neighbour mix: the linear signal at (u + du, v + dv) times weight.
template <typename T>
struct Tap {
  int du = 0, dv = 0;
  T weight = T(0);
};

class Effect {
 public:
  virtual ~Effect() = default;
  virtual std::string name() const = 0;
  // The effect's description: a built-in effect's from the vocabulary (by
  // name); a plugin overrides it with its own.
  virtual vocab::EffectSpec spec() const;
  // From spec(), kept after the first call.
  const vocab::EffectSpec& vocabulary() const;
  // The parameters, in order: vocabulary().params.
  const std::vector<ParamSpec>& params() const;
  std::string description() const { return vocabulary().does; }
  Scope scope() const { return vocabulary().scope; }
  // True for the effects of the base model (always on).
  bool base() const { return vocabulary().base; }
  // True when the effect only makes sense with --motion exposure.
  virtual bool needsExposureMotion() const { return false; }
  // True when the effect's per-frame parameters are unused with --motion exposure
  // (its psf hook then takes them from the exposure): the fit holds them fixed.
  virtual bool frameParamsFromExposure() const { return false; }
  // For an effect with a `linear` hook: the indices of the parameters that are
  // its output at E = 0 and at E = 1 (the dark and bright linear levels), so
  // that a fit can carry a frame's output levels across a change of response
  // (the diagnosis does, adding a response curve). The generic test holds every
  // declaration to the hook (tests/unit/test_model_effects.cpp).
  virtual std::optional<std::array<int, 2>> linearLevels() const { return std::nullopt; }
  // True when the effect has a `distortion` hook (the model then undistorts every pixel).
  bool distorts() const { return (hooks() & kDistortionHook) != 0; }
  // Starting points for a fit (each a full parameter vector); the first is the
  // default. Beyond two, the two with the lowest chi2 at the start are screened
  // by a short fit, and the best is fitted. Default: the initial/neutral values.
  virtual std::vector<std::vector<double>> starts(const StartContext& context) const;

  // The hooks the effect defines (EffectBase: the templates it declares
  // itself): the forward model calls only those.
  enum Hook : unsigned { kPsfHook = 1, kLinearHook = 2, kGainHook = 4, kResponseHook = 8, kDistortionHook = 16 };
  virtual unsigned hooks() const = 0;

  // The hooks, for double and for Jet (implemented by EffectBase from the templates).
  virtual void distortion(const double* p, double* coeffs) const = 0;
  virtual void distortion(const Jet* p, Jet* coeffs) const = 0;
  virtual void psf(const double* p, const PsfContext<double>& c, PsfState<double>& s) const = 0;
  virtual void psf(const Jet* p, const PsfContext<Jet>& c, PsfState<Jet>& s) const = 0;
  // Returns true when it set `value` (photometry); others leave it.
  virtual bool linear(const double* p, const double& edgeSpread, double& value) const = 0;
  virtual bool linear(const Jet* p, const Jet& edgeSpread, Jet& value) const = 0;
  virtual void gain(const double* p, const PixelContext& c, double& value) const = 0;
  virtual void gain(const Jet* p, const PixelContext& c, Jet& value) const = 0;
  // Appends taps; an effect with none appends nothing (the pixel keeps weight 1).
  virtual bool taps(const double* p, std::vector<Tap<double>>& out) const = 0;
  virtual bool taps(const Jet* p, std::vector<Tap<Jet>>& out) const = 0;
  virtual void response(const double* p, double fullScale, double& value) const = 0;
  virtual void response(const Jet* p, double fullScale, Jet& value) const = 0;

 private:
  mutable std::once_flag once_;
  mutable vocab::EffectSpec spec_;
};

// Implements Effect's virtual hooks from the Derived class's templates; the
// defaults here change nothing.
template <typename Derived>
class EffectBase : public Effect {
 public:
  template <typename T>
  void distortionT(const T*, T*) const {}
  template <typename T>
  void psfT(const T*, const PsfContext<T>&, PsfState<T>&) const {}
  template <typename T>
  bool linearT(const T*, const T&, T&) const {
    return false;
  }
  template <typename T>
  void gainT(const T*, const PixelContext&, T&) const {}
  template <typename T>
  bool tapsT(const T*, std::vector<Tap<T>>&) const {
    return false;
  }
  template <typename T>
  void responseT(const T*, double, T&) const {}

  void distortion(const double* p, double* c) const final { self().distortionT(p, c); }
  void distortion(const Jet* p, Jet* c) const final { self().distortionT(p, c); }
  void psf(const double* p, const PsfContext<double>& c, PsfState<double>& s) const final { self().psfT(p, c, s); }
  void psf(const Jet* p, const PsfContext<Jet>& c, PsfState<Jet>& s) const final { self().psfT(p, c, s); }
  bool linear(const double* p, const double& e, double& v) const final { return self().linearT(p, e, v); }
  bool linear(const Jet* p, const Jet& e, Jet& v) const final { return self().linearT(p, e, v); }
  void gain(const double* p, const PixelContext& c, double& v) const final { self().gainT(p, c, v); }
  void gain(const Jet* p, const PixelContext& c, Jet& v) const final { self().gainT(p, c, v); }
  bool taps(const double* p, std::vector<Tap<double>>& o) const final { return self().tapsT(p, o); }
  bool taps(const Jet* p, std::vector<Tap<Jet>>& o) const final { return self().tapsT(p, o); }
  void response(const double* p, double fs, double& v) const final { self().responseT(p, fs, v); }
  void response(const Jet* p, double fs, Jet& v) const final { self().responseT(p, fs, v); }

  unsigned hooks() const final {
    // A hook the Derived class declares has Derived's member type, a default EffectBase's.
    using B = EffectBase;
    unsigned h = 0;
    if (!std::is_same_v<decltype(&Derived::template distortionT<double>),
                        decltype(&B::template distortionT<double>)>)
      h |= kDistortionHook;
    if (!std::is_same_v<decltype(&Derived::template psfT<double>), decltype(&B::template psfT<double>)>) h |= kPsfHook;
    if (!std::is_same_v<decltype(&Derived::template linearT<double>), decltype(&B::template linearT<double>)>)
      h |= kLinearHook;
    if (!std::is_same_v<decltype(&Derived::template gainT<double>), decltype(&B::template gainT<double>)>)
      h |= kGainHook;
    if (!std::is_same_v<decltype(&Derived::template responseT<double>), decltype(&B::template responseT<double>)>)
      h |= kResponseHook;
    return h;
  }

 private:
  const Derived& self() const { return static_cast<const Derived&>(*this); }
};

using EffectFactory = std::function<std::unique_ptr<Effect>()>;

// The registry of effects by name (built in and plugins alike).
class EffectRegistry {
 public:
  static EffectRegistry& instance();
  // Returns false (and keeps the first) if `name` is already registered.
  bool add(const std::string& name, EffectFactory factory);
  // A new instance of the effect, or NotFound naming the known effects.
  Expected<std::unique_ptr<Effect>> make(const std::string& name) const;
  std::vector<std::string> names() const;  // sorted

 private:
  std::map<std::string, EffectFactory> factories_;
};

// The names of the base model (effects.md), in order.
std::vector<std::string> baseEffectNames();

// An effect's parameter values in their JSON form (vocab::paramsToJson:
// {"k1": v, "coeffs": [...]}); and back (missing keys: InvalidArgument naming
// the effect and key; unknown keys too).
nlohmann::ordered_json paramsToJson(const Effect& effect, const std::vector<double>& values);
Expected<std::vector<double>> paramsFromJson(const Effect& effect, const nlohmann::json& j);

// Where a fit of the effect starts: each parameter's startValue().
std::vector<double> startValues(const Effect& effect);

}  // namespace blurmatch::estimation::model

#define BLURMATCH_REGISTER_EFFECT(Class)                                                     \
  const bool kEffectRegistered##Class = ::blurmatch::estimation::model::EffectRegistry::instance().add( \
      Class().name(), []() -> std::unique_ptr<::blurmatch::estimation::model::Effect> {        \
        return std::make_unique<Class>();                                                      \
      });

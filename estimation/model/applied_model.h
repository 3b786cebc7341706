// A camera model applied through its effects: the one object every verb that
// takes `--model FILE` uses (estimate, composite, run). It is built from the
// model's effects (each a name and its values in the vocabulary's parameter
// order: docs/camera-model.md) and the camera it is applied to, and it
// evaluates the effects' own hooks (estimation/model/effect.h), in double, for
// what a verb needs:
//
//   response hooks  -> outputOf (linear signal -> output DN, the hooks composed in order)
//                      and linearOf, its inverse (found numerically; a table over the DN range)
//   gain hooks      -> gainAt(u, v), their product (divided out, or multiplied back)
//   psf hooks       -> the extra Gaussian variance they add, and the scale they
//                      give r at a depth against the marker centre's (rScaleAt)
//   distortion hooks-> the coefficients they add to a calibration's
//   taps hooks      -> one mix of neighbouring pixels' linear signal (their taps
//                      summed per offset, as the forward model mixes them):
//                      mixTaps applies it, unmixTaps undoes it (a direct
//                      iterative solve in double); a mix that cannot be undone
//                      is refused (create)
//   linear hooks, psf hooks that change l or theta: not applied, and
//                      said so (notApplied()): each verb reports them
//
// No effect is named here: a built-in effect and a plugin's are applied alike.
// The formulas live once, in the effect files (estimation/model/effects/).
#pragma once

#include <array>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "config/status.h"

namespace blurmatch::estimation::model {

class Effect;

// One effect of the model: its registry name and values (vocabulary order).
struct ModelEffect {
  std::string name;
  std::vector<double> values;
};

// The camera the model is applied to.
struct ApplyContext {
  int width = 0, height = 0;
  double cx = 0, cy = 0;    // principal point, px (the gain hooks' PixelContext)
  double fullScale = 255;   // the output's full scale, DN (2^bits - 1)
};

class AppliedCameraModel {
 public:
  // InvalidArgument naming the effect (`source` first, e.g. the file): an
  // effect the registry does not know (a plugin not loaded: --plugin), a wrong
  // number of values or one not finite, a response that is not increasing over
  // [0, fullScale]; a context without a size or full scale. (A gain field's
  // range is the vocabulary's check, when the model file is read.)
  // A taps hook whose mix is not strictly diagonally dominant (the pixel's own
  // weight must exceed its neighbours' total, in magnitude: docs/camera-model.md,
  // "The neighbour mix") is refused too, naming the effect and its parameters;
  // so is the mix of all taps hooks together, and taps beyond kMaxTapReachPx.
  static Expected<std::shared_ptr<const AppliedCameraModel>> create(const std::vector<ModelEffect>& effects,
                                                                    const ApplyContext& context,
                                                                    const std::string& source);
  ~AppliedCameraModel();
  AppliedCameraModel(const AppliedCameraModel&) = delete;
  AppliedCameraModel& operator=(const AppliedCameraModel&) = delete;

  const ApplyContext& context() const { return context_; }
  double fullScale() const { return context_.fullScale; }

  // --- the pixel transfer
  bool hasResponse() const { return !responses_.empty(); }
  bool hasGain() const { return !gains_.empty(); }
  bool transfersPixels() const { return hasResponse() || hasGain() || mixesPixels(); }
  // The response hooks composed (linear signal -> output DN); the identity without.
  double outputOf(double linear) const;
  // Its inverse (output DN -> linear signal, DN), clamped to [0, fullScale]:
  // from the table at whole DN, else by bisection to 1e-12 of full scale.
  double linearOf(double output) const;
  // linearOf(v) for v = 0 .. fullScale (whole DN), built once.
  const std::vector<double>& linearTable() const { return linearTable_; }
  // The product of the gain hooks at pixel (u, v); 1 without.
  double gainAt(double u, double v) const;
  // gainAt at every pixel of the context's size, row by row (width x height),
  // computed once on first use (thread-safe): the field every frame is divided by.
  const std::vector<double>& gainField() const;

  // --- the neighbour mix (taps hooks): acts on the linear signal after the
  // gain and before the response (docs/effects.md's order of image formation)
  struct PixelTap {
    int du = 0, dv = 0;  // the signal at (u + du, v + dv) ...
    double weight = 0;   // ... times this goes into (u, v)
  };
  static constexpr int kMaxTapReachPx = 16;
  bool mixesPixels() const { return !taps_.empty(); }
  // The taps of every taps hook, summed per offset, the pixel's own first; empty without.
  const std::vector<PixelTap>& taps() const { return taps_; }
  // How far the mix reaches (the largest |du| or |dv|), px; 0 without.
  int tapReachPx() const { return tapReach_; }
  // What the mix does to a uniform signal: the sum of its weights (1 without).
  double tapSum() const { return tapSum_; }
  // The largest rate at which unmixTaps' error falls a sweep: the neighbours'
  // total weight over the pixel's own (< 1; 0 without a mix).
  double tapContraction() const { return tapContraction_; }
  // In place over a row-major image of doubles (row y at pixels + y * stride):
  // out(u, v) = sum of weight * in(u + du, v + dv), a neighbour beyond the
  // image being its nearest pixel inside (the scene continued, as hw_sim's
  // charge hooks take it).
  void mixTaps(double* pixels, int width, int height, size_t stride) const;
  // The inverse of mixTaps (same border rule), by symmetric Gauss-Seidel sweeps
  // until a sweep changes no pixel by more than 1e-10 of the largest value:
  // one or two sweeps for a one-sided mix, about log(1e-10) / log(tapContraction())
  // at most. Returns the sweeps it took.
  int unmixTaps(double* pixels, int width, int height, size_t stride) const;

  // --- the PSF
  // The Gaussian variance the psf hooks add (px^2), at the marker centre.
  double extraGaussVarPx2() const { return extraGaussVarPx2_; }
  // True when a psf hook scales r with the depth of the point seen (a focus
  // plane: defocus_gradient): r there is r_centre * rScaleAt(depth, centre).
  bool rVariesWithDepth() const { return rVaries_; }
  double rScaleAt(double depthM, double centreDepthM) const;
  // The names of the effects whose psf hooks scale r with depth.
  const std::vector<std::string>& depthEffects() const { return depthEffects_; }

  // --- the geometry
  bool distorts() const { return !distortions_.empty(); }
  // `base` (OpenCV's k1, k2, p1, p2, k3) plus what the distortion hooks add.
  std::array<double, 5> distortion(const std::array<double, 5>& base) const;

  // What the model holds that no verb applies, one line each ("photometry: its
  // linear hook (the levels of the edge) is fitted per frame, not applied").
  const std::vector<std::string>& notApplied() const { return notApplied_; }
  // What is applied, one line: "response_curve gamma 2.2, vignetting k1 -0.3 k2 0 cx 320 cy 240".
  std::string describe() const;

 private:
  AppliedCameraModel() = default;
  struct Held {
    std::unique_ptr<Effect> effect;
    std::vector<double> values;
  };
  ApplyContext context_;
  std::vector<Held> effects_;
  std::vector<const Held*> responses_, gains_, psfs_, distortions_;
  std::vector<double> linearTable_;
  std::vector<PixelTap> taps_;
  int tapReach_ = 0;
  double tapSum_ = 1, tapContraction_ = 0;
  mutable std::once_flag gainOnce_;
  mutable std::vector<double> gainField_;
  double extraGaussVarPx2_ = 0;
  bool rVaries_ = false;
  std::vector<std::string> depthEffects_, notApplied_;
  double linearByBisection(double output) const;
};

}  // namespace blurmatch::estimation::model

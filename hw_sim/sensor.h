// The sensor after the optics: the effects' gain fields (vignetting) and
// charge transfer (sensor_crosstalk), Poisson-Gaussian noise in electrons, the
// effects' response (response_curve) and quantisation, in the order of
// docs/effects.md. The effects' formulas are their own (hw_sim/effects/).
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include <opencv2/core/mat.hpp>

#include "hw_sim/effects.h"

namespace blurmatch::hwsim {

struct SensorModel {
  int bitDepth = 8;          // significant bits, 8..16; fs = 2^bitDepth - 1
  double fullWellE = 10000;  // photo-electrons clip here
  double readNoiseE = 5;     // Gaussian read noise, electrons rms
  double gainEPerDn = 0;     // electrons per DN; <= 0: fullWellE / fs
  double blackLevelDn = 0;   // offset added before the response curve
  bool noise = true;         // false: the mean signal, no shot or read noise

  double fullScale() const { return static_cast<double>((1 << bitDepth) - 1); }
  double gain() const { return gainEPerDn > 0 ? gainEPerDn : fullWellE / fullScale(); }
};

// The effects the sensor stage applies: their gain(), charge() and
// response() hooks (hw_sim/effects/sim_effect.h), in order.
struct SensorEffects {
  EffectSet effects;  // a frame's effects, optional parameters resolved (a centre: the principal point)
};

// Electrons per unit albedo: electrons = albedo * electronsPerAlbedo before vignetting.
//
// Returns the mean signal in electrons (CV_64FC1) for an optical albedo image:
// vignetting applied per pixel centre, then cross-talk.
// `charge` false leaves the charge transfer out (applyCharge, for a colour
// mosaic whose charge moves between pixels of different channels).
cv::Mat meanElectrons(const cv::Mat& albedo, double electronsPerAlbedo, const SensorEffects& effects,
                      bool charge = true);
// The effects' charge transfer (sensor_crosstalk) on an image of mean electrons, in place.
void applyCharge(cv::Mat& electrons, const SensorEffects& effects);

// What readOut met beyond the ordinary, pixels counted.
struct ReadOutNotes {
  int64_t nonFinite = 0;  // NaN or infinite mean electrons (an overflow upstream): read out saturated
  int64_t farBeyondFullWell = 0;  // mean so far above the full well that the pixel is saturated without a draw
};

// Means above this go through a normal approximation of the Poisson draw
// (std::poisson_distribution<long long> needs its mean well inside a long long).
inline constexpr double kPoissonExactMaxMean = 1e12;

// Reads the electrons out: Poisson shot noise (if model.noise), clip at the
// full well, Gaussian read noise, to DN (/ gain, + black level), the response
// curve, rounding and clamping to [0, fs]. CV_8UC1 for bitDepth 8, else
// CV_16UC1 holding the unscaled values. `seed` fixes the noise.
// Saturation never depends on a draw that cannot be made: a mean more than 40
// standard deviations above the full well is the full well (the chance of a
// draw below it is under 1e-300), a NaN or infinite mean is saturated too (and
// counted in `notes`, with a warning once per process), a mean beyond
// kPoissonExactMaxMean is drawn from the normal approximation.
// `dnGain` (CV_64FC1 of the same size), if given: each pixel's signal after the
// noise, before the black level and the response, is multiplied by its value
// (white_balance in a colour frame: the gain of the pixel's channel).
cv::Mat readOut(const cv::Mat& electrons, const SensorModel& model, const SensorEffects& effects, uint64_t seed,
                ReadOutNotes* notes = nullptr, const cv::Mat* dnGain = nullptr);

// Logs `message` as a warning (category Sim) the first time `key` is given in
// this process, never again: a cause named once per session, not per frame.
void warnOnce(const std::string& key, const std::string& message);

}  // namespace blurmatch::hwsim

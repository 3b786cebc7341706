#include "hw_sim/sensor.h"

#include <algorithm>
#include <cmath>
#include <mutex>
#include <random>
#include <set>

#include "config/log.h"

namespace blurmatch::hwsim {

cv::Mat meanElectrons(const cv::Mat& albedo, double electronsPerAlbedo, const SensorEffects& effects) {
  cv::Mat e(albedo.size(), CV_64FC1);
  const int w = albedo.cols, h = albedo.rows;
  const double halfDiag = 0.5 * std::hypot(static_cast<double>(w), static_cast<double>(h));
  for (int y = 0; y < h; ++y) {
    const double* a = albedo.ptr<double>(y);
    double* o = e.ptr<double>(y);
    for (int x = 0; x < w; ++x) {
      double g = 1.0;
      if (effects.vignetting) {
        const auto& v = *effects.vignetting;
        const double rho2 = (std::pow(x - v.cx, 2) + std::pow(y - v.cy, 2)) / (halfDiag * halfDiag);
        g = 1.0 + v.k1 * rho2 + v.k2 * rho2 * rho2;
      }
      const double v = a[x] * electronsPerAlbedo * g;
      o[x] = std::isnan(v) ? v : std::max(0.0, v);  // NaN (an overflow: 0 x inf) stays, and saturates at read-out
    }
  }
  if (effects.crosstalkFraction && *effects.crosstalkFraction > 0.0) {
    const double f = *effects.crosstalkFraction;
    for (int y = 0; y < h; ++y) {
      double* o = e.ptr<double>(y);
      // The charge a pixel keeps, plus what its left neighbour leaks; the last
      // column's leak leaves the sensor, the first column gets its own level's
      // leak from the (unseen) column beyond, as if the scene continued.
      double prevLeak = o[0] * f;
      for (int x = 0; x < w; ++x) {
        const double leak = o[x] * f;
        o[x] = o[x] - leak + prevLeak;
        prevLeak = leak;
      }
    }
  }
  return e;
}

void warnOnce(const std::string& key, const std::string& message) {
  static std::mutex mutex;
  static std::set<std::string> said;
  {
    std::lock_guard<std::mutex> lock(mutex);
    if (!said.insert(key).second) return;
  }
  BM_LOG(Sim, Warn) << message;
}

cv::Mat readOut(const cv::Mat& electrons, const SensorModel& model, const SensorEffects& effects, uint64_t seed,
                ReadOutNotes* notes) {
  ReadOutNotes seen;
  const double fs = model.fullScale(), gain = model.gain();
  const bool eight = model.bitDepth <= 8;
  cv::Mat out(electrons.size(), eight ? CV_8UC1 : CV_16UC1);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> read(0.0, 1.0);
  const double invGamma = effects.responseGamma ? 1.0 / *effects.responseGamma : 1.0;
  for (int y = 0; y < electrons.rows; ++y) {
    const double* e = electrons.ptr<double>(y);
    for (int x = 0; x < electrons.cols; ++x) {
      double n = e[x];
      const double fw = model.fullWellE;
      bool saturated = false;
      if (!std::isfinite(n)) {
        ++seen.nonFinite;
        n = fw, saturated = true;
      } else if (n > fw && (n - fw) > 40.0 * std::sqrt(n)) {
        ++seen.farBeyondFullWell;
        n = fw, saturated = true;
      }
      if (model.noise) {
        if (n > 0.0 && !saturated) {
          if (n <= kPoissonExactMaxMean) {
            std::poisson_distribution<long long> shot(n);
            n = static_cast<double>(shot(rng));
          } else {
            n = std::max(0.0, std::round(n + std::sqrt(n) * read(rng)));
          }
        }
        n = std::min(n, fw) + model.readNoiseE * read(rng);
      } else {
        n = std::min(n, fw);
      }
      double dn = n / gain + model.blackLevelDn;
      if (std::isnan(dn)) dn = fs;
      if (effects.responseGamma) dn = fs * std::pow(std::clamp(dn, 0.0, fs) / fs, invGamma);
      const double qv = std::clamp(std::round(dn), 0.0, fs);
      if (eight)
        out.ptr<uint8_t>(y)[x] = static_cast<uint8_t>(qv);
      else
        out.ptr<uint16_t>(y)[x] = static_cast<uint16_t>(qv);
    }
  }
  if (seen.nonFinite > 0)
    warnOnce("readout.nonfinite", "hw_sim: " + std::to_string(seen.nonFinite) +
                                      " pixels of a frame had a signal beyond a double (NaN or infinite electrons, "
                                      "an overflow of the exposure or illumination): read out saturated");
  if (notes) {
    notes->nonFinite += seen.nonFinite;
    notes->farBeyondFullWell += seen.farBeyondFullWell;
  }
  return out;
}

}  // namespace blurmatch::hwsim

#include "hw_sim/sensor.h"

#include <algorithm>
#include <cmath>
#include <mutex>
#include <random>
#include <set>

#include "config/log.h"

namespace blurmatch::hwsim {

namespace {

// The effects of `all` whose hook `has` says they act, in order.
template <typename Has>
std::vector<const ActiveEffect*> acting(const EffectSet& all, Has has) {
  std::vector<const ActiveEffect*> out;
  for (const auto& e : all.effects())
    if (has(e)) out.push_back(&e);
  return out;
}

}  // namespace

void applyCharge(cv::Mat& e, const SensorEffects& effects) {
  const EffectSet& all = effects.effects;
  const auto charges = acting(all, [](const ActiveEffect& a) { return a.effect->hasCharge(a.params); });
  if (e.cols > 0 && e.rows > 0)
    for (const ActiveEffect* f : charges) f->effect->charge(f->params, e.ptr<double>(0), e.cols, e.rows, e.step1());
}

cv::Mat meanElectrons(const cv::Mat& albedo, double electronsPerAlbedo, const SensorEffects& effects, bool charge) {
  const EffectSet& all = effects.effects;
  const auto gains = acting(all, [](const ActiveEffect& e) { return e.effect->hasGain(); });
  const auto charges = acting(all, [](const ActiveEffect& e) { return e.effect->hasCharge(e.params); });
  cv::Mat e(albedo.size(), CV_64FC1);
  const int w = albedo.cols, h = albedo.rows;
  const double halfDiag = 0.5 * std::hypot(static_cast<double>(w), static_cast<double>(h));
  for (int y = 0; y < h; ++y) {
    const double* a = albedo.ptr<double>(y);
    double* o = e.ptr<double>(y);
    for (int x = 0; x < w; ++x) {
      double g = 1.0;
      for (const ActiveEffect* f : gains) g *= f->effect->gain(f->params, x, y, halfDiag);
      const double v = a[x] * electronsPerAlbedo * g;
      o[x] = std::isnan(v) ? v : std::max(0.0, v);  // NaN (an overflow: 0 x inf) stays, and saturates at read-out
    }
  }
  if (charge && w > 0 && h > 0)
    for (const ActiveEffect* f : charges) f->effect->charge(f->params, e.ptr<double>(0), w, h, e.step1());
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
                ReadOutNotes* notes, const cv::Mat* dnGain) {
  ReadOutNotes seen;
  const double fs = model.fullScale(), gain = model.gain();
  const bool eight = model.bitDepth <= 8;
  cv::Mat out(electrons.size(), eight ? CV_8UC1 : CV_16UC1);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> read(0.0, 1.0);
  const EffectSet& all = effects.effects;
  const auto responses = acting(all, [](const ActiveEffect& e) { return e.effect->hasResponse(); });
  for (int y = 0; y < electrons.rows; ++y) {
    const double* e = electrons.ptr<double>(y);
    const double* g = dnGain ? dnGain->ptr<double>(y) : nullptr;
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
      double dn = (g ? n * g[x] : n) / gain + model.blackLevelDn;
      if (std::isnan(dn)) dn = fs;
      for (const ActiveEffect* f : responses) dn = f->effect->response(f->params, dn, fs);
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

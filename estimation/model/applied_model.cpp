#include "estimation/model/applied_model.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "config/config_text.h"
#include "estimation/model/effect.h"

namespace blurmatch::estimation::model {
namespace {

using config_detail::formatNumber;

// The psf hooks are probed at a state no real PSF is special to.
constexpr double kProbeR = 1.5, kProbeL = 1.25, kProbeTheta = 0.4;

PsfState<double> probeState() {
  PsfState<double> s;
  s.rPx = kProbeR, s.lPx = kProbeL, s.thetaRad = kProbeTheta;
  return s;
}

bool same(double a, double b) { return std::abs(a - b) <= 1e-12 * std::max(1.0, std::abs(a) + std::abs(b)); }

// A neighbour mix: the taps summed per offset, the pixel's own first.
struct Mix {
  std::vector<AppliedCameraModel::PixelTap> taps;
  double own = 0, others = 0, sum = 0;
  int reach = 0;
  bool finite = true;
};

void addTaps(const std::vector<Tap<double>>& taps, Mix& mix) {
  if (mix.taps.empty()) mix.taps.push_back({0, 0, 0.0});
  for (const auto& t : taps) {
    auto it = std::find_if(mix.taps.begin(), mix.taps.end(),
                           [&](const AppliedCameraModel::PixelTap& m) { return m.du == t.du && m.dv == t.dv; });
    if (it == mix.taps.end()) it = mix.taps.insert(mix.taps.end(), AppliedCameraModel::PixelTap{t.du, t.dv, 0.0});
    it->weight += t.weight;
    mix.reach = std::max({mix.reach, std::abs(t.du), std::abs(t.dv)});
    mix.finite = mix.finite && std::isfinite(t.weight);
  }
  mix.own = mix.taps[0].weight;
  mix.others = 0, mix.sum = 0;
  for (size_t i = 0; i < mix.taps.size(); ++i) {
    mix.sum += mix.taps[i].weight;
    if (i) mix.others += std::abs(mix.taps[i].weight);
  }
}

// Why a mix cannot be undone (empty: it can). Strict diagonal dominance, the
// pixel's own weight positive: the mix is then invertible on any image (with
// the border rule of mixTaps), and each Gauss-Seidel sweep of unmixTaps
// shrinks the error by others / own at least.
std::string whyNotInvertible(const Mix& mix) {
  if (!mix.finite) return "a weight is not a finite number";
  if (mix.reach > AppliedCameraModel::kMaxTapReachPx)
    return "a tap reaches " + std::to_string(mix.reach) + " px, beyond the " +
           std::to_string(AppliedCameraModel::kMaxTapReachPx) + " px the verbs undo";
  if (!(mix.own > mix.others))
    return "the pixel's own weight " + formatNumber(mix.own) + " does not exceed its neighbours' total " +
           formatNumber(mix.others) +
           " (a mix is undone only when it is strictly diagonally dominant: docs/camera-model.md, \"The neighbour mix\")";
  return "";
}

// "effects.NAME.PARAM V" for a one-parameter effect, else "effects.NAME (P1 V1, P2 V2)".
std::string effectWithValues(const Effect& fx, const std::vector<double>& values) {
  const auto& params = fx.params();
  if (params.size() == 1 && values.size() == 1)
    return "effects." + fx.name() + "." + params[0].name + " " + formatNumber(values[0]);
  std::string s = "effects." + fx.name() + " (";
  for (size_t i = 0; i < values.size() && i < params.size(); ++i)
    s += (i ? ", " : "") + params[i].name + " " + formatNumber(values[i]);
  return s + ")";
}

}  // namespace

AppliedCameraModel::~AppliedCameraModel() = default;

Expected<std::shared_ptr<const AppliedCameraModel>> AppliedCameraModel::create(const std::vector<ModelEffect>& effects,
                                                                               const ApplyContext& context,
                                                                               const std::string& source) {
  const std::string at = source.empty() ? "" : source + ": ";
  if (context.width <= 0 || context.height <= 0 || !(context.fullScale >= 1) || !std::isfinite(context.fullScale))
    return invalidArgument(at + "the camera model is applied to a camera without a size or full scale");
  std::shared_ptr<AppliedCameraModel> m(new AppliedCameraModel());
  m->context_ = context;
  m->effects_.reserve(effects.size());
  for (const auto& e : effects) {
    auto made = EffectRegistry::instance().make(e.name);
    if (!made)
      return invalidArgument(at + "effects." + e.name + ": " + made.status().message() +
                             " (a plugin's effect needs its --plugin FILE)");
    if ((*made)->params().size() != e.values.size())
      return invalidArgument(at + "effects." + e.name + ": " + std::to_string(e.values.size()) + " values, the effect has " +
                             std::to_string((*made)->params().size()) + " parameters");
    for (size_t i = 0; i < e.values.size(); ++i)
      if (!std::isfinite(e.values[i]))
        return invalidArgument(at + "effects." + e.name + "." + (*made)->params()[i].name + ": not a finite number");
    m->effects_.push_back({std::move(*made), e.values});
  }
  Mix mix;  // the taps of every effect, summed as the forward model mixes them
  std::string mixNames;
  for (const Held& h : m->effects_) {
    const Effect& fx = *h.effect;
    const double* p = h.values.data();
    const unsigned hooks = fx.hooks();
    if (hooks & Effect::kResponseHook) m->responses_.push_back(&h);
    if (hooks & Effect::kGainHook) m->gains_.push_back(&h);
    if (hooks & Effect::kDistortionHook) m->distortions_.push_back(&h);
    if (hooks & Effect::kLinearHook)
      m->notApplied_.push_back(fx.name() + ": its linear hook (the levels of the edge) is fitted per frame, not applied");
    std::vector<Tap<double>> taps;
    if (fx.taps(p, taps) && !taps.empty()) {
      // Each effect's own mix must be invertible, and so must all of them summed.
      Mix own;
      addTaps(taps, own);
      if (const std::string why = whyNotInvertible(own); !why.empty())
        return invalidArgument(at + effectWithValues(fx, h.values) + ": its taps cannot be undone: " + why);
      addTaps(taps, mix);
      mixNames += (mixNames.empty() ? "" : " + ") + effectWithValues(fx, h.values);
    }
    if (hooks & Effect::kPsfHook) {
      // What the hook does to a PSF: add Gaussian variance (applied), scale r
      // with the depth (applied where the verb knows the depth), or anything
      // else (changes l, theta, the pixel box, r at the centre: not applied).
      PsfContext<double> c;
      PsfState<double> s = probeState();
      fx.psf(p, c, s);
      bool other = !same(s.rPx, kProbeR) || !same(s.lPx, kProbeL) || !same(s.thetaRad, kProbeTheta) || s.pixelAperture;
      const double var = s.gaussVarPx2;
      PsfState<double> s2 = probeState();
      s2.rPx = 2 * kProbeR;
      fx.psf(p, c, s2);
      other = other || !same(s2.gaussVarPx2, var);
      bool varies = false;
      for (double zc : {0.3, 1.0, 3.0})
        for (double f : {0.9, 1.1}) {
          PsfContext<double> cz;
          cz.centreDepthM = zc, cz.depthM = zc * f;
          PsfState<double> sz = probeState();
          fx.psf(p, cz, sz);
          if (!same(sz.rPx, kProbeR)) varies = true;
          if (!same(sz.lPx, kProbeL) || !same(sz.thetaRad, kProbeTheta) || !same(sz.gaussVarPx2, var)) other = true;
        }
      if (other) {
        m->notApplied_.push_back(fx.name() +
                                 ": its psf hook changes the motion, the pixel box or r at the marker centre: not applied");
        continue;
      }
      m->extraGaussVarPx2_ += std::max(0.0, var);
      if (varies) m->depthEffects_.push_back(fx.name()), m->psfs_.push_back(&h);
    }
  }
  m->rVaries_ = !m->psfs_.empty();
  if (!mix.taps.empty()) {
    if (const std::string why = whyNotInvertible(mix); !why.empty())
      return invalidArgument(at + "the taps of " + mixNames + " together cannot be undone: " + why);
    for (const auto& t : mix.taps)
      if (t.weight != 0 || (t.du == 0 && t.dv == 0)) m->taps_.push_back(t);
    if (m->taps_.size() == 1 && m->taps_[0].weight == 1.0) {
      m->taps_.clear();  // the identity (the effects at their neutral values): nothing to mix
    } else {
      m->tapReach_ = mix.reach;
      m->tapSum_ = mix.sum;
      m->tapContraction_ = mix.others / mix.own;
    }
  }
  const double fs = context.fullScale;
  if (m->hasResponse()) {
    // Increasing over the range, or it has no inverse.
    constexpr int kSamples = 4096;
    double prev = m->outputOf(0.0);
    const double first = prev;
    for (int k = 1; k <= kSamples; ++k) {
      const double y = m->outputOf(fs * k / kSamples);
      if (!std::isfinite(y) || y < prev - 1e-9 * fs)
        return invalidArgument(at + "the response of the camera model (" + m->describe() +
                               ") is not increasing over 0 .. " + formatNumber(fs) + " DN: it cannot be linearised");
      prev = y;
    }
    if (!(prev > first))
      return invalidArgument(at + "the response of the camera model (" + m->describe() + ") is flat: it cannot be linearised");
  }
  const size_t entries = static_cast<size_t>(std::floor(fs)) + 1;
  m->linearTable_.resize(entries);
  for (size_t v = 0; v < entries; ++v)
    m->linearTable_[v] = m->hasResponse() ? m->linearByBisection(static_cast<double>(v)) : std::min(fs, double(v));
  return std::shared_ptr<const AppliedCameraModel>(std::move(m));
}

double AppliedCameraModel::outputOf(double linear) const {
  double value = linear;
  for (const Held* h : responses_) h->effect->response(h->values.data(), context_.fullScale, value);
  return value;
}

double AppliedCameraModel::linearByBisection(double output) const {
  const double fs = context_.fullScale;
  if (!(output > outputOf(0.0))) return 0.0;
  if (!(output < outputOf(fs))) return fs;
  double lo = 0, hi = fs;
  for (int k = 0; k < 80 && hi - lo > 1e-13 * fs; ++k) {
    const double mid = 0.5 * (lo + hi);
    (outputOf(mid) < output ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

double AppliedCameraModel::linearOf(double output) const {
  if (!hasResponse()) return std::clamp(output, 0.0, context_.fullScale);
  if (output >= 0 && output == std::floor(output) && output < static_cast<double>(linearTable_.size()))
    return linearTable_[static_cast<size_t>(output)];
  return linearByBisection(output);
}

double AppliedCameraModel::gainAt(double u, double v) const {
  PixelContext c;
  c.u = u, c.v = v, c.width = context_.width, c.height = context_.height;
  c.cx = context_.cx, c.cy = context_.cy, c.fullScale = context_.fullScale;
  double value = 1.0;
  for (const Held* h : gains_) h->effect->gain(h->values.data(), c, value);
  return value;
}

const std::vector<double>& AppliedCameraModel::gainField() const {
  std::call_once(gainOnce_, [this] {
    const int w = context_.width, h = context_.height;
    gainField_.resize(static_cast<size_t>(w) * static_cast<size_t>(h));
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) gainField_[static_cast<size_t>(y) * w + x] = gainAt(x, y);
  });
  return gainField_;
}

double AppliedCameraModel::rScaleAt(double depthM, double centreDepthM) const {
  PsfContext<double> c;
  c.depthM = depthM, c.centreDepthM = centreDepthM;
  PsfState<double> s;
  s.rPx = 1.0;
  for (const Held* h : psfs_) h->effect->psf(h->values.data(), c, s);
  return std::isfinite(s.rPx) && s.rPx >= 0 ? s.rPx : 1.0;
}

std::array<double, 5> AppliedCameraModel::distortion(const std::array<double, 5>& base) const {
  std::array<double, 5> out = base;
  for (const Held* h : distortions_) h->effect->distortion(h->values.data(), out.data());
  return out;
}

namespace {

// For each tap, the clamped column of every x and row of every y (the border
// rule: a neighbour beyond the image is its nearest pixel inside).
struct TapIndex {
  std::vector<std::vector<int>> cols, rows;
  TapIndex(const std::vector<AppliedCameraModel::PixelTap>& taps, int width, int height) {
    for (const auto& t : taps) {
      std::vector<int> c(static_cast<size_t>(width)), r(static_cast<size_t>(height));
      for (int x = 0; x < width; ++x) c[static_cast<size_t>(x)] = std::clamp(x + t.du, 0, width - 1);
      for (int y = 0; y < height; ++y) r[static_cast<size_t>(y)] = std::clamp(y + t.dv, 0, height - 1);
      cols.push_back(std::move(c)), rows.push_back(std::move(r));
    }
  }
};

}  // namespace

void AppliedCameraModel::mixTaps(double* pixels, int width, int height, size_t stride) const {
  if (taps_.empty() || width <= 0 || height <= 0) return;
  const size_t w = static_cast<size_t>(width);
  std::vector<double> in(w * static_cast<size_t>(height));
  for (int y = 0; y < height; ++y) std::copy_n(pixels + static_cast<size_t>(y) * stride, w, in.begin() + y * w);
  const TapIndex index(taps_, width, height);
  for (int y = 0; y < height; ++y) {
    double* out = pixels + static_cast<size_t>(y) * stride;
    for (int x = 0; x < width; ++x) {
      double v = 0;
      for (size_t t = 0; t < taps_.size(); ++t)
        v += taps_[t].weight * in[static_cast<size_t>(index.rows[t][static_cast<size_t>(y)]) * w +
                                  static_cast<size_t>(index.cols[t][static_cast<size_t>(x)])];
      out[x] = v;
    }
  }
}

int AppliedCameraModel::unmixTaps(double* pixels, int width, int height, size_t stride) const {
  if (taps_.empty() || width <= 0 || height <= 0) return 0;
  const size_t w = static_cast<size_t>(width), n = w * static_cast<size_t>(height);
  // The mixed signal, kept; the unmixed one is solved for in place, from the
  // mixed one over the mix's sum (exact on a uniform signal).
  std::vector<double> mixed(n);
  double largest = 0;
  for (int y = 0; y < height; ++y) {
    double* row = pixels + static_cast<size_t>(y) * stride;
    for (int x = 0; x < width; ++x) {
      mixed[static_cast<size_t>(y) * w + static_cast<size_t>(x)] = row[x];
      if (std::isfinite(row[x])) largest = std::max(largest, std::abs(row[x]));
      row[x] /= tapSum_;
    }
  }
  const TapIndex index(taps_, width, height);
  const double own = taps_[0].weight;
  const double tolerance = 1e-10 * std::max(largest, 1e-300);
  // Each sweep shrinks the error by tapContraction() at least: enough sweeps
  // for 1e-12 of it whatever the mix, fewer when a sweep changes nothing.
  const int most = tapContraction_ > 0
                       ? static_cast<int>(std::min(1e5, std::ceil(std::log(1e-12) / std::log(tapContraction_)) + 2))
                       : 1;
  auto update = [&](int x, int y, double& change) {
    double v = mixed[static_cast<size_t>(y) * w + static_cast<size_t>(x)];
    for (size_t t = 1; t < taps_.size(); ++t)
      v -= taps_[t].weight * pixels[static_cast<size_t>(index.rows[t][static_cast<size_t>(y)]) * stride +
                                    static_cast<size_t>(index.cols[t][static_cast<size_t>(x)])];
    v /= own;
    double& p = pixels[static_cast<size_t>(y) * stride + static_cast<size_t>(x)];
    change = std::max(change, std::abs(v - p));
    p = v;
  };
  int sweep = 0;
  while (sweep < most) {
    double change = 0;
    // Forward then backward: a mix from one side is undone in one sweep.
    if (sweep++ % 2 == 0) {
      for (int y = 0; y < height; ++y)
        for (int x = 0; x < width; ++x) update(x, y, change);
    } else {
      for (int y = height - 1; y >= 0; --y)
        for (int x = width - 1; x >= 0; --x) update(x, y, change);
    }
    if (!(change > tolerance)) break;
  }
  return sweep;
}

std::string AppliedCameraModel::describe() const {
  std::ostringstream o;
  for (const Held& h : effects_) {
    o << (o.tellp() > 0 ? ", " : "") << h.effect->name();
    const auto& params = h.effect->params();
    for (size_t i = 0; i < h.values.size(); ++i) o << " " << params[i].name << " " << formatNumber(h.values[i]);
  }
  return o.str();
}

}  // namespace blurmatch::estimation::model

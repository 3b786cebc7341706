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
    if (fx.taps(p, taps) && !taps.empty())
      m->notApplied_.push_back(fx.name() + ": its taps (a mix of neighbouring pixels' signal) are not applied");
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

#include "estimation/model/forward_model.h"

#include <algorithm>
#include <set>

#include <ceres/rotation.h>

namespace blurmatch::estimation::model {

Expected<ForwardModel> ForwardModel::create(const std::vector<std::string>& extra) {
  ForwardModel m;
  std::vector<std::string> all = baseEffectNames();
  std::set<std::string> seen(all.begin(), all.end());
  for (const auto& name : extra) {
    if (!seen.insert(name).second) return invalidArgument("effect \"" + name + "\" is listed twice");
    all.push_back(name);
  }
  if (all.size() > 32) return invalidArgument("at most 32 effects in one model");
  for (const auto& name : all) {
    BM_ASSIGN_OR_RETURN(auto effect, EffectRegistry::instance().make(name));
    const int n = static_cast<int>(effect->params().size());
    if (effect->scope() == Scope::kFrame && n > 0) {
      m.frameOffset_.push_back(m.frameCount_);
      m.sessionBlock_.push_back(-1);
      m.frameCount_ += n;
    } else if (n > 0) {
      m.frameOffset_.push_back(-1);
      m.sessionBlock_.push_back(m.sessionBlocks_++);
      m.sessionSize_.push_back(n);
    } else {
      m.frameOffset_.push_back(-1);
      m.sessionBlock_.push_back(-1);
    }
    const unsigned hooks = effect->hooks();
    const int index = static_cast<int>(m.effects_.size());
    if (hooks & Effect::kPsfHook) m.psfHooks_.push_back(index);
    if (hooks & Effect::kLinearHook) m.linearHooks_.push_back(index);
    if (hooks & Effect::kGainHook) m.gainHooks_.push_back(index);
    if (hooks & Effect::kResponseHook) m.responseHooks_.push_back(index);
    m.effects_.push_back(std::shared_ptr<const Effect>(std::move(effect)));
  }
  return m;
}

std::vector<std::string> ForwardModel::names() const {
  std::vector<std::string> out;
  for (const auto& e : effects_) out.push_back(e->name());
  return out;
}

bool ForwardModel::linearize(const ModelCamera& cam, const FrameContext& fc, const double* frame,
                             const double* const* session, Linearization& out) const {
  int lanes = kGeometryLanes + frameCount_ - kPoseParams;
  for (int n : sessionSize_) lanes += n;
  if (lanes > kJetStride) return false;
  // Local lanes: the geometry, the frame block after the pose, the session blocks.
  out.frame.resize(frameCount_);
  for (int k = 0; k < frameCount_; ++k)
    out.frame[k] = k < kPoseParams ? Jet(frame[k]) : Jet(frame[k], kGeometryLanes + k - kPoseParams);
  int lane = kGeometryLanes + frameCount_ - kPoseParams;
  out.session.resize(sessionBlocks_);
  out.sessionLane.resize(sessionBlocks_);
  for (int b = 0; b < sessionBlocks_; ++b) {
    out.sessionLane[b] = lane;
    out.session[b].resize(sessionSize_[b]);
    for (int j = 0; j < sessionSize_[b]; ++j) out.session[b][j] = Jet(session[b][j], lane++);
    out.sessionPtr[b] = out.session[b].data();
  }
  out.state = prepare<Jet>(cam, fc, out.frame.data(), out.sessionPtr.data());
  if (out.state.mixed) return false;
  out.frameValue.assign(frame, frame + frameCount_);
  out.sessionValue.resize(sessionBlocks_);
  for (int b = 0; b < sessionBlocks_; ++b) {
    out.sessionValue[b].assign(session[b], session[b] + sessionSize_[b]);
    out.sessionValuePtr[b] = out.sessionValue[b].data();
  }
  out.valueState = prepare<double>(cam, fc, out.frameValue.data(), out.sessionValuePtr.data());
  out.fittedDistortion = out.state.fittedDistortion;
  if (out.fittedDistortion) {
    LensJet pose[kPoseParams], R[9];
    for (int k = 0; k < kPoseParams; ++k) pose[k] = LensJet(frame[k], k);
    ceres::AngleAxisToRotationMatrix(pose, ceres::RowMajorAdapter3x3(R));
    out.state.planeOk = planeMap(cam, R, pose + 3, out.lensH);
    for (int i = 0; i < 5; ++i) out.lensDist[i] = LensJet(out.state.dist[i].a, kPoseParams + i);
  } else {
    PoseJet pose[kPoseParams], R[9];
    for (int k = 0; k < kPoseParams; ++k) pose[k] = PoseJet(frame[k], k);
    ceres::AngleAxisToRotationMatrix(pose, ceres::RowMajorAdapter3x3(R));
    out.state.planeOk = planeMap(cam, R, pose + 3, out.H);
  }
  return true;
}

double ForwardModel::predictWithDerivatives(const ModelCamera& cam, const Linearization& lin, const ModelPixel& px,
                                            double* dFrame, double* const* dSession) const {
  return lin.fittedDistortion ? predictWithDerivativesIn(cam, lin, lin.lensH, lin.lensDist, px, dFrame, dSession)
                              : predictWithDerivativesIn<PoseJet>(cam, lin, lin.H, nullptr, px, dFrame, dSession);
}

template <typename G>
double ForwardModel::predictWithDerivativesIn(const ModelCamera& cam, const Linearization& lin, const G* H,
                                              const G* dist, const ModelPixel& px, double* dFrame,
                                              double* const* dSession) const {
  const FrameState<Jet>& st = lin.state;
  Jet value(0.0);
  PixelRay<G> ray;
  Geometry<G> g6;
  bool plateau = px.kind == PixelKind::kInk || px.kind == PixelKind::kPaper;
  PixelKind kind = px.kind;
  bool bright = false;
  if (!plateau && st.planeOk && beyondPsf(cam, lin.valueState, px, bright))
    plateau = true, kind = bright ? PixelKind::kPaper : PixelKind::kInk;
  bool seen = plateau;
  if (!plateau && st.planeOk) {
    if (dist) {
      G x, y, D[4];
      undistortPixel(cam, dist, true, px.u, px.v, x, y, D);
      seen = rayThrough(H, x, y, D, ray);
    } else {
      double x, y, D[4];
      undistortPixel(cam, cam.distortion.data(), st.calibratedDistortion, px.u, px.v, x, y, D);
      seen = rayThrough(H, x, y, D, ray);
    }
    if (seen) edgeDistance(ray, px.kind, g6.s, g6.phi, g6.kappaPx);
  }
  if (seen) {
    value = plateau ? linearFrom(cam, st, px.u, px.v, kind, Geometry<Jet>())
                    : linearFrom(cam, st, px.u, px.v, px.kind,
                                 Geometry<Jet>{Jet(g6.s.a, 0), Jet(g6.phi.a, 1), Jet(g6.kappaPx.a, 2),
                                               Jet(ray.depth.a, 3), Jet(lin.frame[5].a, 4)});
  }
  value = respondMean(cam, st, value, px.sigma);
  // The chain rule: the pose (and a fitted distortion) through the geometry, the rest lane by lane.
  const auto& v = value.v;
  for (int k = kPoseParams; k < frameCount_; ++k) dFrame[k] = v[kGeometryLanes + k - kPoseParams];
  for (int b = 0; b < sessionBlocks_; ++b)
    if (dSession[b])
      for (int j = 0; j < sessionSize_[b]; ++j) dSession[b][j] = v[lin.sessionLane[b] + j];
  for (int k = 0; k < kPoseParams; ++k) dFrame[k] = 0.0;
  if (seen && !plateau) {
    auto through = [&](int k) {
      return v[0] * g6.s.v[k] + v[1] * g6.phi.v[k] + v[2] * g6.kappaPx.v[k] + v[3] * ray.depth.v[k];
    };
    for (int k = 0; k < kPoseParams; ++k) dFrame[k] = through(k);
    dFrame[5] += v[4];
    if (dist) {
      // Each coefficient's derivative, then onto the session parameters it comes from.
      for (int i = 0; i < 5; ++i) {
        const double dc = through(kPoseParams + i);
        if (dc == 0.0) continue;
        const auto& dd = st.dist[i].v;
        for (int b = 0; b < sessionBlocks_; ++b)
          if (dSession[b])
            for (int j = 0; j < sessionSize_[b]; ++j) dSession[b][j] += dc * dd[lin.sessionLane[b] + j];
      }
    }
  }
  return value.a;
}

bool ForwardModel::beyondPsf(const ModelCamera& cam, const FrameState<double>& st, const ModelPixel& px,
                             bool& bright) const {
  PixelRay<double> ray;
  if (!rayAt(cam, st, px.u, px.v, ray)) return false;
  double s, gx, gy, kappaPx;
  edgeGradient(ray, px.kind, s, gx, gy, kappaPx);
  // The PSF and the ESF's arguments exactly as linearFrom and detail::esf take them.
  const PsfState<double> psf = psfAt(st, ray.depth, st.frame[5]);
  const Reach bound = reachBound(psf, px.kind, s, kappaPx, bright);
  if (bound != Reach::kUndecided) return bound == Reach::kBeyond;
  const double phi = std::atan2(gy, gx);
  if (px.kind == PixelKind::kDisk) {
    s -= kappaPx * tangentVariance(psf, std::sin(phi - psf.thetaRad)) * 0.5;
  }
  double support = std::max(psf.rPx, 0.0) + psf.lPx * std::abs(std::cos(phi - psf.thetaRad));
  if (psf.pixelAperture) support += 0.5 * (std::abs(std::cos(phi)) + std::abs(std::sin(phi)));
  if (psf.gaussVarPx2 > 1e-8) support += kGaussianReachSigmas * std::sqrt(psf.gaussVarPx2);
  if (!(std::abs(s) > support + kBeyondMarginPx)) return false;
  bright = s > 0;
  return true;
}

ForwardModel::Reach ForwardModel::reachBound(const PsfState<double>& psf, PixelKind kind, double s, double kappaPx,
                                             bool& bright) {
  // Over every angle: |cos(phi - theta)| and sin^2 in [0, 1], |cos phi| + |sin phi| in [1, sqrt 2].
  // The slack covers the exact test's roundoff (the sums in another order).
  constexpr double kSlack = 1e-9;
  // l |cos(phi - theta)| lies between 0 and l (l < 0 only from a negative exposure offset).
  const double r = std::max(psf.rPx, 0.0);
  double reachLo = r + std::min(psf.lPx, 0.0), reachHi = r + std::max(psf.lPx, 0.0);
  if (psf.pixelAperture) reachLo += 0.5, reachHi += 0.5 * std::sqrt(2.0);
  if (psf.gaussVarPx2 > 1e-8) {
    const double g = kGaussianReachSigmas * std::sqrt(psf.gaussVarPx2);
    reachLo += g, reachHi += g;
  }
  double sLo = s, sHi = s;  // the shifted s over every angle
  if (kind == PixelKind::kDisk) {
    const double varLo = tangentVariance(psf, 0.0), varHi = tangentVariance(psf, 1.0);
    const double a = s - kappaPx * varLo * 0.5, b = s - kappaPx * varHi * 0.5;
    sLo = std::min(a, b), sHi = std::max(a, b);
  }
  const double beyond = reachHi + kBeyondMarginPx + kSlack * (1.0 + reachHi);
  if (sLo > beyond || sHi < -beyond) {
    bright = sLo > beyond;
    return Reach::kBeyond;
  }
  const double within = reachLo + kBeyondMarginPx - kSlack * (1.0 + reachLo);
  if (std::max(std::abs(sLo), std::abs(sHi)) <= within) return Reach::kWithin;
  return Reach::kUndecided;
}

int ForwardModel::effectIndex(const std::string& name) const {
  for (size_t i = 0; i < effects_.size(); ++i)
    if (effects_[i]->name() == name) return static_cast<int>(i);
  return -1;
}

}  // namespace blurmatch::estimation::model

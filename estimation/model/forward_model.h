// The forward model: the marker's pixels predicted from the pose, the PSF and
// the photometry, built from the named effects of a model (effect.h).
//
// How a pixel is predicted (templated: double for residuals, Jets for the fit):
//   1. the pixel centre is undistorted (the intrinsics' distortion plus every
//      `distortion` hook) and cast onto the marker plane through the pose;
//   2. the pixel was assigned one edge of the marker when it was selected (one of
//      the body's four sides or the circular edge) or a plateau (ink, paper);
//      its signed distance s to that edge, in pixels, is the marker-plane
//      distance over the gradient's length through the local Jacobian (finite
//      differences of step 0.5 px, exact for the homography to 1e-4), the
//      normal's image angle phi comes from the same gradient;
//   3. the local PSF (the `psf` hooks: r, l, theta, pixel box, Gaussian) gives
//      the closed-form ESF of edge_model.h along the normal: disk * segment *
//      pixel box exactly for a straight edge; a Gaussian by 10-point
//      Gauss-Hermite quadrature over s; a curved edge (the circle, curvature
//      kappa in the image) by shifting s by -kappa * sigma_t^2 / 2, sigma_t^2
//      being the PSF's variance along the edge (first order in kappa; at r = 4 px
//      on a 30 px circle this leaves < 0.03 px);
//   4. the `linear` hook (photometry) maps E to DN, `gain` hooks multiply,
//      `taps` mix neighbouring pixels' linear signals, `response` maps to output.
// Corners (two edges within reach of the blur), the ID dots (radius ~ the blur)
// and the quiet zone's border are left out of the pixel set, not modelled.
#pragma once

#include <array>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include <ceres/rotation.h>
#include <opencv2/core.hpp>

#include "config/status.h"
#include "estimation/edge_model.h"
#include "estimation/model/effect.h"
#include "marker/marker_spec.h"

namespace blurmatch::estimation::model {

struct ModelCamera {
  int width = 0, height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  std::array<double, 5> distortion{};
  double fullScale = 255;
  double markerSizeM = 0.1;
  int markerId = 0;
};

// What each pixel shows: one of the body's sides (0: top y = +0.5, 1: right,
// 2: bottom, 3: left, in marker coordinates), the circular edge, or a plateau.
enum class PixelKind : int8_t { kSide0 = 0, kSide1 = 1, kSide2 = 2, kSide3 = 3, kDisk = 4, kInk = -1, kPaper = -2 };

struct ModelPixel {
  int u = 0, v = 0;
  PixelKind kind = PixelKind::kInk;
  double value = 0;  // observed DN
  double sigma = 1;  // noise, DN (from the noise model, held fixed)
};

// Per-frame inputs that are not fitted.
struct FrameContext {
  double exposureUs = 0;
  bool motionFromExposure = false;
  double speedPxPerUs = 0, velocityRad = 0;
};

// The pose block: rvec (3), tvec (3), metres, marker -> camera.
inline constexpr int kPoseParams = 6;

class ForwardModel {
 public:
  // The base model plus `extra` effects (registry names, in order). NotFound for
  // an unknown name, InvalidArgument for a duplicate.
  static Expected<ForwardModel> create(const std::vector<std::string>& extra);

  const std::vector<std::shared_ptr<const Effect>>& effects() const { return effects_; }
  std::vector<std::string> names() const;
  // Layout of the frame block: pose, then the frame-scope effects' parameters in model order.
  int frameParamCount() const { return frameCount_; }
  // Offset of effect i's parameters in the frame block (frame scope) or -1.
  int frameOffset(size_t i) const { return frameOffset_[i]; }
  // Index of effect i's session block (session scope with parameters) or -1.
  int sessionBlock(size_t i) const { return sessionBlock_[i]; }
  int sessionBlockCount() const { return sessionBlocks_; }
  int effectIndex(const std::string& name) const;  // -1 if not in the model

  // The prediction (output DN) of `px`. `frame` is the frame block; `session[b]`
  // the session blocks. Returns NaN-free values for any pose that sees the
  // marker plane; a ray that misses it predicts 0.
  template <typename T>
  T predict(const ModelCamera& cam, const FrameContext& fc, const T* frame, const T* const* session,
            const ModelPixel& px) const;

  // The same in two steps: what does not depend on the pixel (rotation,
  // distortion, parameter pointers, neighbour taps) once per frame, then each pixel.
  template <typename T>
  struct FrameState {
    const T* frame = nullptr;
    FrameContext context;
    T R[9];  // row-major, camera <- marker
    T dist[5];
    bool undistort = false;
    std::array<const T*, 32> ep{};
    std::vector<Tap<T>> taps;
    bool mixed = false;
  };
  template <typename T>
  FrameState<T> prepare(const ModelCamera& cam, const FrameContext& fc, const T* frame, const T* const* session) const;
  template <typename T>
  T predict(const ModelCamera& cam, const FrameState<T>& state, const ModelPixel& px) const;

  // The marker point seen at pixel (u, v) (marker units) and its depth (m);
  // false if the ray misses the plane. `undistort` false skips the undistortion
  // (all coefficients zero, none fitted).
  template <typename T>
  static bool markerPoint(const ModelCamera& cam, const T* dist, const T* pose, double u, double v, T& mx, T& my,
                          T& depth, bool undistort = true);

 private:
  template <typename T>
  T linearAt(const ModelCamera& cam, const FrameState<T>& st, int u, int v, PixelKind kind) const;
  // markerPoint with the rotation already computed.
  template <typename T>
  static bool castRay(const ModelCamera& cam, const T* dist, bool undistort, const T* R, const T* t, double u,
                      double v, T& mx, T& my, T& depth);
  std::vector<std::shared_ptr<const Effect>> effects_;
  std::vector<int> frameOffset_, sessionBlock_;
  int frameCount_ = kPoseParams;
  int sessionBlocks_ = 0;
};

// ---------------------------------------------------------------------------
// Implementation (templates).

template <typename T>
bool ForwardModel::castRay(const ModelCamera& cam, const T* dist, bool undistort, const T* R, const T* t, double u,
                           double v, T& mx, T& my, T& depth) {
  const double xd = (u - cam.cx) / cam.fx, yd = (v - cam.cy) / cam.fy;
  T x = T(xd), y = T(yd);
  if (undistort) {
    // OpenCV's fixed-point undistortion (as cv::undistortPoints), 12 iterations.
    for (int it = 0; it < 12; ++it) {
      const T r2 = x * x + y * y;
      const T radial = T(1.0) + dist[0] * r2 + dist[1] * r2 * r2 + dist[4] * r2 * r2 * r2;
      const T dx = T(2.0) * dist[2] * x * y + dist[3] * (r2 + T(2.0) * x * x);
      const T dy = dist[2] * (r2 + T(2.0) * y * y) + T(2.0) * dist[3] * x * y;
      x = (T(xd) - dx) / radial;
      y = (T(yd) - dy) / radial;
    }
  }
  const T n0 = R[2], n1 = R[5], n2 = R[8];
  const T nd = n0 * x + n1 * y + n2;
  if (nd == T(0.0)) return false;
  const T s = (n0 * t[0] + n1 * t[1] + n2 * t[2]) / nd;
  if (!(s > T(0.0))) return false;
  const T px = s * x - t[0], py = s * y - t[1], pz = s - t[2];
  mx = (R[0] * px + R[3] * py + R[6] * pz) / cam.markerSizeM;
  my = (R[1] * px + R[4] * py + R[7] * pz) / cam.markerSizeM;
  depth = s;
  return true;
}

template <typename T>
bool ForwardModel::markerPoint(const ModelCamera& cam, const T* dist, const T* pose, double u, double v, T& mx,
                               T& my, T& depth, bool undistort) {
  T R[9];
  ceres::AngleAxisToRotationMatrix(pose, ceres::RowMajorAdapter3x3(R));
  return castRay(cam, dist, undistort, R, pose + 3, u, v, mx, my, depth);
}

namespace detail {
// 10-point Gauss-Hermite nodes and weights (weight exp(-x^2)).
inline constexpr std::array<double, 5> kGhX = {0.3429013272237046, 1.0366108297895136, 1.7566836492998818,
                                               2.5327316742327897, 3.4361591188377376};
inline constexpr std::array<double, 5> kGhW = {0.6108626337353258, 0.2401386110823147, 0.03387439445548106,
                                               0.0013436457467812327, 7.640432855232621e-06};

template <typename T>
T esf(const T& s, const PsfState<T>& p, double phi, const T& a) {
  const double b = p.pixelAperture ? std::abs(std::cos(phi)) * 0.5 : 0.0;
  const double c = p.pixelAperture ? std::abs(std::sin(phi)) * 0.5 : 0.0;
  const T r = p.rPx < T(0.0) ? T(0.0) : p.rPx;
  if (!(p.gaussVarPx2 > T(1e-8))) return exactEdgeSpread(s, r, a, b, c);
  using std::sqrt;
  const T k = sqrt(T(2.0) * p.gaussVarPx2);
  T sum = T(0.0);
  for (size_t i = 0; i < kGhX.size(); ++i)
    sum = sum + kGhW[i] * (exactEdgeSpread(T(s + k * kGhX[i]), r, a, b, c) +
                           exactEdgeSpread(T(s - k * kGhX[i]), r, a, b, c));
  return sum * (1.0 / std::sqrt(M_PI));
}

inline double valueOf(double x) { return x; }
template <int N>
double valueOf(const ceres::Jet<double, N>& x) {
  return x.a;
}
}  // namespace detail

template <typename T>
T ForwardModel::linearAt(const ModelCamera& cam, const FrameState<T>& st, int u, int v, PixelKind kind) const {
  using std::abs;
  using std::atan2;
  using std::cos;
  using std::sin;
  using std::sqrt;
  const T* frame = st.frame;
  const auto& ep = st.ep;
  const FrameContext& fc = st.context;
  T mx, my, depth;
  if (!castRay(cam, st.dist, st.undistort, st.R, frame + 3, u, v, mx, my, depth)) return T(0.0);
  PsfContext<T> pc;
  pc.depthM = depth;
  pc.centreDepthM = frame[5];
  pc.exposureUs = fc.exposureUs;
  pc.motionFromExposure = fc.motionFromExposure;
  pc.speedPxPerUs = fc.speedPxPerUs;
  pc.velocityRad = fc.velocityRad;
  PsfState<T> psf;
  for (size_t i = 0; i < effects_.size(); ++i) effects_[i]->psf(ep[i], pc, psf);

  T e;
  if (kind == PixelKind::kInk) {
    e = T(0.0);
  } else if (kind == PixelKind::kPaper) {
    e = T(1.0);
  } else {
    constexpr double h = 0.5;
    T mxu, myu, mxv, myv, d1, d2;
    if (!castRay(cam, st.dist, st.undistort, st.R, frame + 3, u + h, v, mxu, myu, d1) ||
        !castRay(cam, st.dist, st.undistort, st.R, frame + 3, u, v + h, mxv, myv, d2))
      return T(0.0);
    const T j00 = (mxu - mx) / h, j01 = (mxv - mx) / h, j10 = (myu - my) / h, j11 = (myv - my) / h;
    T dm, n0, n1, kappaM = T(0.0);
    switch (kind) {
      case PixelKind::kSide0: dm = my - 0.5; n0 = T(0.0); n1 = T(1.0); break;
      case PixelKind::kSide1: dm = mx - 0.5; n0 = T(1.0); n1 = T(0.0); break;
      case PixelKind::kSide2: dm = T(-0.5) - my; n0 = T(0.0); n1 = T(-1.0); break;
      case PixelKind::kSide3: dm = T(-0.5) - mx; n0 = T(-1.0); n1 = T(0.0); break;
      default: {
        const T rho = sqrt(mx * mx + my * my) + 1e-12;
        dm = T(marker::kDiskRadius) - rho;
        n0 = -mx / rho;
        n1 = -my / rho;
        kappaM = T(1.0 / marker::kDiskRadius);
      }
    }
    const T gx = j00 * n0 + j10 * n1, gy = j01 * n0 + j11 * n1;
    const T gn = sqrt(gx * gx + gy * gy);
    T s = dm / gn;
    const T phiT = atan2(gy, gx);
    const double phi = detail::valueOf(phiT);
    if (kappaM != T(0.0)) {
      // Image curvature: kappa |det A| / |A t|^3 with A = J^-1, t the marker tangent.
      const T det = j00 * j11 - j01 * j10;
      const T t0 = -n1, t1 = n0;
      const T at0 = (j11 * t0 - j01 * t1) / det, at1 = (-j10 * t0 + j00 * t1) / det;
      const T at = sqrt(at0 * at0 + at1 * at1);
      const T kappaPx = kappaM / (abs(det) * at * at * at);
      const T sn = sin(phiT - psf.thetaRad);
      const T varT = psf.rPx * psf.rPx * 0.25 + psf.lPx * psf.lPx * sn * sn / 3.0 +
                     T(psf.pixelAperture ? 1.0 / 12.0 : 0.0) + psf.gaussVarPx2;
      s = s - kappaPx * varT * 0.5;
    }
    const T a = psf.lPx * abs(cos(phiT - psf.thetaRad));
    e = detail::esf(s, psf, phi, a);
  }
  T value = e;
  for (size_t i = 0; i < effects_.size(); ++i)
    if (effects_[i]->linear(ep[i], e, value)) break;
  PixelContext xc{double(u), double(v), cam.width, cam.height, cam.cx, cam.cy, cam.fullScale};
  for (size_t i = 0; i < effects_.size(); ++i) effects_[i]->gain(ep[i], xc, value);
  return value;
}

template <typename T>
ForwardModel::FrameState<T> ForwardModel::prepare(const ModelCamera& cam, const FrameContext& fc, const T* frame,
                                                  const T* const* session) const {
  FrameState<T> st;
  st.frame = frame;
  st.context = fc;
  static const T kNone[1] = {T(0.0)};
  for (size_t i = 0; i < effects_.size() && i < st.ep.size(); ++i) {
    if (frameOffset_[i] >= 0)
      st.ep[i] = frame + frameOffset_[i];
    else if (sessionBlock_[i] >= 0)
      st.ep[i] = session[sessionBlock_[i]];
    else
      st.ep[i] = kNone;
  }
  for (int i = 0; i < 5; ++i) st.dist[i] = T(cam.distortion[i]);
  for (size_t i = 0; i < effects_.size(); ++i) effects_[i]->distortion(st.ep[i], st.dist);
  for (int i = 0; i < 5; ++i) st.undistort = st.undistort || cam.distortion[i] != 0.0;
  for (const auto& e : effects_) st.undistort = st.undistort || e->distorts();
  ceres::AngleAxisToRotationMatrix(frame, ceres::RowMajorAdapter3x3(st.R));
  for (size_t i = 0; i < effects_.size(); ++i) st.mixed = effects_[i]->taps(st.ep[i], st.taps) || st.mixed;
  return st;
}

template <typename T>
T ForwardModel::predict(const ModelCamera& cam, const FrameState<T>& st, const ModelPixel& px) const {
  T value;
  if (!st.mixed) {
    value = linearAt(cam, st, px.u, px.v, px.kind);
  } else {
    value = T(0.0);
    for (const auto& tap : st.taps) value = value + tap.weight * linearAt(cam, st, px.u + tap.du, px.v + tap.dv, px.kind);
  }
  for (size_t i = 0; i < effects_.size(); ++i) effects_[i]->response(st.ep[i], cam.fullScale, value);
  return value;
}

template <typename T>
T ForwardModel::predict(const ModelCamera& cam, const FrameContext& fc, const T* frame, const T* const* session,
                        const ModelPixel& px) const {
  return predict(cam, prepare(cam, fc, frame, session), px);
}

}  // namespace blurmatch::estimation::model

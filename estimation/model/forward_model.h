// The forward model: the marker's pixels predicted from the pose, the PSF and
// the photometry, built from the named effects of a model (effect.h).
//
// How a pixel is predicted (templated: double for residuals, Jets for the fit):
//   1. the pixel centre is undistorted (the intrinsics' distortion plus every
//      `distortion` hook) and cast onto the marker plane through the pose;
//   2. the pixel was assigned one edge of the marker when it was selected (one of
//      the body's four sides or the circular edge) or a plateau (ink, paper);
//      its signed distance s to that edge, in pixels, is the marker-plane
//      distance over the gradient's length through the local Jacobian (the
//      plane map's exact derivative, chained with the undistortion's), the
//      normal's image angle phi comes from the same gradient;
//   3. the local PSF (the `psf` hooks: r, l, theta, pixel box, Gaussian) gives
//      the closed-form ESF of edge_model.h along the normal (for Jets its
//      closed-form gradient lifted onto the lanes): disk * segment *
//      pixel box exactly for a straight edge; a Gaussian by 10-point
//      Gauss-Hermite quadrature over s; a curved edge (the circle, curvature
//      kappa in the image) by shifting s by -kappa * sigma_t^2 / 2, sigma_t^2
//      being the PSF's variance along the edge (first order in kappa; at r = 4 px
//      on a 30 px circle this leaves < 0.03 px), plus the defocus disk's share
//      of the first order that the shift leaves out (detail::diskMomentExcess);
//   4. the `linear` hook (photometry) maps E to DN, `gain` hooks multiply,
//      `taps` mix neighbouring pixels' linear signals, `response` maps to output
//      as the mean output of the noisy linear signal (respondMean).
// Corners (two edges within reach of the blur), the ID dots (radius ~ the blur)
// and the quiet zone's border are left out of the pixel set, not modelled.
#pragma once

#include <array>
#include <cmath>
#include <memory>
#include <string>
#include <type_traits>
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
  // True when the calibration has any distortion coefficient (pixels are undistorted).
  bool distorted() const {
    for (double k : distortion)
      if (k != 0.0) return true;
    return false;
  }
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

namespace detail {
inline double valueOf(double x) { return x; }
template <int N>
double valueOf(const ceres::Jet<double, N>& x) {
  return x.a;
}

}  // namespace detail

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
    T H[9];                // the plane map (planeMap)
    bool planeOk = false;  // false: the marker plane is seen edge-on (every pixel predicts 0)
    T dist[5];             // the distortion with the effects' `distortion` hooks applied
    bool fittedDistortion = false;  // an effect distorts: undistort in T
    bool calibratedDistortion = false;  // the calibration distorts (and no effect does): undistort in double
    std::array<const T*, 32> ep{};
    std::vector<Tap<T>> taps;
    bool mixed = false;
  };
  template <typename T>
  FrameState<T> prepare(const ModelCamera& cam, const FrameContext& fc, const T* frame, const T* const* session) const;
  // The PSF the model gives at the marker centre of a prepared frame: what every
  // effect with a `psf` hook makes of r, l and theta there (diagnose's predicted l).
  PsfState<double> centrePsf(const FrameState<double>& st) const { return psfAt(st, st.frame[5], st.frame[5]); }
  template <typename T>
  T predict(const ModelCamera& cam, const FrameState<T>& state, const ModelPixel& px) const;
  // The same split at the `response` hooks: the linear signal (DN) of the
  // pixel, and the response applied to a linear value.
  template <typename T>
  T predictLinear(const ModelCamera& cam, const FrameState<T>& state, const ModelPixel& px) const;
  template <typename T>
  T respond(const ModelCamera& cam, const FrameState<T>& state, T linear) const;
  // The mean output of a pixel whose linear signal is `linear` and whose noise
  // (output DN, rounding included) is sigmaDn: what predict() returns. The
  // sensor's noise is added to the linear signal and goes through the response
  // before the camera rounds, so the mean output is E[f(x + n)], not f(x): to
  // second order f(x) + f''(x) var(n) / 2 (Jensen), var(n) the pixel's output
  // variance less the rounding's 1/12 DN^2, over f'(x)^2. Under a concave
  // response (gamma 2.2) that is -0.02 DN at the ink: about 1 % of a pixel's
  // sigma, but of one sign over every pixel, and it fitted gamma 4 of its sigmas
  // low. f' and f'' are central differences of the `response` hooks at a step
  // of kResponseStep x (in T: the derivatives are those of the value). Without
  // a response hook, f(x) = x.
  template <typename T>
  T respondMean(const ModelCamera& cam, const FrameState<T>& state, T linear, double sigmaDn) const;
  // The rounding to whole DN's variance (a uniform error of one DN's width).
  static constexpr double kQuantisationDn2 = 1.0 / 12.0;
  // respondMean's difference step, relative to the linear signal.
  static constexpr double kResponseStep = 0.05;

  // The prediction with its derivatives for the session fit's Jacobian, without
  // Jets over the pose: the pose reaches a pixel only through its geometry (s,
  // phi, kappa, the depth seen and the centre's depth). The geometry is computed
  // in Jets over the pose's six parameters, the rest in Jets whose lanes are
  // those five quantities and the other parameters; the chain rule joins them.
  // A fitted distortion joins the pose in the geometry's Jets (LensJet), and
  // its coefficients' derivatives go on to the session parameters they come from.
  using PoseJet = ceres::Jet<double, kPoseParams>;
  using LensJet = ceres::Jet<double, kPoseParams + 5>;  // the pose and a fitted distortion's coefficients
  static constexpr int kGeometryLanes = 5;  // s, phi, kappa, depth, centre depth
  struct Linearization {
    Linearization() = default;
    Linearization(const Linearization&) = delete;
    Linearization& operator=(const Linearization&) = delete;
    FrameState<Jet> state;                  // over the local lanes (refers to frame and session below)
    std::vector<Jet> frame;                 // the frame block: the pose as values, the rest seeded
    std::vector<std::vector<Jet>> session;  // seeded
    std::array<const Jet*, 32> sessionPtr{};
    PoseJet H[9];                           // the plane map over the pose
    bool fittedDistortion = false;          // an effect distorts: the geometry in LensJets
    LensJet lensH[9], lensDist[5];          // the plane map and the distortion over the pose and coefficients
    std::vector<int> sessionLane;           // first lane of each session block
    // The same state in double at the values: a pixel beyond its PSF's reach
    // (the ESF exactly 0 or 1, every derivative but the levels' exactly 0) is
    // found from it and predicted as a plateau, without the geometry's Jets.
    FrameState<double> valueState;
    std::vector<double> frameValue;
    std::vector<std::vector<double>> sessionValue;
    std::array<const double*, 32> sessionValuePtr{};
  };
  // Fills `out` (in place: it refers to itself) at the parameters' values. False
  // when the model needs the generic Jets: an effect mixes taps, or the
  // parameters other than the pose, plus five, exceed kJetStride.
  bool linearize(const ModelCamera& cam, const FrameContext& fc, const double* frame, const double* const* session,
                 Linearization& out) const;
  // The prediction of px; dFrame[frameParamCount()] and dSession[b][size of
  // block b] receive its derivatives (a null dSession[b] is skipped).
  double predictWithDerivatives(const ModelCamera& cam, const Linearization& lin, const ModelPixel& px,
                                double* dFrame, double* const* dSession) const;
  int sessionBlockSize(int b) const { return sessionSize_[b]; }
  // True when px (an edge pixel) lies beyond the reach of its local PSF by more
  // than kBeyondMarginPx: the ESF there is exactly 1 (`bright`) or 0 and
  // depends on neither the geometry nor the PSF (the disk * segment * box has
  // compact support, and the Gaussian's quadrature nodes reach 3.44 k), so
  // predictWithDerivatives predicts it as a plateau, without the geometry's Jets
  // (and the residuals, in double, where reachBound decides it without the
  // angle). A quarter to a half of the band's pixels.
  static constexpr double kBeyondMarginPx = 1e-6;
  bool beyondPsf(const ModelCamera& cam, const FrameState<double>& st, const ModelPixel& px, bool& bright) const;

  // What a pixel sees: the marker point (marker units), its depth (m) and the
  // derivative of the marker point with respect to the pixel.
  template <typename T>
  struct PixelRay {
    T mx, my, depth;
    T J[4];  // dmx/du, dmx/dv, dmy/du, dmy/dv
  };

  // The plane map of a pose (R row-major camera <- marker, t in metres): the
  // inverse of [S r1, S r2, t], S the marker's size, which takes normalised
  // undistorted camera coordinates (x, y, 1) to (mx, my, 1) / depth. False when
  // the plane is seen edge-on.
  template <typename T>
  static bool planeMap(const ModelCamera& cam, const T* R, const T* t, T* H);

  // Normalised undistorted coordinates of pixel (u, v) and their derivative D
  // with respect to (u, v) (row-major). `undistort` false: the pinhole only.
  // OpenCV's fixed-point undistortion (as cv::undistortPoints), 12 iterations,
  // then one Newton step; D is the inverse of the distortion's Jacobian there.
  template <typename T>
  static void undistortPixel(const ModelCamera& cam, const T* dist, bool undistort, double u, double v, T& x, T& y,
                             T* D);

  // The ray of a pixel through the plane map; false if it misses the plane (behind the camera).
  template <typename T, typename X>
  static bool rayThrough(const T* H, const X& x, const X& y, const X* D, PixelRay<T>& ray);

  // The signed distance (px, positive towards the paper) from the pixel to an
  // edge of the marker, the image angle of the edge's normal and the edge's
  // image curvature (0 for the straight sides).
  template <typename T>
  static void edgeDistance(const PixelRay<T>& ray, PixelKind kind, T& s, T& phi, T& kappaPx);
  // The same without the angle: s, the normal's image direction (gx, gy), not
  // normalised (phi = atan2(gy, gx)), and the curvature.
  template <typename T>
  static void edgeGradient(const PixelRay<T>& ray, PixelKind kind, T& s, T& gx, T& gy, T& kappaPx);

  // The marker point seen at pixel (u, v) (marker units) and its depth (m);
  // false if the ray misses the plane (double, for selection and analysis).
  static bool pixelRay(const ModelCamera& cam, const double* pose, double u, double v, PixelRay<double>& ray);
  static bool markerPoint(const ModelCamera& cam, const double* pose, double u, double v, double& mx, double& my,
                          double& depth) {
    PixelRay<double> ray;
    if (!pixelRay(cam, pose, u, v, ray)) return false;
    mx = ray.mx, my = ray.my, depth = ray.depth;
    return true;
  }

 private:
  template <typename T>
  T linearAt(const ModelCamera& cam, const FrameState<T>& st, int u, int v, PixelKind kind) const;
  // The linear signal from the pixel's geometry (unused for the plateaus).
  template <typename T>
  struct Geometry {
    // Initialised member by member: `Geometry<Jet> g{}` would also clear the
    // whole struct first (a memset of the Jets' lanes, a fifth of a Jacobian row's time).
    T s = T(0), phi = T(0), kappaPx = T(0), depth = T(0), centreDepth = T(0);
  };
  template <typename T>
  T linearFrom(const ModelCamera& cam, const FrameState<T>& st, int u, int v, PixelKind kind,
               const Geometry<T>& g) const;
  // The local PSF (the `psf` hooks) at a marker point of that depth.
  template <typename T>
  PsfState<T> psfAt(const FrameState<T>& st, const T& depth, const T& centreDepth) const;
  // The edge spread of an edge pixel at (s, phi, kappa) under the local PSF.
  template <typename T>
  static T edgeSpread(PixelKind kind, const T& s, const T& phi, const T& kappaPx, const PsfState<T>& psf);
  // The PSF's variance along an edge (px^2), sn = sin(phi - theta): its
  // curvature shift on the disk is -kappa times half of it.
  template <typename T>
  static T tangentVariance(const PsfState<T>& psf, const T& sn) {
    return psf.rPx * psf.rPx * 0.25 + psf.lPx * psf.lPx * sn * sn / 3.0 + T(psf.pixelAperture ? 1.0 / 12.0 : 0.0) +
           psf.gaussVarPx2;
  }
  // The `linear` and `gain` hooks on the edge spread e.
  template <typename T>
  T photometry(const ModelCamera& cam, const FrameState<T>& st, int u, int v, const T& e) const;
  // beyondPsf's test bounded over every angle of the edge's normal, without
  // the angle: |s| (shifted on the disk) beyond the PSF's reach in every
  // direction (kBeyond, `bright` set), within it in every direction
  // (kWithin), or either (kUndecided: the angle decides). Exact: kBeyond and
  // kWithin only where beyondPsf's own test gives that answer.
  enum class Reach { kWithin, kBeyond, kUndecided };
  static Reach reachBound(const PsfState<double>& psf, PixelKind kind, double s, double kappaPx, bool& bright);
  template <typename G>
  double predictWithDerivativesIn(const ModelCamera& cam, const Linearization& lin, const G* H, const G* dist,
                                  const ModelPixel& px, double* dFrame, double* const* dSession) const;
  template <typename T>
  bool rayAt(const ModelCamera& cam, const FrameState<T>& st, int u, int v, PixelRay<T>& ray) const;
  std::vector<std::shared_ptr<const Effect>> effects_;
  std::vector<int> frameOffset_, sessionBlock_;
  std::vector<int> psfHooks_, linearHooks_, gainHooks_, responseHooks_;  // the effects with each per-pixel hook
  int frameCount_ = kPoseParams;
  int sessionBlocks_ = 0;
  std::vector<int> sessionSize_;
};

// ---------------------------------------------------------------------------
// Implementation (templates).

template <typename T>
bool ForwardModel::planeMap(const ModelCamera& cam, const T* R, const T* t, T* H) {
  const double S = cam.markerSizeM;
  // M = [S r1, S r2, t]; H = M^-1 by the adjugate.
  const T m00 = S * R[0], m01 = S * R[1], m02 = t[0];
  const T m10 = S * R[3], m11 = S * R[4], m12 = t[1];
  const T m20 = S * R[6], m21 = S * R[7], m22 = t[2];
  const T c00 = m11 * m22 - m12 * m21, c01 = m02 * m21 - m01 * m22, c02 = m01 * m12 - m02 * m11;
  const T det = m00 * c00 + m10 * c01 + m20 * c02;
  using std::abs;
  if (!(abs(det) > T(1e-12))) return false;
  const T inv = T(1.0) / det;
  H[0] = c00 * inv, H[1] = c01 * inv, H[2] = c02 * inv;
  H[3] = (m12 * m20 - m10 * m22) * inv, H[4] = (m00 * m22 - m02 * m20) * inv, H[5] = (m02 * m10 - m00 * m12) * inv;
  H[6] = (m10 * m21 - m11 * m20) * inv, H[7] = (m01 * m20 - m00 * m21) * inv, H[8] = (m00 * m11 - m01 * m10) * inv;
  return true;
}

namespace detail {
// OpenCV's distortion (k1, k2, p1, p2, k3) of a normalised point, and its
// Jacobian d(xd, yd) / d(x, y) (row-major).
template <typename T, typename X>
void distortPoint(const T* k, const X& x, const X& y, T& xd, T& yd) {
  const X r2 = x * x + y * y;
  const T radial = T(1.0) + k[0] * r2 + k[1] * r2 * r2 + k[4] * r2 * r2 * r2;
  xd = x * radial + T(2.0) * k[2] * x * y + k[3] * (r2 + T(2.0) * x * x);
  yd = y * radial + k[2] * (r2 + T(2.0) * y * y) + T(2.0) * k[3] * x * y;
}
template <typename T>
void distortionJacobian(const T* k, const T& x, const T& y, T* A) {
  const T r2 = x * x + y * y;
  const T radial = T(1.0) + k[0] * r2 + k[1] * r2 * r2 + k[4] * r2 * r2 * r2;
  const T dRadial = k[0] + T(2.0) * k[1] * r2 + T(3.0) * k[4] * r2 * r2;  // d radial / d r2
  A[0] = radial + T(2.0) * x * x * dRadial + T(2.0) * k[2] * y + T(6.0) * k[3] * x;
  A[1] = T(2.0) * x * y * dRadial + T(2.0) * k[2] * x + T(2.0) * k[3] * y;
  A[2] = A[1];
  A[3] = radial + T(2.0) * y * y * dRadial + T(6.0) * k[2] * y + T(2.0) * k[3] * x;
}
}  // namespace detail

template <typename T>
void ForwardModel::undistortPixel(const ModelCamera& cam, const T* dist, bool undistort, double u, double v, T& x,
                                  T& y, T* D) {
  const double xd = (u - cam.cx) / cam.fx, yd = (v - cam.cy) / cam.fy;
  if (!undistort) {
    x = T(xd), y = T(yd);
    D[0] = T(1.0 / cam.fx), D[1] = T(0.0), D[2] = T(0.0), D[3] = T(1.0 / cam.fy);
    return;
  }
  // The fixed point in double, then one Newton step in T: the derivatives with
  // respect to fitted coefficients come from the implicit function theorem
  // (A^-1 times the distortion's), not from differentiating every iteration.
  double k[5];
  for (int i = 0; i < 5; ++i) k[i] = detail::valueOf(dist[i]);
  // (At most 12 iterations, fewer once one moves the point by less than 1e-12:
  // the Newton step then leaves an error of the order of its square.)
  double x0 = xd, y0 = yd;
  for (int it = 0; it < 12; ++it) {
    const double r2 = x0 * x0 + y0 * y0;
    const double radial = 1.0 + k[0] * r2 + k[1] * r2 * r2 + k[4] * r2 * r2 * r2;
    const double dx = 2.0 * k[2] * x0 * y0 + k[3] * (r2 + 2.0 * x0 * x0);
    const double dy = k[2] * (r2 + 2.0 * y0 * y0) + 2.0 * k[3] * x0 * y0;
    const double x1 = (xd - dx) / radial, y1 = (yd - dy) / radial;
    const bool settled = std::abs(x1 - x0) + std::abs(y1 - y0) < 1e-12;
    x0 = x1, y0 = y1;
    if (settled) break;
  }
  double A0[4];
  detail::distortionJacobian(k, x0, y0, A0);
  const double ia = 1.0 / (A0[0] * A0[3] - A0[1] * A0[2]);
  T fx, fy;
  detail::distortPoint(dist, x0, y0, fx, fy);
  const T ex = T(xd) - fx, ey = T(yd) - fy;
  x = T(x0) + (A0[3] * ex - A0[1] * ey) * ia;
  y = T(y0) + (A0[0] * ey - A0[2] * ex) * ia;
  // D = A^-1 diag(1/fx, 1/fy), A at the undistorted point.
  T A[4];
  detail::distortionJacobian(dist, x, y, A);
  const T inv = T(1.0) / (A[0] * A[3] - A[1] * A[2]);
  D[0] = A[3] * inv / cam.fx, D[1] = -A[1] * inv / cam.fy;
  D[2] = -A[2] * inv / cam.fx, D[3] = A[0] * inv / cam.fy;
}

template <typename T, typename X>
bool ForwardModel::rayThrough(const T* H, const X& x, const X& y, const X* D, PixelRay<T>& ray) {
  const T q0 = H[0] * x + H[1] * y + H[2];
  const T q1 = H[3] * x + H[4] * y + H[5];
  const T q2 = H[6] * x + H[7] * y + H[8];
  if (!(q2 > T(0.0))) return false;
  const T w = T(1.0) / q2;
  ray.mx = q0 * w, ray.my = q1 * w, ray.depth = w;
  // d(mx, my) / d(x, y), then chained with D.
  const T ax = (H[0] - ray.mx * H[6]) * w, ay = (H[1] - ray.mx * H[7]) * w;
  const T bx = (H[3] - ray.my * H[6]) * w, by = (H[4] - ray.my * H[7]) * w;
  ray.J[0] = ax * D[0] + ay * D[2], ray.J[1] = ax * D[1] + ay * D[3];
  ray.J[2] = bx * D[0] + by * D[2], ray.J[3] = bx * D[1] + by * D[3];
  return true;
}

template <typename T>
void ForwardModel::edgeDistance(const PixelRay<T>& ray, PixelKind kind, T& s, T& phi, T& kappaPx) {
  using std::atan2;
  T gx, gy;
  edgeGradient(ray, kind, s, gx, gy, kappaPx);
  phi = atan2(gy, gx);
}

template <typename T>
void ForwardModel::edgeGradient(const PixelRay<T>& ray, PixelKind kind, T& s, T& gx, T& gy, T& kappaPx) {
  using std::abs;
  using std::sqrt;
  const T &mx = ray.mx, &my = ray.my;
  const T &j00 = ray.J[0], &j01 = ray.J[1], &j10 = ray.J[2], &j11 = ray.J[3];
  // The marker-plane normal: constant on the sides (gx, gy picked from J), the radial one on the disk.
  T dm, n0, n1;
  bool curved = false;
  switch (kind) {
    case PixelKind::kSide0: dm = my - 0.5; gx = j10; gy = j11; break;
    case PixelKind::kSide1: dm = mx - 0.5; gx = j00; gy = j01; break;
    case PixelKind::kSide2: dm = T(-0.5) - my; gx = -j10; gy = -j11; break;
    case PixelKind::kSide3: dm = T(-0.5) - mx; gx = -j00; gy = -j01; break;
    default: {
      const T rho = sqrt(mx * mx + my * my) + 1e-12;
      dm = T(marker::kDiskRadius) - rho;
      n0 = -mx / rho;
      n1 = -my / rho;
      gx = j00 * n0 + j10 * n1;
      gy = j01 * n0 + j11 * n1;
      curved = true;
    }
  }
  s = dm / sqrt(gx * gx + gy * gy);
  kappaPx = T(0.0);
  if (curved) {
    // Image curvature: kappa |det A| / |A t|^3 with A = J^-1, t the marker tangent.
    const T det = j00 * j11 - j01 * j10;
    const T t0 = -n1, t1 = n0;
    const T at0 = (j11 * t0 - j01 * t1) / det, at1 = (-j10 * t0 + j00 * t1) / det;
    const T at = sqrt(at0 * at0 + at1 * at1);
    kappaPx = (1.0 / marker::kDiskRadius) / (abs(det) * at * at * at);
  }
}

inline bool ForwardModel::pixelRay(const ModelCamera& cam, const double* pose, double u, double v,
                                   PixelRay<double>& ray) {
  double R[9], H[9];
  ceres::AngleAxisToRotationMatrix(pose, ceres::RowMajorAdapter3x3(R));
  if (!planeMap(cam, R, pose + 3, H)) return false;
  double x, y, D[4];
  undistortPixel(cam, cam.distortion.data(), cam.distorted(), u, v, x, y, D);
  return rayThrough(H, x, y, D, ray);
}

namespace detail {
// 10-point Gauss-Hermite nodes and weights (weight exp(-x^2)).
inline constexpr std::array<double, 5> kGhX = {0.3429013272237046, 1.0366108297895136, 1.7566836492998818,
                                               2.5327316742327897, 3.4361591188377376};
inline constexpr std::array<double, 5> kGhW = {0.6108626337353258, 0.2401386110823147, 0.03387439445548106,
                                               0.0013436457467812327, 7.640432855232621e-06};

// A value with its partial derivatives with respect to up to four inputs, as
// the input's type: for double the value, for a Jet the chain rule onto its lanes.
inline double lift(double value, const double (&)[4], const double* const (&)[4]) { return value; }
template <int N>
ceres::Jet<double, N> lift(double value, const double (&d)[4], const ceres::Jet<double, N>* const (&in)[4]) {
  ceres::Jet<double, N> out(value);
  for (int i = 0; i < 4; ++i)
    if (in[i] && d[i] != 0.0) out.v += d[i] * in[i]->v;
  return out;
}

// The ESF of the local PSF at signed distance s (disk r * segment a * pixel box
// * Gaussian), from edge_model.h's closed form and its gradient.
template <typename T>
T esf(const T& s, const PsfState<T>& p, double phi, const T& a) {
  const double b = p.pixelAperture ? std::abs(std::cos(phi)) * 0.5 : 0.0;
  const double c = p.pixelAperture ? std::abs(std::sin(phi)) * 0.5 : 0.0;
  const bool rPositive = valueOf(p.rPx) > 0.0;
  const double r = rPositive ? valueOf(p.rPx) : 0.0;
  const double sv = valueOf(s), av = valueOf(a), var = valueOf(p.gaussVarPx2);
  if constexpr (std::is_same_v<T, double>) {
    // The value alone (a residual).
    if (!(var > 1e-8)) return exactEdgeSpreadValue(sv, r, av, b, c);
    return gaussianBlurredEdgeSpread<false>(sv, r, EsfBoxes(av, b, c), std::sqrt(var)).value;
  }
  double d[4] = {0, 0, 0, 0};  // dE/ds, dE/dr, dE/da, dE/dvar
  double value;
  if (!(var > 1e-8)) {
    const EdgeSpreadGradient g = exactEdgeSpreadGradient(sv, r, av, b, c);
    value = g.value, d[0] = g.dS, d[1] = g.dR, d[2] = g.dA;
  } else {
    // Over the edge's own spread (edge_model.h): exact however sharp the edge is against the Gaussian.
    const BlurredEdgeSpread g = gaussianBlurredEdgeSpread<true>(sv, r, EsfBoxes(av, b, c), std::sqrt(var));
    value = g.value, d[0] = g.dS, d[1] = g.dR, d[2] = g.dA, d[3] = g.dVar;
  }
  const T* const in[4] = {&s, rPositive ? &p.rPx : nullptr, &a, &p.gaussVarPx2};
  return lift(value, d, in);
}

// The circular edge's first order in its curvature kappa beyond the shift.
// A pixel at distance s inside a circle of radius 1 / kappa sees the PSF's
// sample (X along the edge, Y along its normal) inside when Y < s - kappa X^2 / 2,
// so E(s) = E0(s) - kappa / 2 * m2(s) to first order, m2(s) = the integral of
// x^2 p(x, s) over x. Shifting s by -kappa sigma_t^2 / 2 takes m2(s) as
// sigma_t^2 f(s), f the line spread: right where E[X^2 | Y = s] does not
// depend on s (a Gaussian), not for the defocus disk of radius r, whose
// E[X^2 | Y = y] = (r^2 - y^2) / 3 is 4/3 of its mean r^2 / 4 at the edge and
// 0 at |y| = r. What the shift leaves out is the disk's
// h(y) = f_D(y) (r^2 / 12 - y^2 / 3) (f_D its line spread; its integral is 0),
// spread by the rest of the PSF, taken here as a Gaussian of the rest's
// variance along the normal `v` (segment, pixel box, Gaussian): -kappa / 2 times
// diskMomentExcess(s). At r = 2.5 px on a 22 px circle that is 0.3 % of the
// contrast at the edge (0.4 DN of 136), of one sign at the edge and the other
// at |s| ~ r: left out, a response curve bent to fit it (gamma 2.5 % low on
// the circle's pixels alone, noise-free). Not modelled: the same excess of the
// segment's and the box's own shapes, and the terms of second order in kappa.
// By 32-point Gauss-Legendre in t (y = r sin t); the value and its
// derivatives by s, r and v.
struct MomentExcess {
  double value = 0, dS = 0, dR = 0, dV = 0;
};
inline const std::array<std::array<double, 2>, 32>& gaussLegendre32() {
  static const std::array<std::array<double, 2>, 32> nodes = [] {
    std::array<std::array<double, 2>, 32> out{};
    constexpr int n = 32;
    for (int i = 0; i < n; ++i) {
      double x = std::cos(3.14159265358979323846 * (i + 0.75) / (n + 0.5)), dp = 1;
      for (int it = 0; it < 100; ++it) {
        double p0 = 1, p1 = x;
        for (int k = 2; k <= n; ++k) {
          const double p2 = ((2.0 * k - 1) * x * p1 - (k - 1.0) * p0) / k;
          p0 = p1, p1 = p2;
        }
        dp = n * (x * p1 - p0) / (x * x - 1);
        const double dx = p1 / dp;
        x -= dx;
        if (std::abs(dx) < 1e-15) break;
      }
      out[i] = {x, 2.0 / ((1 - x * x) * dp * dp)};
    }
    return out;
  }();
  return nodes;
}
// The quadrature's nodes in t over [-pi/2, pi/2]: sin t and the weight of
// h's r^2-free part, w (2 / pi) cos^2 t (1/12 - sin^2 t / 3) (pi / 2).
struct MomentNodes {
  std::array<double, 32> sinT{}, weight{};
};
inline const MomentNodes& momentNodes() {
  static const MomentNodes nodes = [] {
    MomentNodes m;
    constexpr double halfPi = 1.57079632679489661923;
    const auto& gl = gaussLegendre32();
    for (size_t i = 0; i < gl.size(); ++i) {
      const double t = halfPi * gl[i][0], st = std::sin(t), ct = std::cos(t);
      m.sinT[i] = st;
      m.weight[i] = gl[i][1] * halfPi * (2 / 3.14159265358979323846) * ct * ct * (1.0 / 12.0 - st * st / 3.0);
    }
    return m;
  }();
  return nodes;
}
inline MomentExcess diskMomentExcess(double s, double r, double v) {
  MomentExcess out;
  if (!(r > 1e-3) || !(v > 1e-6)) return out;
  const double sd = std::sqrt(v);
  if (std::abs(s) > r + 8 * sd) return out;
  const double norm = 1.0 / std::sqrt(2 * 3.14159265358979323846 * v), inv = 1.0 / v;
  const MomentNodes& m = momentNodes();
  for (size_t i = 0; i < m.sinT.size(); ++i) {
    const double st = m.sinT[i], q = m.weight[i];
    const double d = s - r * st;
    // Nodes beyond 6 of the rest's sigmas add less than 1e-8 of their weight.
    if (d * d > 36 * v) continue;
    const double g = norm * std::exp(-0.5 * d * d * inv);
    const double rq = r * r * q;
    out.value += rq * g;
    out.dS -= rq * g * d * inv;
    out.dR += 2 * r * q * g + rq * g * d * inv * st;
    out.dV += rq * g * (0.5 * d * d * inv * inv - 0.5 * inv);
  }
  return out;
}

}  // namespace detail

template <typename T>
bool ForwardModel::rayAt(const ModelCamera& cam, const FrameState<T>& st, int u, int v, PixelRay<T>& ray) const {
  if (!st.planeOk) return false;
  if (st.fittedDistortion) {
    T x, y, D[4];
    undistortPixel(cam, st.dist, true, u, v, x, y, D);
    return rayThrough(st.H, x, y, D, ray);
  }
  // The calibration's distortion (or none) is a constant: undistort in double.
  double x, y, D[4];
  undistortPixel(cam, cam.distortion.data(), st.calibratedDistortion, u, v, x, y, D);
  return rayThrough(st.H, x, y, D, ray);
}

template <typename T>
T ForwardModel::linearAt(const ModelCamera& cam, const FrameState<T>& st, int u, int v, PixelKind kind) const {
  if (kind == PixelKind::kInk || kind == PixelKind::kPaper) return linearFrom(cam, st, u, v, kind, Geometry<T>());
  PixelRay<T> ray;
  if (!rayAt(cam, st, u, v, ray)) return T(0.0);
  T s, gx, gy, kappaPx;
  edgeGradient(ray, kind, s, gx, gy, kappaPx);
  const PsfState<T> psf = psfAt(st, ray.depth, st.frame[5]);
  if constexpr (std::is_same_v<T, double>) {
    // Beyond the PSF's reach in every direction: the ESF is 0 or 1 whatever
    // the angle (a residual's most frequent edge pixel: no arctangent, no ESF).
    bool bright = false;
    if (reachBound(psf, kind, s, kappaPx, bright) == Reach::kBeyond)
      return photometry(cam, st, u, v, T(bright ? 1.0 : 0.0));
  }
  using std::atan2;
  return photometry(cam, st, u, v, edgeSpread(kind, s, T(atan2(gy, gx)), kappaPx, psf));
}

template <typename T>
PsfState<T> ForwardModel::psfAt(const FrameState<T>& st, const T& depth, const T& centreDepth) const {
  PsfContext<T> pc;
  pc.depthM = depth;
  pc.centreDepthM = centreDepth;
  pc.exposureUs = st.context.exposureUs;
  pc.motionFromExposure = st.context.motionFromExposure;
  pc.speedPxPerUs = st.context.speedPxPerUs;
  pc.velocityRad = st.context.velocityRad;
  PsfState<T> psf;
  for (int i : psfHooks_) effects_[i]->psf(st.ep[i], pc, psf);
  return psf;
}

template <typename T>
T ForwardModel::edgeSpread(PixelKind kind, const T& s, const T& phi, const T& kappaPx, const PsfState<T>& psf) {
  using std::abs;
  using std::cos;
  using std::sin;
  T shifted = s;
  if (kind == PixelKind::kDisk) {
    // First order in the curvature: s shifts by -kappa sigma_t^2 / 2.
    shifted = s - kappaPx * tangentVariance(psf, T(sin(phi - psf.thetaRad))) * 0.5;
  }
  const T a = psf.lPx * abs(cos(phi - psf.thetaRad));
  const T e = detail::esf(shifted, psf, detail::valueOf(phi), a);
  if (kind != PixelKind::kDisk) return e;
  // The defocus disk's share of the first order that the shift leaves out
  // (detail::diskMomentExcess), zero beyond the PSF's reach as the ESF's own
  // correction is (beyondPsf predicts those pixels as plateaus).
  const double phiV = detail::valueOf(phi);
  const double r = std::max(detail::valueOf(psf.rPx), 0.0);
  const T v = a * a / 3.0 + T(psf.pixelAperture ? 1.0 / 12.0 : 0.0) + psf.gaussVarPx2;
  double reach = r + std::abs(detail::valueOf(a));
  if (psf.pixelAperture) reach += 0.5 * (std::abs(std::cos(phiV)) + std::abs(std::sin(phiV)));
  if (detail::valueOf(psf.gaussVarPx2) > 1e-8) reach += kGaussianReachSigmas * std::sqrt(detail::valueOf(psf.gaussVarPx2));
  const double sv = detail::valueOf(shifted);
  if (!(std::abs(sv) < reach)) return e;
  const detail::MomentExcess m = detail::diskMomentExcess(sv, r, detail::valueOf(v));
  if (m.value == 0.0 && m.dS == 0.0) return e;
  const double d[4] = {m.dS, m.dR, m.dV, 0.0};
  const T* const in[4] = {&shifted, detail::valueOf(psf.rPx) > 0.0 ? &psf.rPx : nullptr, &v, nullptr};
  return e - kappaPx * 0.5 * detail::lift(m.value, d, in);
}

template <typename T>
T ForwardModel::photometry(const ModelCamera& cam, const FrameState<T>& st, int u, int v, const T& e) const {
  const auto& ep = st.ep;
  T value = e;
  for (int i : linearHooks_)
    if (effects_[i]->linear(ep[i], e, value)) break;
  PixelContext xc{double(u), double(v), cam.width, cam.height, cam.cx, cam.cy, cam.fullScale};
  for (int i : gainHooks_) effects_[i]->gain(ep[i], xc, value);
  return value;
}

template <typename T>
T ForwardModel::linearFrom(const ModelCamera& cam, const FrameState<T>& st, int u, int v, PixelKind kind,
                           const Geometry<T>& g) const {
  if (kind == PixelKind::kInk) return photometry(cam, st, u, v, T(0.0));
  if (kind == PixelKind::kPaper) return photometry(cam, st, u, v, T(1.0));
  return photometry(cam, st, u, v, edgeSpread(kind, g.s, g.phi, g.kappaPx, psfAt(st, g.depth, g.centreDepth)));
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
  for (const auto& e : effects_) st.fittedDistortion = st.fittedDistortion || e->distorts();
  st.calibratedDistortion = cam.distorted();
  T R[9];
  ceres::AngleAxisToRotationMatrix(frame, ceres::RowMajorAdapter3x3(R));
  st.planeOk = planeMap(cam, R, frame + 3, st.H);
  for (size_t i = 0; i < effects_.size(); ++i) st.mixed = effects_[i]->taps(st.ep[i], st.taps) || st.mixed;
  return st;
}

template <typename T>
T ForwardModel::predictLinear(const ModelCamera& cam, const FrameState<T>& st, const ModelPixel& px) const {
  if (!st.mixed) return linearAt(cam, st, px.u, px.v, px.kind);
  T value = T(0.0);
  for (const auto& tap : st.taps) value = value + tap.weight * linearAt(cam, st, px.u + tap.du, px.v + tap.dv, px.kind);
  return value;
}

template <typename T>
T ForwardModel::respond(const ModelCamera& cam, const FrameState<T>& st, T value) const {
  for (int i : responseHooks_) effects_[i]->response(st.ep[i], cam.fullScale, value);
  return value;
}

template <typename T>
T ForwardModel::respondMean(const ModelCamera& cam, const FrameState<T>& st, T x, double sigmaDn) const {
  if (responseHooks_.empty()) return x;
  const T y = respond(cam, st, x);
  const double varOut = sigmaDn * sigmaDn - kQuantisationDn2;
  const double xv = detail::valueOf(x);
  if (!(varOut > 0.0) || !(xv > 1e-3)) return y;
  const T h = x * kResponseStep;
  const T up = respond(cam, st, T(x + h)), down = respond(cam, st, T(x - h));
  const T d1 = (up - down) / (2.0 * h);
  const double d1v = detail::valueOf(d1);
  // The expansion holds while the linear noise is small against the signal
  // (the pixels far below the ink, off the marker, keep f(x)).
  if (!(d1v > 0.0) || !(varOut < 0.0625 * xv * xv * d1v * d1v)) return y;
  const T d2 = (up - 2.0 * y + down) / (h * h);
  return y + 0.5 * varOut * d2 / (d1 * d1);
}

template <typename T>
T ForwardModel::predict(const ModelCamera& cam, const FrameState<T>& st, const ModelPixel& px) const {
  return respondMean(cam, st, predictLinear(cam, st, px), px.sigma);
}

template <typename T>
T ForwardModel::predict(const ModelCamera& cam, const FrameContext& fc, const T* frame, const T* const* session,
                        const ModelPixel& px) const {
  return predict(cam, prepare(cam, fc, frame, session), px);
}

}  // namespace blurmatch::estimation::model

// Closed-form edge spread functions (ESF) of the two PSF families, templated so
// that Ceres' Jets differentiate them exactly.
//
// Family `exact`: the PSF is disk(r) * segment(-l..+l at theta) * pixel box
// (effects.md's base model). Across a straight edge whose normal points at phi
// (image angle, from +x towards +y), each factor projects to a 1-D density:
//   disk(r)   -> the semicircle law, whose CDF is the seed's g(x / r) (Eq. 9);
//   segment   -> a box of half-width a = l |cos(phi - theta)|;
//   pixel box -> a box of half-width |cos phi| / 2 convolved with one of |sin phi| / 2.
// The ESF is the disk CDF G convolved with the three boxes. A box of half-width w
// acting on a function f with antiderivative F gives (F(x + w) - F(x - w)) / 2w, so
// with G's third antiderivative F3 (closed form below) the ESF is an 8-term signed
// sum of F3 over the box corners: no quadrature, no sampling.
//
// Family `paper`: the seed's Eq. 7 with g (Eq. 9): a disk ESF of radius d, no pixel.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <numbers>
#include <vector>

namespace blurmatch::estimation {

// Boxes narrower than this (half-width, px) are dropped: their effect on the ESF is
// below w^2/6 * ESF'' (< 2e-7 of the contrast), while keeping them would lose
// digits in the finite differences.
inline constexpr double kMinBoxHalfWidthPx = 1e-3;

namespace detail {
using std::asin;
using std::sqrt;

// The k-th antiderivative (k = 0..3) of the unit-radius disk's edge CDF g, each
// vanishing at u = -1, for |u| < 1. Derived by hand; checked against numerical
// integration in tests/unit/test_estimation_edge_model.cpp.
template <typename T>
T unitDiskAntiderivative(int k, const T& u) {
  const T w = sqrt(T(1.0) - u * u);
  const T as = asin(u);
  const double ip = 1.0 / std::numbers::pi;
  switch (k) {
    case 0:
      return T(0.5) + (u * w + as) * ip;
    case 1:
      return u * 0.5 + (u * as + w * (T(2.0) + u * u) / 3.0) * ip;
    case 2:
      return u * u * 0.25 + T(1.0 / 16.0) +
             (as * (T(4.0) * u * u + T(1.0)) / 8.0 + u * w * (T(13.0) + T(2.0) * u * u) / 24.0) * ip;
    default: {
      const T w2 = w * w;
      const T w3 = w2 * w;
      return u * u * u / 12.0 + u / 16.0 +
             ((T(4.0) * u * u * u + T(3.0) * u) / 24.0 * as + w * (T(4.0) * u * u + T(17.0)) / 72.0 -
              T(5.0 / 24.0) * w3 + w3 * w2 / 60.0) *
                 ip;
    }
  }
}
}  // namespace detail

// The k-th antiderivative (k = 0..3) of the edge CDF of a disk of radius r (px),
// evaluated at x (px), vanishing for x <= -r. For x >= r it is the polynomial of a
// distribution with mean 0, variance r^2/4 and third moment 0:
// F0 = 1, F1 = x, F2 = x^2/2 + r^2/8, F3 = x^3/6 + r^2 x/8.
template <typename T>
T diskAntiderivative(int k, const T& x, const T& r) {
  // Points within 1e-12 of the rim use the outside formulas (equal there) so
  // that sqrt(1 - u^2) is never differentiated at 0.
  if (x <= -r) return T(0.0);
  if (x >= r || r < 1e-9) {
    if (x <= T(0.0) && r < 1e-9) return T(0.0);
    switch (k) {
      case 0:
        return T(1.0);
      case 1:
        return x;
      case 2:
        return x * x * 0.5 + r * r / 8.0;
      default:
        return x * x * x / 6.0 + r * r * x / 8.0;
    }
  }
  const T u = x / r;
  if (u <= -1.0 + 1e-12) return T(0.0);
  T scale = T(1.0);
  for (int i = 0; i < k; ++i) scale = scale * r;
  return scale * detail::unitDiskAntiderivative(k, u);
}

// The exact family's ESF at signed distance s (px, positive towards the bright
// side) from an edge whose normal is at angle phi, for the box half-widths
// a = l |cos(phi - theta)| (motion), b = |cos phi| / 2 and c = |sin phi| / 2 (pixel).
// Returns the fraction of the contrast, 0 (dark) .. 1 (bright).
template <typename T>
T exactEdgeSpread(const T& s, const T& r, const T& a, double b, double c) {
  const T support = r + a + (b + c);
  if (s >= support) return T(1.0);
  if (s <= -support) return T(0.0);
  // The active boxes (half-widths) as Jets or constants.
  std::array<T, 3> w;
  int n = 0;
  if (a > kMinBoxHalfWidthPx) w[n++] = a;
  if (b > kMinBoxHalfWidthPx) w[n++] = T(b);
  if (c > kMinBoxHalfWidthPx) w[n++] = T(c);
  // Sum over the 2^n corners of the boxes of sign * F_n(s + sum of +-w_i).
  T sum = T(0.0);
  for (int mask = 0; mask < (1 << n); ++mask) {
    T x = s;
    double sign = 1.0;
    for (int i = 0; i < n; ++i) {
      if (mask & (1 << i)) {
        x = x - w[i];
        sign = -sign;
      } else {
        x = x + w[i];
      }
    }
    sum = sum + sign * diskAntiderivative(n, x, r);
  }
  T denom = T(1.0);
  for (int i = 0; i < n; ++i) denom = denom * (T(2.0) * w[i]);
  return sum / denom;
}

// The exact ESF and its derivatives in closed form (double), for the fits'
// analytic Jacobians. With F_k the disk antiderivatives: dF_k/dx = F_(k-1) and
// dF_k/dr = (k F_k - x F_(k-1)) / r (F_k(x; r) = r^k f_k(x / r)).
struct EdgeSpreadGradient {
  double value = 0;  // E
  double dS = 0;     // dE/ds
  double dR = 0;     // dE/dr
  double dA = 0;     // dE/da (0 when a is below kMinBoxHalfWidthPx)
};

namespace detail {
// asin(x) for |x| <= 1 without branches (fdlibm's two rational
// approximations, on x^2 for |x| <= 1/2 and on (1 - |x|) / 2 beyond, both
// evaluated and one kept), so that a loop over it vectorises; within 2 ulp of
// std::asin (tests/unit/test_estimation_edge_model.cpp).
inline double asinBranchFree(double x) {
  constexpr double pS0 = 1.66666666666666657415e-01, pS1 = -3.25565818622400915405e-01,
                   pS2 = 2.01212532134862925881e-01, pS3 = -4.00555345006794114027e-02,
                   pS4 = 7.91534994289814532176e-04, pS5 = 3.47933107596021167570e-05;
  constexpr double qS1 = -2.40339491173441421878e+00, qS2 = 2.02094576023350569471e+00,
                   qS3 = -6.88283971605453293030e-01, qS4 = 7.70381505559019352791e-02;
  const double ax = std::fabs(x);
  const bool big = ax > 0.5;
  const double z = big ? 0.5 * (1.0 - ax) : ax * ax;
  const double p = z * (pS0 + z * (pS1 + z * (pS2 + z * (pS3 + z * (pS4 + z * pS5)))));
  const double q = 1.0 + z * (qS1 + z * (qS2 + z * (qS3 + z * qS4)));
  const double ratio = p / q;
  const double root = std::sqrt(z);
  const double y = big ? std::numbers::pi / 2 - 2.0 * (root + root * ratio) : ax + ax * ratio;
  return std::copysign(y, x);
}

// One box corner's terms of exactEdgeSpreadGradient for K boxes (K = 1..3)
// at x: F_K(x), and with kGradient F_(K-1)(x) and dF_K/dr, F_k =
// diskAntiderivative(k, ., r). `inv` = 1 / r (0 for r < 1e-9), rk1 =
// r^(K-1). Branch-free (inside the disk's reach: the unit disk's closed
// forms; beyond it: 0 or the outside polynomials), so that loops over
// corners or over samples vectorise; both of diskCornerSums' loops compute
// it in this one expression, and so give the same bits.
template <int K, bool kGradient>
inline void diskCornerTerms(double xi, double r, double inv, double rk1, double& fk, double& fkm1, double& dfdr) {
  constexpr double ip = 1.0 / std::numbers::pi;
  const bool rPositive = r >= 1e-9, rLarge = r > 1e-6;
  const double u0 = xi * inv;
  // As diskAntiderivative: 0 up to 1e-12 beyond the lower rim, the unit
  // disk's forms inside, the outside polynomials from the upper rim on (for
  // r ~ 0, from x > 0).
  const bool inside = (xi > -r) & (xi < r) & rPositive & (u0 > -1.0 + 1e-12);
  const bool above = (rPositive & (xi >= r)) | (!rPositive & (xi > 0.0) & (xi > -r));
  const double u = inside ? u0 : 0.0;
  const double u2 = u * u;
  const double w = std::sqrt(1.0 - u2);
  const double as = asinBranchFree(u);
  const double g0 = 0.5 + (u * w + as) * ip;
  const double g1 = u * 0.5 + (u * as + w * (2.0 + u2) / 3.0) * ip;
  double gk, gkm1, pk, pkm1;  // the unit disk's F_K, F_(K-1); the outside polynomials
  if constexpr (K == 1) {
    gk = g1, gkm1 = g0;
    pk = xi, pkm1 = 1.0;
  } else {
    const double g2 =
        u2 * 0.25 + 1.0 / 16.0 + (as * (4.0 * u2 + 1.0) / 8.0 + u * w * (13.0 + 2.0 * u2) / 24.0) * ip;
    if constexpr (K == 2) {
      gk = g2, gkm1 = g1;
      pk = xi * xi * 0.5 + r * r / 8.0, pkm1 = xi;
    } else {
      const double w2 = w * w, w3 = w2 * w;
      gk = u2 * u / 12.0 + u / 16.0 +
           ((4.0 * u2 * u + 3.0 * u) / 24.0 * as + w * (4.0 * u2 + 17.0) / 72.0 - 5.0 / 24.0 * w3 + w3 * w2 / 60.0) *
               ip;
      gkm1 = g2;
      pk = xi * xi * xi / 6.0 + r * r * xi / 8.0, pkm1 = xi * xi * 0.5 + r * r / 8.0;
    }
  }
  fk = inside ? rk1 * r * gk : (above ? pk : 0.0);
  if constexpr (kGradient) {
    fkm1 = inside ? rk1 * gkm1 : (above ? pkm1 : 0.0);
    // dF_k/dr = (k F_k - x F_(k-1)) / r (F_k(x; r) = r^k f_k(x / r)); its limit for r -> 0.
    const double small = xi > 0 ? (K == 2 ? r / 4 : (K == 3 ? r * xi / 4 : 0.0)) : 0.0;
    dfdr = rLarge ? (K * fk - xi * fkm1) * inv : small;
  }
}

// The signed sums over the box corners of exactEdgeSpreadGradient for K
// boxes (K = 1..3): sum sign F_K(x), and with kGradient sum sign F_(K-1)(x),
// sum sign dF_K/dr and sum sign signA F_(K-1)(x), F_k = diskAntiderivative(k, ., r).
// The 2^K corners sit in lanes padded to 8 with zero signs; every lane takes
// the same branch-free path (diskCornerTerms), so the loop vectorises.
template <int K, bool kGradient>
inline void diskCornerSums(const double (&x)[8], const double (&sign)[8], const double (&signA)[8], double r,
                           double (&sums)[4]) {
  static_assert(K >= 1 && K <= 3);
  const double inv = r >= 1e-9 ? 1.0 / r : 0.0;
  double rk1 = 1.0;  // r^(K-1)
  for (int i = 1; i < K; ++i) rk1 *= r;
  // The lanes' terms first (a loop without a reduction, which GCC then
  // vectorises: an in-order sum of doubles it will not), then their sums in
  // lane order, as one loop had added them.
  double t0[8], t1[8], t2[8], t3[8];
  for (int i = 0; i < 8; ++i) {
    double fk, fkm1 = 0, dfdr = 0;
    diskCornerTerms<K, kGradient>(x[i], r, inv, rk1, fk, fkm1, dfdr);
    t0[i] = sign[i] * fk;
    if constexpr (kGradient) {
      t1[i] = sign[i] * fkm1;
      t2[i] = sign[i] * dfdr;
      t3[i] = sign[i] * signA[i] * fkm1;
    }
  }
  double s0 = 0, s1 = 0, s2 = 0, s3 = 0;
  for (int i = 0; i < 8; ++i) {
    s0 += t0[i];
    if constexpr (kGradient) s1 += t1[i], s2 += t2[i], s3 += t3[i];
  }
  sums[0] = s0, sums[1] = s1, sums[2] = s2, sums[3] = s3;
}

// The box corners of the exact ESF for half-widths (a, b, c): the part of
// exactEdgeSpreadCorners that does not depend on s and r, for a profile's
// samples to share. Boxes under kMinBoxHalfWidthPx are dropped; corner `mask`
// sits at s plus w_i where bit i of it is clear, minus where set.
struct EsfBoxes {
  int n = 0, aIndex = -1;
  double a = 0;
  double support = 0;  // a + b + c: beyond r + it the ESF is 0 or 1
  double denom = 1;    // prod 2 w_i
  double offset[8] = {}, sign[8] = {}, signA[8] = {};
  EsfBoxes(double aIn, double b, double c) : a(aIn), support(aIn + (b + c)) {
    double w[3] = {0, 0, 0};
    if (a > kMinBoxHalfWidthPx) {
      aIndex = n;
      w[n++] = a;
    }
    if (b > kMinBoxHalfWidthPx) w[n++] = b;
    if (c > kMinBoxHalfWidthPx) w[n++] = c;
    for (int mask = 0; mask < 8; ++mask) {
      double x = 0, sg = 1, sa = 1;
      for (int i = 0; i < n; ++i) {
        const bool minus = (mask >> i) & 1;
        x += minus ? -w[i] : w[i];
        if (minus) sg = -sg;
        if (minus && i == aIndex) sa = -1;
      }
      offset[mask] = x, sign[mask] = mask < (1 << n) ? sg : 0.0, signA[mask] = sa;
    }
    for (int i = 0; i < n; ++i) denom *= 2 * w[i];
  }
};

// The exact ESF (and with kGradient its derivatives) at s for a disk of
// radius r and the boxes.
template <bool kGradient>
inline EdgeSpreadGradient exactEdgeSpreadBoxes(double s, double r, const EsfBoxes& boxes) {
  EdgeSpreadGradient g;
  const double support = r + boxes.support;
  if (s >= support) {
    g.value = 1;
    return g;
  }
  if (s <= -support) return g;
  if (boxes.n == 0) {
    // No box: the disk's CDF itself.
    g.value = diskAntiderivative(0, s, r);
    if (kGradient && s > -r && s < r && r >= 1e-9) {
      // dG/ds = the semicircle density, dG/dr = -s/r times it.
      const double u = s / r, density = 2.0 / (std::numbers::pi * r) * std::sqrt(std::max(0.0, 1.0 - u * u));
      g.dS = density;
      g.dR = -u * density;
    }
    return g;
  }
  double x[8];
  for (int k = 0; k < 8; ++k) x[k] = s + boxes.offset[k];
  double sums[4];
  switch (boxes.n) {
    case 1: diskCornerSums<1, kGradient>(x, boxes.sign, boxes.signA, r, sums); break;
    case 2: diskCornerSums<2, kGradient>(x, boxes.sign, boxes.signA, r, sums); break;
    default: diskCornerSums<3, kGradient>(x, boxes.sign, boxes.signA, r, sums); break;
  }
  g.value = sums[0] / boxes.denom;
  if (kGradient) {
    g.dS = sums[1] / boxes.denom;
    g.dR = sums[2] / boxes.denom;
    if (boxes.aIndex >= 0) g.dA = sums[3] / boxes.denom - g.value / boxes.a;
  }
  return g;
}

// exactEdgeSpreadBoxes<true> at `count` samples, x_k = s[k] - shift (count at
// most kEsfBlock; boxes.n >= 1): the same numbers, written to value, dS, dR,
// dA. The corners one after another, each over all the samples: the samples
// sit in the vector lanes, and each sample's sums take the corners in
// diskCornerSums' order (its padding corners add zeros, which change no sum),
// so no sum runs across the lanes.
inline constexpr size_t kEsfBlock = 64;
template <int K>
inline void exactEdgeSpreadBlockK(const double* s, size_t count, double shift, double r, const EsfBoxes& boxes,
                                  double* value, double* dS, double* dR, double* dA) {
  const double inv = r >= 1e-9 ? 1.0 / r : 0.0;
  double rk1 = 1.0;  // r^(K-1)
  for (int i = 1; i < K; ++i) rk1 *= r;
  alignas(64) double s0[kEsfBlock], s1[kEsfBlock], s2[kEsfBlock], s3[kEsfBlock];
  for (size_t k = 0; k < count; ++k) s0[k] = 0, s1[k] = 0, s2[k] = 0, s3[k] = 0;
  for (int c = 0; c < (1 << K); ++c) {
    const double off = boxes.offset[c], sign = boxes.sign[c], signA = sign * boxes.signA[c];
    for (size_t k = 0; k < count; ++k) {
      double fk, fkm1, dfdr;
      diskCornerTerms<K, true>((s[k] - shift) + off, r, inv, rk1, fk, fkm1, dfdr);
      s0[k] += sign * fk, s1[k] += sign * fkm1, s2[k] += sign * dfdr, s3[k] += signA * fkm1;
    }
  }
  // exactEdgeSpreadBoxes' ends: 1 from +support on, 0 up to -support.
  const double support = r + boxes.support;
  const bool withA = boxes.aIndex >= 0;
  for (size_t k = 0; k < count; ++k) {
    const double x = s[k] - shift;
    const bool beyond = x >= support, before = x <= -support, within = !beyond && !before;
    const double v = s0[k] / boxes.denom;
    value[k] = beyond ? 1.0 : (before ? 0.0 : v);
    dS[k] = within ? s1[k] / boxes.denom : 0.0;
    dR[k] = within ? s2[k] / boxes.denom : 0.0;
    dA[k] = within && withA ? s3[k] / boxes.denom - v / boxes.a : 0.0;
  }
}
inline void exactEdgeSpreadBlock(const double* s, size_t count, double shift, double r, const EsfBoxes& boxes,
                                 double* value, double* dS, double* dR, double* dA) {
  switch (boxes.n) {
    case 1: exactEdgeSpreadBlockK<1>(s, count, shift, r, boxes, value, dS, dR, dA); break;
    case 2: exactEdgeSpreadBlockK<2>(s, count, shift, r, boxes, value, dS, dR, dA); break;
    default: exactEdgeSpreadBlockK<3>(s, count, shift, r, boxes, value, dS, dR, dA); break;
  }
}

// exactEdgeSpreadGradient's work; without kGradient the value alone. Beyond
// the support it returns before working out the boxes.
template <bool kGradient>
inline EdgeSpreadGradient exactEdgeSpreadCorners(double s, double r, double a, double b, double c) {
  const double support = r + a + (b + c);
  if (s >= support || s <= -support) {  // as exactEdgeSpreadBoxes: 1 from +support on (s = 0 when it is 0)
    EdgeSpreadGradient g;
    g.value = s >= support ? 1.0 : 0.0;
    return g;
  }
  return exactEdgeSpreadBoxes<kGradient>(s, r, EsfBoxes(a, b, c));
}
}  // namespace detail

using detail::EsfBoxes;
using detail::exactEdgeSpreadBoxes;
using detail::exactEdgeSpreadBlock;
using detail::kEsfBlock;

inline EdgeSpreadGradient exactEdgeSpreadGradient(double s, double r, double a, double b, double c) {
  return detail::exactEdgeSpreadCorners<true>(s, r, a, b, c);
}

// The value of exactEdgeSpreadGradient alone (the residuals' ESF).
inline double exactEdgeSpreadValue(double s, double r, double a, double b, double c) {
  return detail::exactEdgeSpreadCorners<false>(s, r, a, b, c).value;
}

// The exact family's motion box on a curved edge. A curved edge (the disk's,
// curvature k) moved along its tangent: the motion's tangential part x
// (|x| <= a_t = l |sin(phi - theta)|) moves the edge along its normal by
// k x^2 / 2 as well, a spread the straight edge's box of half-width
// a = l |cos(phi - theta)| does not have; with the defocus disk's own
// tangential part u (variance r^2 / 4), by k (x + u)^2 / 2, whose cross term
// k x u spreads it too. With the box widened to
//   a' = sqrt(a^2 + k^2 a_t^4 / 15 + k^2 r^2 a_t^2 / 4)
// the normal displacement's variance is the true one less the disk's own
// curvature term: a^2 / 3 + k^2 a_t^4 / 45 + k^2 r^2 a_t^2 / 12 (the three
// parts are uncorrelated; the mean, k a_t^2 / 6, is taken up by the profile's
// own offset). On the Fig. 6 grid the straight box made r 0.02 px too large
// at l = 4.5 px (a 35 px disk), and r's interval held the truth in 69 % of
// those frames.
struct CurvedEdgeMotionBox {
  double halfWidth = 0;   // a'
  double dMx = 0, dMy = 0;  // d a' / d (l cos theta, l sin theta)
  double dR = 0;            // d a' / d rSigned
};
// (mx, my) = (l cos theta, l sin theta); phi the edge's normal; k2 = k^2;
// rSigned = +-r (the fits' r, whose sign the model ignores).
inline CurvedEdgeMotionBox curvedEdgeMotionBox(double mx, double my, double cosPhi, double sinPhi, double k2,
                                               double rSigned) {
  const double along = mx * cosPhi + my * sinPhi, across = -mx * sinPhi + my * cosPhi;
  const double across2 = across * across, r2 = rSigned * rSigned;
  CurvedEdgeMotionBox out;
  out.halfWidth = std::sqrt(along * along + k2 * across2 * (across2 / 15.0 + r2 / 4.0));
  if (out.halfWidth > 0) {
    // d a'^2 = 2 along d along + k^2 (4 across^3 / 15 + r^2 across / 2) d across + k^2 across^2 r / 2 d r
    const double inv = 1.0 / out.halfWidth;
    const double u = along * inv, w = k2 * across * (2.0 * across2 / 15.0 + r2 / 4.0) * inv;
    out.dMx = u * cosPhi - w * sinPhi;
    out.dMy = u * sinPhi + w * cosPhi;
    out.dR = k2 * across2 * rSigned / 4.0 * inv;
  }
  return out;
}

// An extra Gaussian of sigma convolved with the exact family's ESF E0 (disk r
// * boxes), for the session fit's forward model (estimation/model), which
// fits sigma: E0 is 0 below -w and 1 above w (w = r + the boxes' support), so
//   E(s) = Phi((s - w) / sigma) + integral over [-w, w] of E0(x) g(s - x) dx,
// g the Gaussian's density, and the integral, over the part of [-w, w] within
// 6 sigma of s, by 6-point Gauss-Legendre on panels of at most 2 sigma. The
// integrand is smooth but for kinks in E0's higher derivatives: within 3e-5
// of the contrast on blurred edges and 1e-4 on a nearly sharp one (r 0.1 px,
// no motion) under any sigma (tests/unit/test_estimation_edge_model.cpp).
// A Gauss-Hermite rule over the Gaussian (10 points, as the forward model had)
// misses an edge sharper than its node spacing: 1 to 4 % of the contrast at
// sigma 0.9 to 1.34 px on a nearly sharp edge, which fitted sigma 3 % low and
// r too large.
// Derivatives: d/dr and d/da of the integral alone (the ends' terms cancel,
// E0(w) = 1 and E0(-w) = 0); dE/ds = integral of E0' g; dE/dvar = E'' / 2
// (the heat equation), from E0' and g'.
// Beyond this many sigmas from the exact ESF's spread the blurred ESF is 0 or 1
// (to 1e-9) and the quadrature below takes no nodes: the forward model's reach.
inline constexpr double kGaussianReachSigmas = 6.0;
struct BlurredEdgeSpread {
  double value = 0, dS = 0, dR = 0, dA = 0;
  double dVar = 0;  // dE / d(sigma^2)
};
namespace detail {
inline constexpr std::array<double, 3> kGl6X = {0.2386191860831969086, 0.6612093864662645136, 0.9324695142031520278};
inline constexpr std::array<double, 3> kGl6W = {0.4679139345726910473, 0.3607615730481386076, 0.1713244923791703450};
inline double normalCdf(double z) { return 0.5 * std::erfc(-z * (1.0 / std::numbers::sqrt2)); }
}  // namespace detail

template <bool kGradient>
inline BlurredEdgeSpread gaussianBlurredEdgeSpread(double s, double r, const EsfBoxes& boxes, double sigma) {
  BlurredEdgeSpread out;
  const double w = r + boxes.support;
  const double invSigma = 1.0 / sigma, invVar = invSigma * invSigma;
  const double norm = invSigma / std::sqrt(2.0 * std::numbers::pi);
  auto density = [&](double u) { return norm * std::exp(-0.5 * u * u * invVar); };
  out.value = detail::normalCdf((s - w) * invSigma);
  if (!(w > 1e-12)) {  // no spread: a step edge, Phi alone
    if (kGradient) {
      out.dS = density(s);
      out.dVar = -0.5 * s * invVar * out.dS;
    }
    return out;
  }
  const double lo = std::max(-w, s - kGaussianReachSigmas * sigma), hi = std::min(w, s + kGaussianReachSigmas * sigma);
  if (!(hi > lo)) return out;
  const int panels = std::max(1, static_cast<int>(std::ceil((hi - lo) * 0.5 * invSigma - 1e-9)));
  const double half = 0.5 * (hi - lo) / panels;
  double value = 0, dS = 0, dR = 0, dA = 0, d2 = 0;
  for (int p = 0; p < panels; ++p) {
    const double mid = lo + (2 * p + 1) * half;
    for (size_t i = 0; i < detail::kGl6X.size(); ++i) {
      for (const double sign : {-1.0, 1.0}) {
        const double x = mid + sign * detail::kGl6X[i] * half;
        const double u = s - x, cw = detail::kGl6W[i] * half * density(u);
        if (kGradient) {
          const EdgeSpreadGradient g = exactEdgeSpreadBoxes<true>(x, r, boxes);
          value += cw * g.value;
          dS += cw * g.dS;
          dR += cw * g.dR;
          dA += cw * g.dA;
          d2 -= cw * g.dS * u * invVar;  // E0'(x) g'(s - x)
        } else {
          value += cw * exactEdgeSpreadBoxes<false>(x, r, boxes).value;
        }
      }
    }
  }
  out.value += value;
  if (kGradient) out.dS = dS, out.dR = dR, out.dA = dA, out.dVar = 0.5 * d2;
  return out;
}

// An extra Gaussian of known sigma (effects.md's gaussian_blur, from a camera
// model) convolved with the exact family's PSF. Where the edge's own spread w
// (r + the boxes' support) is at most kGaussHermiteSpreadSigmas sigma, by the
// session fit's quadrature over the spread (gaussianBlurredEdgeSpread above:
// Phi beyond it, Gauss-Legendre on panels of at most 2 sigma within it, 6 or
// 12 nodes); a wider edge by Gauss-Hermite quadrature over the Gaussian:
// E_sigma(s) = sum_k w_k E(s - d_k), d_k = sigma sqrt(2) x_k, 32 nodes, within
// 1e-4 of the contrast for an edge blurred by r + a >= 1 px. Gauss-Hermite
// alone missed a sharp edge under a wide Gaussian (3e-3 of the contrast at
// sigma 1 px for r = 0.2 px, no motion; 8e-3 at 1.5 px): on frames of r 0.1 to
// 0.8 px under a Gaussian of 0.9 px, with the true sigma, r's intervals held
// the truth in 6 of 8 frames and l's excluded 0 where there was no motion
// (tests/unit/test_estimation_edge_model.cpp checks both against a fine sum).
struct GaussianNodes {
  double sigmaPx = 0;
  std::vector<double> offsetPx, weight;  // nodes with weight below 1e-12 dropped
  // Beyond this distance the Gaussian's part of the support is negligible.
  double reachPx() const { return 4.5 * sigmaPx; }
};
// The nodes for `sigmaPx` (none for sigma <= 0: the plain exact ESF).
GaussianNodes gaussianNodes(double sigmaPx, int count = 32);

// Up to this spread (in sigmas) the blurred ESF is integrated over the
// edge's spread (at most 2 panels, 12 nodes, each with its exp: cheaper than
// 32 Gauss-Hermite nodes), beyond it over the Gaussian (32 nodes, accurate
// there: the edge is then at least 4 of their spacings wide). Over the spread
// up to 5 sigma (30 nodes) made estimate --model with a Gaussian 35 % slower.
inline constexpr double kGaussHermiteSpreadSigmas = 2.0;

// exactEdgeSpreadBoxes<true>, blurred by `gauss` when it has nodes (the
// boxes shared by the nodes). The estimator's fits and the corners' ESF
// tables take GaussianBoxTable (below) instead, within its nodes' reach.
inline EdgeSpreadGradient blurredEdgeSpreadBoxes(double s, double r, const EsfBoxes& boxes,
                                                 const GaussianNodes* gauss) {
  if (!gauss || gauss->offsetPx.empty()) return exactEdgeSpreadBoxes<true>(s, r, boxes);
  EdgeSpreadGradient out;
  if (r + boxes.support <= kGaussHermiteSpreadSigmas * gauss->sigmaPx) {
    const BlurredEdgeSpread g = gaussianBlurredEdgeSpread<true>(s, r, boxes, gauss->sigmaPx);
    out.value = g.value, out.dS = g.dS, out.dR = g.dR, out.dA = g.dA;
    return out;
  }
  for (size_t k = 0; k < gauss->offsetPx.size(); ++k) {
    const EdgeSpreadGradient g = exactEdgeSpreadBoxes<true>(s - gauss->offsetPx[k], r, boxes);
    const double w = gauss->weight[k];
    out.value += w * g.value, out.dS += w * g.dS, out.dR += w * g.dR, out.dA += w * g.dA;
  }
  return out;
}

// The extra Gaussian through a table (the estimator's fits: sigma fixed by
// the camera model, the pixel boxes b, c fixed by the profile's normal).
// The PSF is disk(r) * box(a) * [box(b) * box(c) * Gaussian(sigma)]: the
// bracket's CDF P0 and its antiderivative P1 are smooth (the Gaussian's
// scale), so they are tabulated once per profile (closed forms in erfc and
// exp at the nodes, read back by quintic Hermite interpolation from P1, P0,
// P0', P0''); box(a) acts on P1 as (P1(x + a) - P1(x - a)) / 2a, and the
// disk by Gauss-Chebyshev quadrature of the second kind over its
// semicircle law (exact for its sqrt(1 - t^2) weight), nodes x - r t_i:
//   E(s) = sum_i w_i (P1(s - r t_i + a) - P1(s - r t_i - a)) / 2a,
//   w_i = 2 / (n + 1) sin^2(i pi / (n + 1)), t_i = cos(i pi / (n + 1)).
// The integrand is smooth on the disk's scale r / sigma, so a few nodes do:
// n = 4.5 + 2 r / sigma (chebyshevNodesFor), within 1e-7 of the contrast
// of a fine Simpson sum of the closed-form ESF against the Gaussian for
// sigma 0.3 to 1.5 px and r up to 8 sigma (tests/unit/test_estimation_edge_model.cpp).
// Per sample that is 2n table reads, no asin, sqrt or exp: the 32-node
// Gauss-Hermite rule took 32 closed-form ESFs (16 asin/sqrt pairs each), the
// quadrature over the spread 12 and an exp each.
class GaussianBoxTable {
 public:
  GaussianBoxTable() = default;
  // b, c: the pixel boxes' half-widths (those under kMinBoxHalfWidthPx
  // dropped, as EsfBoxes does); sigmaPx > 0.
  GaussianBoxTable(double b, double c, double sigmaPx);
  bool empty() const { return !(sigma_ > 0); }
  double sigmaPx() const { return sigma_; }
  // kLevel 1: P1(x) and P0(x); kLevel 0: P0(x) and P0'(x). Without branches
  // (the node index clamped, the ends selected: beyond the table P1 is x or 0,
  // P0 1 or 0, P0' 0).
  template <int kLevel>
  void eval(double x, double& value, double& slope) const {
    read<kLevel>(node_.data(), lo_, hi_, step_, invStep_, lastNode_, static_cast<int>(lastInterval_), x, value, slope);
  }
  // The table's numbers, for loops over samples (gaussianBoxSpreadBlock) to
  // hold in locals: with the nodes' pointer restrict-qualified there, the
  // loops vectorise (gathers of the nodes).
  struct View {
    const double* node;
    double lo, hi, step, invStep, lastNode;
    int lastInterval;
  };
  View view() const { return {node_.data(), lo_, hi_, step_, invStep_, lastNode_, static_cast<int>(lastInterval_)}; }
  template <int kLevel>
  static inline __attribute__((always_inline)) void read(const double* __restrict node, double lo, double hi,
                                                         double step, double invStep, double lastNode,
                                                         int lastInterval, double x, double& value, double& slope) {
    const double u = (x - lo) * invStep, above0 = u > 0.0 ? u : 0.0;
    const double y = above0 < lastNode ? above0 : lastNode;
    const int k = static_cast<int>(y), i = k < lastInterval ? k : lastInterval;
    const double t = y - static_cast<double>(i);
    const int f = 4 * i + (1 - kLevel);  // node[f] value, [f + 1] slope, [f + 2] curvature; the next node's +4
    const double t2 = t * t, t3 = t2 * t, t4 = t3 * t, t5 = t4 * t;
    const double h = step, hh = h * h;
    const double h0 = 1 - 10 * t3 + 15 * t4 - 6 * t5, h1 = t - 6 * t3 + 8 * t4 - 3 * t5,
                 h2 = 0.5 * (t2 - 3 * t3 + 3 * t4 - t5);
    const double g0 = 10 * t3 - 15 * t4 + 6 * t5, g1 = -4 * t3 + 7 * t4 - 3 * t5, g2 = 0.5 * (t3 - 2 * t4 + t5);
    const double d0 = -30 * t2 + 60 * t3 - 30 * t4, d1 = 1 - 18 * t2 + 32 * t3 - 15 * t4,
                 d2 = 0.5 * (2 * t - 9 * t2 + 12 * t3 - 5 * t4);
    const double e1 = -12 * t2 + 28 * t3 - 15 * t4, e2 = 0.5 * (3 * t2 - 8 * t3 + 5 * t4);
    const double a0 = node[f], a1 = node[f + 1], a2 = node[f + 2], b0 = node[f + 4], b1 = node[f + 5], b2 = node[f + 6];
    const double v = a0 * h0 + h * a1 * h1 + hh * a2 * h2 + b0 * g0 + h * b1 * g1 + hh * b2 * g2;
    const double d = ((a0 - b0) * d0 + h * a1 * d1 + hh * a2 * d2 + h * b1 * e1 + hh * b2 * e2) * invStep;
    const bool below = x <= lo, above = x >= hi;
    if constexpr (kLevel == 1) {
      value = below ? 0.0 : (above ? x : v);
      slope = below ? 0.0 : (above ? 1.0 : d);
    } else {
      value = below ? 0.0 : (above ? 1.0 : v);
      slope = below || above ? 0.0 : d;
    }
  }

 private:
  double sigma_ = 0, lo_ = 0, hi_ = 0, step_ = 1, invStep_ = 1;
  double lastNode_ = 1;
  std::size_t lastInterval_ = 0;
  std::vector<double> node_;  // by node: P1, P0, P0', P0''
};

// The Gauss-Chebyshev nodes for a disk of radius r under a Gaussian of sigma
// (GaussianBoxTable); beyond kMaxChebyshevNodes the fits take the
// Gauss-Hermite rule over the Gaussian instead (the disk is then some 30
// sigma wide, where that rule is accurate).
inline constexpr int kMaxChebyshevNodes = 64;
inline int chebyshevNodesFor(double r, double sigma) {
  const double n = 4.5 + 2.0 * r / sigma;
  return n < kMaxChebyshevNodes + 1 ? static_cast<int>(n) : kMaxChebyshevNodes + 1;
}

// exactEdgeSpreadBlock under the extra Gaussian of `table` (its pixel boxes
// the profile's): at the `count` samples x_k = s[k] - shift, for a disk of
// radius r and the motion's box a (dropped below kMinBoxHalfWidthPx, dA 0),
// by `nodes` Chebyshev nodes (chebyshevNodesFor). The nodes one after
// another, each over all the samples (which sit in the vector lanes).
inline void gaussianBoxSpreadBlock(const double* s, std::size_t count, double shift, double r, double a,
                                   const GaussianBoxTable& table, int nodes, double* value, double* dS, double* dR,
                                   double* dA) {
  const GaussianBoxTable::View tv = table.view();
  const double* __restrict node = tv.node;
  const double lo = tv.lo, hi = tv.hi, step = tv.step, invStep = tv.invStep, lastNode = tv.lastNode;
  const int lastInterval = tv.lastInterval;
  const bool withA = a > kMinBoxHalfWidthPx;
  const double inv2a = withA ? 0.5 / a : 0.0;
  const double angle = std::numbers::pi / (nodes + 1);
  // In chunks of kEsfBlock samples, summed in locals (the loops then vectorise).
  for (std::size_t base = 0; base < count; base += kEsfBlock) {
    const std::size_t m = count - base < kEsfBlock ? count - base : kEsfBlock;
    alignas(64) double x0[kEsfBlock], sv[kEsfBlock], sS[kEsfBlock], sR[kEsfBlock], sA[kEsfBlock];
    for (std::size_t k = 0; k < m; ++k) x0[k] = s[base + k] - shift, sv[k] = 0, sS[k] = 0, sR[k] = 0, sA[k] = 0;
    for (int i = 1; i <= nodes; ++i) {
      const double t = std::cos(i * angle), sn = std::sin(i * angle), w = 2.0 / (nodes + 1) * sn * sn;
      const double rt = r * t, wt = w * t, wa = w * inv2a;
      if (withA) {
        for (std::size_t k = 0; k < m; ++k) {
          const double x = x0[k] - rt;
          double p1p, p0p, p1m, p0m;
          GaussianBoxTable::read<1>(node, lo, hi, step, invStep, lastNode, lastInterval, x + a, p1p, p0p);
          GaussianBoxTable::read<1>(node, lo, hi, step, invStep, lastNode, lastInterval, x - a, p1m, p0m);
          const double qs = (p0p - p0m) * wa;
          sv[k] += (p1p - p1m) * wa, sS[k] += qs, sR[k] -= t * qs, sA[k] += (p0p + p0m) * wa;
        }
      } else {
        for (std::size_t k = 0; k < m; ++k) {
          double q, qs;
          GaussianBoxTable::read<0>(node, lo, hi, step, invStep, lastNode, lastInterval, x0[k] - rt, q, qs);
          sv[k] += w * q, sS[k] += w * qs, sR[k] -= wt * qs;
        }
      }
    }
    for (std::size_t k = 0; k < m; ++k) {
      value[base + k] = sv[k], dS[base + k] = sS[k], dR[base + k] = sR[k];
      dA[base + k] = withA ? sA[k] - sv[k] / a : 0.0;
    }
  }
}

// exactEdgeSpreadGradient, blurred by `gauss` when it has nodes.
inline EdgeSpreadGradient blurredEdgeSpreadGradient(double s, double r, double a, double b, double c,
                                                    const GaussianNodes* gauss) {
  if (!gauss || gauss->offsetPx.empty()) return exactEdgeSpreadGradient(s, r, a, b, c);
  return blurredEdgeSpreadBoxes(s, r, EsfBoxes(a, b, c), gauss);
}

// The seed's Eq. 7 normalised: 0 for t < -1, g(t) for |t| <= 1, 1 for t > 1,
// t = s / d (Eq. 8).
template <typename T>
T paperEdgeSpread(const T& s, const T& d) {
  const T t = s / d;
  if (t <= -1.0) return T(0.0);
  if (t >= 1.0) return T(1.0);
  return detail::unitDiskAntiderivative(0, t);
}

// paperEdgeSpread in double without branches, for loops over many samples (a
// grid search's): the same to a few ulp (the arcsine of asinBranchFree).
inline double paperEdgeSpreadValue(double s, double d) {
  const double q = s / d, t = q < -1.0 ? -1.0 : (q > 1.0 ? 1.0 : q);  // (fmin/fmax would not vectorise)
  return 0.5 + (t * std::sqrt(1.0 - t * t) + detail::asinBranchFree(t)) * (1.0 / std::numbers::pi);
}

// The seed's Eq. 12: the polar radius, in direction thetaJ, of the ellipse of
// semi-axes r + l (along theta) and r.
template <typename T>
T paperPolarRadius(double thetaJ, const T& r, const T& l, const T& theta) {
  using std::cos;
  using std::sin;
  const T c = cos(T(thetaJ) - theta) / (r + l);
  const T sn = sin(T(thetaJ) - theta) / r;
  return T(1.0) / sqrt(c * c + sn * sn);
}

}  // namespace blurmatch::estimation

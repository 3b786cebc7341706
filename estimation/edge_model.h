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

#include <array>
#include <cmath>
#include <numbers>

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
// unitDiskAntiderivative for k and k - 1 (k = 1..3) at once, sharing the
// square root and the arcsine (the fits' hot path).
inline void unitDiskAntiderivativePair(int k, double u, double& fk, double& fkm1) {
  const double w = std::sqrt(1.0 - u * u);
  const double as = std::asin(u);
  const double ip = 1.0 / std::numbers::pi;
  const double u2 = u * u;
  const double g0 = 0.5 + (u * w + as) * ip;
  const double g1 = u * 0.5 + (u * as + w * (2.0 + u2) / 3.0) * ip;
  if (k == 1) {
    fk = g1;
    fkm1 = g0;
    return;
  }
  const double g2 = u2 * 0.25 + 1.0 / 16.0 + (as * (4.0 * u2 + 1.0) / 8.0 + u * w * (13.0 + 2.0 * u2) / 24.0) * ip;
  if (k == 2) {
    fk = g2;
    fkm1 = g1;
    return;
  }
  const double w2 = w * w, w3 = w2 * w;
  fk = u2 * u / 12.0 + u / 16.0 +
       ((4.0 * u2 * u + 3.0 * u) / 24.0 * as + w * (4.0 * u2 + 17.0) / 72.0 - 5.0 / 24.0 * w3 + w3 * w2 / 60.0) * ip;
  fkm1 = g2;
}
}  // namespace detail

// F_k and F_(k-1) of diskAntiderivative (k = 1..3) and dF_k/dr, in one go.
inline void diskAntiderivativePair(int k, double x, double r, double& fk, double& fkm1, double& dfkdr) {
  const double u = r > 1e-9 ? x / r : 0.0;
  if (x > -r && x < r && r >= 1e-9 && u > -1.0 + 1e-12) {
    double gk, gkm1;
    detail::unitDiskAntiderivativePair(k, u, gk, gkm1);
    double scale = 1.0;  // r^(k-1)
    for (int i = 1; i < k; ++i) scale *= r;
    fk = scale * r * gk;
    fkm1 = scale * gkm1;
  } else {
    fk = diskAntiderivative(k, x, r);
    fkm1 = diskAntiderivative(k - 1, x, r);
  }
  if (r > 1e-6) {
    dfkdr = (k * fk - x * fkm1) / r;
  } else {
    dfkdr = x > 0 ? (k == 2 ? r / 4 : (k == 3 ? r * x / 4 : 0.0)) : 0.0;
  }
}

inline EdgeSpreadGradient exactEdgeSpreadGradient(double s, double r, double a, double b, double c) {
  EdgeSpreadGradient g;
  const double support = r + a + (b + c);
  if (s >= support) {
    g.value = 1;
    return g;
  }
  if (s <= -support) return g;
  std::array<double, 3> w{};
  int n = 0, aIndex = -1;
  if (a > kMinBoxHalfWidthPx) {
    aIndex = n;
    w[n++] = a;
  }
  if (b > kMinBoxHalfWidthPx) w[n++] = b;
  if (c > kMinBoxHalfWidthPx) w[n++] = c;
  double sum = 0, sumS = 0, sumR = 0, sumA = 0;
  for (int mask = 0; mask < (1 << n); ++mask) {
    double x = s, sign = 1, signA = 1;
    for (int i = 0; i < n; ++i) {
      if (mask & (1 << i)) {
        x -= w[i];
        sign = -sign;
        if (i == aIndex) signA = -1;
      } else {
        x += w[i];
      }
    }
    double fk, fkm1, dfdr;
    diskAntiderivativePair(n, x, r, fk, fkm1, dfdr);
    sum += sign * fk;
    sumS += sign * fkm1;
    sumR += sign * dfdr;
    sumA += sign * signA * fkm1;
  }
  double denom = 1;
  for (int i = 0; i < n; ++i) denom *= 2 * w[i];
  g.value = sum / denom;
  g.dS = sumS / denom;
  g.dR = sumR / denom;
  if (aIndex >= 0) g.dA = sumA / denom - g.value / a;
  return g;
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

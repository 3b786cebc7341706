#include "estimation/mtf.h"

#include <cmath>
#include <limits>
#include <numbers>

namespace blurmatch::estimation {
namespace {



double sinc(double x) {
  if (std::abs(x) < 1e-8) return 1.0;
  return std::sin(std::numbers::pi * x) / (std::numbers::pi * x);
}

// 2 J1(x) / x, the uniform disk's OTF.
double jinc(double x) {
  if (std::abs(x) < 1e-6) return 1.0 - x * x / 8.0;
  return 2.0 * std::cyl_bessel_j(1.0, x) / x;
}

double mtf50Of(PsfFamily family, double r, double l, double theta, double sigma, double phi) {
  // The first crossing of 0.5: stepped from 0 (the MTF falls from 1), then bisected.
  double lo = 0, hi = 0;
  const double step = 1.0 / 64;
  for (double f = step; f <= 1.0 + 1e-12; f += step) {
    if (psfMtf(family, r, l, theta, sigma, phi, f) <= 0.5) {
      hi = f;
      lo = f - step;
      break;
    }
  }
  if (hi == 0) return std::numeric_limits<double>::quiet_NaN();
  // Regula falsi with the Illinois rule on [lo, hi] (MTF - 0.5 falls through
  // 0 there, smoothly): to 1e-13 cycles/px in a few evaluations, where
  // bisection took 40.
  double fLo = psfMtf(family, r, l, theta, sigma, phi, lo) - 0.5, fHi = psfMtf(family, r, l, theta, sigma, phi, hi) - 0.5;
  int side = 0;
  double x = 0.5 * (lo + hi);
  for (int k = 0; k < 60 && hi - lo > 1e-13; ++k) {
    x = fLo != fHi ? (lo * fHi - hi * fLo) / (fHi - fLo) : 0.5 * (lo + hi);
    if (!(x > lo && x < hi)) x = 0.5 * (lo + hi);
    const double fx = psfMtf(family, r, l, theta, sigma, phi, x) - 0.5;
    if (fx == 0) return x;
    if (fx > 0) {
      lo = x, fLo = fx;
      if (side == 1) fHi *= 0.5;
      side = 1;
    } else {
      hi = x, fHi = fx;
      if (side == -1) fLo *= 0.5;
      side = -1;
    }
    if (std::abs(fx) < 1e-14) break;
  }
  return x;
}

}  // namespace

double psfMtf(PsfFamily family, double r, double l, double theta, double sigma, double phi, double f) {
  double disk = 1, motion = 1;
  if (family == PsfFamily::kPaper) {
    const double a = (r + l) * std::cos(phi - theta), b = r * std::sin(phi - theta);
    disk = jinc(2.0 * std::numbers::pi * f * std::sqrt(a * a + b * b));
  } else {
    disk = jinc(2.0 * std::numbers::pi * r * f);
    motion = sinc(2.0 * l * f * std::cos(phi - theta));
  }
  const double pixel = sinc(f * std::cos(phi)) * sinc(f * std::sin(phi));
  const double gauss = std::exp(-2.0 * std::numbers::pi * std::numbers::pi * sigma * sigma * f * f);
  return std::abs(disk * motion * pixel) * gauss;
}

Mtf50 psfMtf50(PsfFamily family, const PsfEstimate& psf, double sigma, double phi) {
  Mtf50 out;
  out.normalRad = phi;
  out.cyclesPerPx = mtf50Of(family, psf.rPx, psf.lPx, psf.thetaRad, sigma, phi);
  out.sd = std::numeric_limits<double>::quiet_NaN();
  if (!psf.covValid || !std::isfinite(out.cyclesPerPx)) return out;
  // The gradient by implicit differentiation of MTF(f50(x), x) = 0.5:
  // d f50 / d x = -(dMTF/dx) / (dMTF/df), each by central differences.
  const double f = out.cyclesPerPx, x[3] = {psf.rPx, psf.lPx, psf.thetaRad};
  auto m = [&](const double* y, double at) { return psfMtf(family, y[0], y[1], y[2], sigma, phi, at); };
  const double h = 1e-6;
  const double slope = (m(x, f + h) - m(x, f - h)) / (2 * h);
  if (!(slope < 0)) return out;
  double g[3];
  for (int i = 0; i < 3; ++i) {
    double a[3] = {x[0], x[1], x[2]}, b[3] = {x[0], x[1], x[2]};
    a[i] += h;
    b[i] -= h;
    double width = 2 * h;
    if (i < 2 && b[i] < 0) b[i] = x[i], width = h;  // one-sided at r = 0 and l = 0
    g[i] = -((m(a, f) - m(b, f)) / width) / slope;
  }
  double var = 0;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) var += g[i] * psf.cov[i][j] * g[j];
  out.sd = std::sqrt(std::max(0.0, var));
  return out;
}

}  // namespace blurmatch::estimation

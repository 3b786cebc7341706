#include "hw_sim/psf_kernel.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

namespace blurmatch::hwsim {
namespace {

// Integral of sqrt(r^2 - X^2) from 0 to X (X clamped to [-r, r]).
double chordPrimitive(double X, double r) {
  X = std::clamp(X, -r, r);
  const double h = std::sqrt(std::max(0.0, r * r - X * X));
  return 0.5 * (X * h + r * r * std::asin(X / r));
}

// Area of the disk (radius r, centre 0) within {X >= x, Y >= y}.
double quadrantArea(double x, double y, double r) {
  if (y >= r) return 0.0;
  const double lo = std::max(x, -r);
  if (lo >= r) return 0.0;
  auto integral = [r](double a, double b) { return a < b ? chordPrimitive(b, r) - chordPrimitive(a, r) : 0.0; };
  if (y <= -r) return 2.0 * integral(lo, r);
  const double w = std::sqrt(r * r - y * y);
  double area = 0.0;
  // |X| < w: the disk spans [-h, h] with h > |y|, so the part above y has length h - y.
  const double a = std::max(lo, -w);
  if (a < w) area += integral(a, w) - y * (w - a);
  if (y < 0.0) {
    // w <= |X| <= r: h <= -y, the whole chord (2h) lies above y.
    area += 2.0 * integral(std::max(lo, -r), -w);
    area += 2.0 * integral(std::max(lo, w), r);
  }
  return area;
}

// Length of the segment p0 -> p1 inside the box [x1, x2] x [y1, y2] (Liang-Barsky).
double segmentLengthInBox(double p0x, double p0y, double p1x, double p1y, double x1, double x2, double y1,
                          double y2) {
  double t0 = 0.0, t1 = 1.0;
  const double dx = p1x - p0x, dy = p1y - p0y;
  const double p[4] = {-dx, dx, -dy, dy};
  const double q[4] = {p0x - x1, x2 - p0x, p0y - y1, y2 - p0y};
  for (int i = 0; i < 4; ++i) {
    if (p[i] == 0.0) {
      if (q[i] < 0.0) return 0.0;
      continue;
    }
    const double t = q[i] / p[i];
    if (p[i] < 0.0)
      t0 = std::max(t0, t);
    else
      t1 = std::min(t1, t);
    if (t0 > t1) return 0.0;
  }
  return (t1 - t0) * std::hypot(dx, dy);
}

double normalCdf(double x) { return 0.5 * std::erfc(-x / std::numbers::sqrt2); }

}  // namespace

double diskRectArea(double r, double x1, double x2, double y1, double y2) {
  if (r <= 0.0) return 0.0;
  const double a = quadrantArea(x1, y1, r) - quadrantArea(x2, y1, r) - quadrantArea(x1, y2, r) +
                   quadrantArea(x2, y2, r);
  return std::max(0.0, a);
}

Expected<FinePsf> buildFinePsf(const PsfShape& shape, int S) {
  auto bad = [](const char* what, double v) {
    return invalidArgument(std::string("PSF ") + what + " must be finite and >= 0 (got " + std::to_string(v) + ")");
  };
  if (!(shape.rPx >= 0.0) || !std::isfinite(shape.rPx)) return bad("r_px", shape.rPx);
  if (!(shape.lPx >= 0.0) || !std::isfinite(shape.lPx)) return bad("l_px", shape.lPx);
  if (!(shape.gaussianSigmaPx >= 0.0) || !std::isfinite(shape.gaussianSigmaPx))
    return bad("gaussian sigma_px", shape.gaussianSigmaPx);
  if (!std::isfinite(shape.thetaRad)) return invalidArgument("PSF theta_rad must be finite");
  if (S < 1) return invalidArgument("samples per pixel must be >= 1");

  const double rC = shape.rPx * S, lC = shape.lPx * S, sigmaC = shape.gaussianSigmaPx * S;
  const int gaussHalf = sigmaC > 0.0 ? static_cast<int>(std::ceil(4.0 * sigmaC)) : 0;
  const int half = static_cast<int>(std::ceil(rC + lC)) + 1 + gaussHalf;
  if (2 * half + 1 > 4096)
    return invalidArgument("PSF too large for the fine grid (r + l + 4 sigma = " +
                           std::to_string((rC + lC + 4 * sigmaC) / S) + " px at " + std::to_string(S) +
                           " samples per px)");
  const int n = 2 * half + 1;
  FinePsf psf;
  psf.samplesPerPx = S;
  psf.half = half;
  psf.mass.assign(static_cast<size_t>(n) * n, 0.0);
  auto cell = [&](int dx, int dy) -> double& { return psf.mass[static_cast<size_t>((dy + half) * n + dx + half)]; };
  const double ux = std::cos(shape.thetaRad), uy = std::sin(shape.thetaRad);

  if (rC == 0.0 && lC == 0.0) {
    cell(0, 0) = 1.0;
  } else if (rC == 0.0) {
    // A pure segment: each cell holds the fraction of its length inside the cell.
    const double ax = -lC * ux, ay = -lC * uy, bx = lC * ux, by = lC * uy;
    const int x0 = static_cast<int>(std::floor(std::min(ax, bx))) - 1, x1 = static_cast<int>(std::ceil(std::max(ax, bx))) + 1;
    const int y0 = static_cast<int>(std::floor(std::min(ay, by))) - 1, y1 = static_cast<int>(std::ceil(std::max(ay, by))) + 1;
    for (int dy = std::max(y0, -half); dy <= std::min(y1, half); ++dy)
      for (int dx = std::max(x0, -half); dx <= std::min(x1, half); ++dx)
        cell(dx, dy) += segmentLengthInBox(ax, ay, bx, by, dx - 0.5, dx + 0.5, dy - 0.5, dy + 0.5) / (2.0 * lC);
  } else {
    // The disk swept along the segment: N positions at most half a cell apart.
    const int positions = lC > 0.0 ? std::max(2, static_cast<int>(std::ceil(4.0 * lC))) : 1;
    const double diskArea = std::numbers::pi * rC * rC;
    const double weight = 1.0 / (diskArea * positions);
    const double r2 = rC * rC;
    for (int k = 0; k < positions; ++k) {
      const double t = positions == 1 ? 0.0 : -lC + (k + 0.5) * (2.0 * lC / positions);
      const double cx = t * ux, cy = t * uy;
      const int x0 = static_cast<int>(std::floor(cx - rC - 0.5)), x1 = static_cast<int>(std::ceil(cx + rC + 0.5));
      const int y0 = static_cast<int>(std::floor(cy - rC - 0.5)), y1 = static_cast<int>(std::ceil(cy + rC + 0.5));
      for (int dy = std::max(y0, -half); dy <= std::min(y1, half); ++dy) {
        const double ylo = dy - 0.5 - cy, yhi = dy + 0.5 - cy;
        const double yNear = ylo > 0 ? ylo : (yhi < 0 ? yhi : 0.0);
        const double yFar = std::max(std::abs(ylo), std::abs(yhi));
        for (int dx = std::max(x0, -half); dx <= std::min(x1, half); ++dx) {
          const double xlo = dx - 0.5 - cx, xhi = dx + 0.5 - cx;
          const double xNear = xlo > 0 ? xlo : (xhi < 0 ? xhi : 0.0);
          if (xNear * xNear + yNear * yNear >= r2) continue;
          const double xFar = std::max(std::abs(xlo), std::abs(xhi));
          const double area = (xFar * xFar + yFar * yFar <= r2) ? 1.0 : diskRectArea(rC, xlo, xhi, ylo, yhi);
          cell(dx, dy) += area * weight;
        }
      }
    }
  }

  if (gaussHalf > 0) {
    std::vector<double> g(static_cast<size_t>(2 * gaussHalf + 1));
    double gs = 0.0;
    for (int k = -gaussHalf; k <= gaussHalf; ++k) {
      g[static_cast<size_t>(k + gaussHalf)] = normalCdf((k + 0.5) / sigmaC) - normalCdf((k - 0.5) / sigmaC);
      gs += g[static_cast<size_t>(k + gaussHalf)];
    }
    for (double& v : g) v /= gs;
    std::vector<double> tmp(psf.mass.size(), 0.0);
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        double s = 0.0;
        for (int k = -gaussHalf; k <= gaussHalf; ++k) {
          const int xx = x - k;
          if (xx >= 0 && xx < n) s += g[static_cast<size_t>(k + gaussHalf)] * psf.mass[static_cast<size_t>(y * n + xx)];
        }
        tmp[static_cast<size_t>(y * n + x)] = s;
      }
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        double s = 0.0;
        for (int k = -gaussHalf; k <= gaussHalf; ++k) {
          const int yy = y - k;
          if (yy >= 0 && yy < n) s += g[static_cast<size_t>(k + gaussHalf)] * tmp[static_cast<size_t>(yy * n + x)];
        }
        psf.mass[static_cast<size_t>(y * n + x)] = s;
      }
  }

  double total = 0.0;
  for (double v : psf.mass) total += v;
  if (!(total > 0.0)) return internalError("PSF kernel has no mass");
  for (double& v : psf.mass) v /= total;
  return psf;
}

ApertureKernel makeApertureKernel(const FinePsf& psf) {
  const int S = psf.samplesPerPx, h = psf.half, n = 2 * h + 1;
  ApertureKernel k;
  k.samplesPerPx = S;
  k.radius = (h + S - 1 + S - 1) / S;  // ceil((h + S - 1) / S)
  const int R = k.radius;
  k.stride = 2 * S * R + S;
  const int m = k.stride;
  // K'(d) = (1/S^2) sum_{e in [0,S)^2} P(d + e), for d in [-S R - S + 1, S R];
  // flipped(i) = K'(-i), stored at index i + S R, i in [-S R, S R + S - 1].
  // First the box sum along x, then along y.
  auto P = [&](int dx, int dy) -> double {
    if (dx < -h || dx > h || dy < -h || dy > h) return 0.0;
    return psf.mass[static_cast<size_t>((dy + h) * n + dx + h)];
  };
  const int lo = -S * R - S + 1, hi = S * R;  // range of d
  const int span = hi - lo + 1;                // == m
  std::vector<double> boxX(static_cast<size_t>(span) * (2 * h + 1), 0.0);
  for (int dy = -h; dy <= h; ++dy)
    for (int d = lo; d <= hi; ++d) {
      double s = 0.0;
      for (int e = 0; e < S; ++e) s += P(d + e, dy);
      boxX[static_cast<size_t>((dy + h) * span + (d - lo))] = s;
    }
  k.flipped.assign(static_cast<size_t>(m) * m, 0.0f);
  std::vector<double> kprime(static_cast<size_t>(span) * span, 0.0);
  const double norm = 1.0 / (S * S);
  for (int dyk = lo; dyk <= hi; ++dyk)
    for (int dxk = lo; dxk <= hi; ++dxk) {
      double s = 0.0;
      for (int e = 0; e < S; ++e) {
        const int yy = dyk + e;
        if (yy < -h || yy > h) continue;
        s += boxX[static_cast<size_t>((yy + h) * span + (dxk - lo))];
      }
      s *= norm;
      kprime[static_cast<size_t>((dyk - lo) * span + (dxk - lo))] = s;
      // flipped index i = -d; stored at i + S R.
      const int iy = -dyk + S * R, ix = -dxk + S * R;
      k.flipped[static_cast<size_t>(iy * m + ix)] = static_cast<float>(s);
    }
  k.pixel.assign(static_cast<size_t>((2 * R + 1) * (2 * R + 1)), 0.0);
  double total = 0.0;
  for (int Dy = -R; Dy <= R; ++Dy)
    for (int Dx = -R; Dx <= R; ++Dx) {
      double s = 0.0;
      for (int ay = 0; ay < S; ++ay)
        for (int ax = 0; ax < S; ++ax) {
          const int dy = S * Dy - ay, dx = S * Dx - ax;
          if (dy < lo || dy > hi || dx < lo || dx > hi) continue;
          s += kprime[static_cast<size_t>((dy - lo) * span + (dx - lo))];
        }
      k.pixel[static_cast<size_t>((Dy + R) * (2 * R + 1) + Dx + R)] = s;
      total += s;
    }
  for (double& v : k.pixel) v /= total;
  return k;
}

void addAccumulator(const std::vector<double>& acc, int ax0, int ay0, int aw, int ah, cv::Mat& out) {
  for (int y = std::max(0, ay0); y < std::min(out.rows, ay0 + ah); ++y) {
    double* o = out.ptr<double>(y);
    const double* a = &acc[static_cast<size_t>((y - ay0) * aw)];
    for (int x = std::max(0, ax0); x < std::min(out.cols, ax0 + aw); ++x) o[x] += a[x - ax0];
  }
}

}  // namespace blurmatch::hwsim

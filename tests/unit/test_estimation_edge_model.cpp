// The closed-form ESFs of estimation/edge_model.h against brute-force numerical
// integration (no estimator code on the reference side).
#include "estimation/edge_model.h"
#include "estimation/edge_samples.h"
#include "estimation/esf_table.h"
#include "estimation/psf_fit.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <tuple>

#include <ceres/jet.h>
#include <gtest/gtest.h>

namespace blurmatch::estimation {
namespace {

// The disk's edge CDF by direct area integration: the fraction of the disk of
// radius r left of the line x' = x (midpoint rule in the other coordinate).
double diskCdfNumeric(double x, double r) {
  if (x <= -r) return 0;
  if (x >= r) return 1;
  const int n = 20000;
  double sum = 0;
  for (int i = 0; i < n; ++i) {
    const double t = -r + (x + r) * (i + 0.5) / n;
    sum += 2 * std::sqrt(r * r - t * t);
  }
  return sum * (x + r) / n / (M_PI * r * r);
}

TEST(EdgeModel, DiskCdfMatchesAreaIntegration) {
  for (double r : {0.5, 1.0, 3.7})
    for (double x = -4; x <= 4; x += 0.3) EXPECT_NEAR(diskAntiderivative(0, x, r), diskCdfNumeric(x, r), 1e-6) << r << " " << x;
}

TEST(EdgeModel, AntiderivativesIntegrateTheLowerOrder) {
  for (double r : {0.7, 2.5}) {
    for (int k = 1; k <= 3; ++k) {
      const double h = 1e-4;
      double acc = 0;
      for (double x = -r; x < r + 2; x += h) {
        acc += 0.5 * h * (diskAntiderivative(k - 1, x, r) + diskAntiderivative(k - 1, x + h, r));
        ASSERT_NEAR(acc, diskAntiderivative(k, x + h, r), 1e-7) << "k=" << k << " x=" << x;
      }
    }
  }
}

// The ESF of disk * segment * pixel by Monte Carlo over the PSF itself: the
// fraction of PSF samples (disk point + segment point + pixel point) whose
// projection on the normal falls below s.
TEST(EdgeModel, ExactSpreadMatchesMonteCarloOfThePsf) {
  std::mt19937 rng(0);
  std::uniform_real_distribution<double> u01(0, 1);
  const double r = 1.6, l = 1.2, theta = 0.5;
  for (double phi : {0.0, 0.3, 1.1, 2.0}) {
    const double a = l * std::abs(std::cos(phi - theta)), b = 0.5 * std::abs(std::cos(phi)), c = 0.5 * std::abs(std::sin(phi));
    const int n = 400000;
    std::vector<double> proj(n);
    for (int i = 0; i < n; ++i) {
      const double rr = r * std::sqrt(u01(rng)), aa = 2 * M_PI * u01(rng);
      const double m = (2 * u01(rng) - 1) * l;
      const double px = u01(rng) - 0.5, py = u01(rng) - 0.5;
      const double x = rr * std::cos(aa) + m * std::cos(theta) + px, y = rr * std::sin(aa) + m * std::sin(theta) + py;
      proj[i] = x * std::cos(phi) + y * std::sin(phi);
    }
    std::sort(proj.begin(), proj.end());
    for (double s = -4; s <= 4; s += 0.5) {
      const double mc = static_cast<double>(std::lower_bound(proj.begin(), proj.end(), s) - proj.begin()) / n;
      EXPECT_NEAR(exactEdgeSpread(s, r, a, b, c), mc, 3e-3) << "phi=" << phi << " s=" << s;
    }
  }
}

TEST(EdgeModel, ExactSpreadIsSymmetricAndHandlesZeroWidths) {
  for (double s = -3; s <= 3; s += 0.25) {
    EXPECT_NEAR(exactEdgeSpread(s, 1.3, 0.8, 0.4, 0.3) + exactEdgeSpread(-s, 1.3, 0.8, 0.4, 0.3), 1.0, 1e-9);
    // No motion, axis-aligned pixel: disk CDF convolved with one unit box.
    const double box = (diskAntiderivative(1, s + 0.5, 1.3) - diskAntiderivative(1, s - 0.5, 1.3));
    EXPECT_NEAR(exactEdgeSpread(s, 1.3, 0.0, 0.5, 0.0), box, 1e-9);
    // r = 0: a pure box of half-width 0.5 (pixel) gives a linear ramp.
    EXPECT_NEAR(exactEdgeSpread(s, 0.0, 0.0, 0.5, 0.0), std::clamp(s + 0.5, 0.0, 1.0), 1e-9);
  }
}

TEST(EdgeModel, PaperPolarRadiusOnTheAxes) {
  EXPECT_NEAR(paperPolarRadius(0.3, 2.0, 1.5, 0.3), 3.5, 1e-12);
  EXPECT_NEAR(paperPolarRadius(0.3 + M_PI / 2, 2.0, 1.5, 0.3), 2.0, 1e-12);
  EXPECT_NEAR(paperEdgeSpread(0.0, 2.0), 0.5, 1e-12);
  EXPECT_EQ(paperEdgeSpread(-2.5, 2.0), 0.0);
}

// The grid search's branch-free Eq. 7 against the templated one, across and beyond the edge.
TEST(EdgeModel, BranchFreePaperSpreadMatches) {
  for (double d : {0.6, 1.0, 2.7, 9.0})
    for (double s = -1.5 * d; s <= 1.5 * d; s += d / 97.0)
      EXPECT_NEAR(paperEdgeSpreadValue(s, d), paperEdgeSpread(s, d), 1e-14) << "s " << s << " d " << d;
}

}  // namespace
}  // namespace blurmatch::estimation

namespace blurmatch::estimation {
namespace {

// The analytic derivatives used by the fits against central differences of the
// templated (Jet-ready) ESF.
TEST(EdgeModel, AnalyticGradientMatchesFiniteDifferences) {
  const double h = 1e-6;
  for (double r : {0.4, 2.2})
    for (double a : {0.0, 0.6, 2.5})
      for (double s = -4; s <= 4; s += 0.45) {
        const double b = 0.45, c = 0.2;
        const EdgeSpreadGradient g = exactEdgeSpreadGradient(s, r, a, b, c);
        EXPECT_NEAR(g.value, exactEdgeSpread(s, r, a, b, c), 1e-12);
        EXPECT_NEAR(g.dS, (exactEdgeSpread(s + h, r, a, b, c) - exactEdgeSpread(s - h, r, a, b, c)) / (2 * h), 1e-5);
        EXPECT_NEAR(g.dR, (exactEdgeSpread(s, r + h, a, b, c) - exactEdgeSpread(s, r - h, a, b, c)) / (2 * h), 1e-5);
        if (a > 0)
          EXPECT_NEAR(g.dA, (exactEdgeSpread(s, r, a + h, b, c) - exactEdgeSpread(s, r, a - h, b, c)) / (2 * h), 1e-5);
      }
}

// The branch-free arcsine of the vectorised corner sums against std::asin,
// densely over [-1, 1] and at the ends of its two ranges.
TEST(EdgeModel, BranchFreeArcsineWithinTwoUlp) {
  double worst = 0;
  auto check = [&](double x) {
    const double ref = std::asin(x), got = detail::asinBranchFree(x);
    const double ulp = std::abs(std::nextafter(ref, 2.0 * ref + 1.0) - ref);
    worst = std::max(worst, std::abs(got - ref) / std::max(ulp, std::numeric_limits<double>::denorm_min()));
  };
  for (int i = -400000; i <= 400000; ++i) check(i / 400000.0);
  for (double x : {0.0, 1e-300, 1e-8, 0.5, std::nextafter(0.5, 1.0), std::nextafter(0.5, 0.0), 0.975,
                   std::nextafter(1.0, 0.0), 1.0})
    check(x), check(-x);
  std::printf("branch-free asin: worst %.2f ulp\n", worst);
  EXPECT_LE(worst, 2.0);
}

// The closed-form gradient (vectorised corner sums) against the templated ESF
// differentiated by Jets (on the disk's rim, against the sums corner by
// corner), over random PSFs and edge directions: boxes of every width down to
// the smallest kept, none, one or all three active, and the value-only variant.
TEST(EdgeModel, ClosedFormGradientMatchesJets) {
  using J = ceres::Jet<double, 3>;
  std::mt19937 rng(20261216);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  int compared = 0;
  for (int trial = 0; trial < 20000; ++trial) {
    const double r = trial % 17 == 0 ? 0.0 : 5.0 * u01(rng);
    const double a = trial % 5 == 0 ? 0.0 : (trial % 11 == 0 ? 2e-3 * u01(rng) : 4.0 * u01(rng));
    const bool box = trial % 13 != 0;  // without the pixel box: no box at all when a = 0
    const double phi = trial % 7 == 0 ? 1e-3 * u01(rng) : M_PI * u01(rng);
    const double b = box ? 0.5 * std::abs(std::cos(phi)) : 0.0, c = box ? 0.5 * std::abs(std::sin(phi)) : 0.0;
    const double support = r + a + b + c;
    double s = (2.0 * u01(rng) - 1.0) * 1.1 * support;
    const bool rim = trial % 3 == 0;
    if (rim) {
      // A corner on the disk's rim (to roundoff): s = +-r - (+-a +-b +-c).
      const int m = static_cast<int>(16 * u01(rng));
      s = ((m & 8) ? -r : r) - ((m & 1) ? a : -a) - ((m & 2) ? b : -b) - ((m & 4) ? c : -c);
    }
    const EdgeSpreadGradient g = exactEdgeSpreadGradient(s, r, a, b, c);
    // The two variants compile apart (fused multiply-adds where each has them), and the
    // corners' sum cancels by up to 1 / (8 a b c) for narrow boxes: as close as the Jets below.
    EXPECT_NEAR(exactEdgeSpreadValue(s, r, a, b, c), g.value, 1e-9);
    const std::string where = "s " + std::to_string(s) + " r " + std::to_string(r) + " a " + std::to_string(a) +
                              " b " + std::to_string(b) + " c " + std::to_string(c);
    EXPECT_NEAR(g.value, exactEdgeSpread(s, r, a, b, c), 1e-9) << where;
    double dS, dR, dA;
    double tol;
    if (!rim) {
      // The Jets (a below kMinBoxHalfWidthPx is dropped by both).
      const J e = exactEdgeSpread(J(s, 0), r > 0 ? J(r, 1) : J(0.0), J(a, 2), b, c);
      dS = e.v[0], dR = e.v[1], dA = e.v[2], tol = 1e-9;
    } else {
      // On a rim the Jets differentiate sqrt(1 - u^2) where its slope is
      // infinite and lose their digits: the corner sums one corner at a time
      // from diskAntiderivative (dF_k/ds = F_(k-1), dF_k/dr = (k F_k - x F_(k-1)) / r).
      const double w[3] = {a, b, c};
      int n = 0;
      double active[3];
      int aIndex = -1;
      for (int i = 0; i < 3; ++i)
        if (w[i] > kMinBoxHalfWidthPx) {
          if (i == 0) aIndex = n;
          active[n++] = w[i];
        }
      if (n == 0 || r < 1e-6) continue;  // the disk's CDF alone or a point disk: kinks on the rim
      double f = 0, fS = 0, fR = 0, fA = 0, denom = 1;
      for (int mask = 0; mask < (1 << n); ++mask) {
        double x = s, sign = 1, signA = 1;
        for (int i = 0; i < n; ++i) {
          const bool minus = (mask >> i) & 1;
          x += minus ? -active[i] : active[i];
          if (minus) sign = -sign;
          if (minus && i == aIndex) signA = -1;
        }
        const double fk = diskAntiderivative(n, x, r), fkm1 = diskAntiderivative(n - 1, x, r);
        f += sign * fk, fS += sign * fkm1, fR += sign * (n * fk - x * fkm1) / r, fA += sign * signA * fkm1;
      }
      for (int i = 0; i < n; ++i) denom *= 2 * active[i];
      EXPECT_NEAR(g.value, f / denom, 1e-9) << where;
      dS = fS / denom, dR = fR / denom, dA = aIndex >= 0 ? fA / denom - (f / denom) / a : 0.0;
      tol = 1e-9;
    }
    EXPECT_NEAR(g.dS, dS, tol * (1 + std::abs(dS))) << where;
    if (r > 1e-6) EXPECT_NEAR(g.dR, dR, tol * (1 + std::abs(dR))) << where;
    // dA = sum / denom - E / a loses digits as 1 / a.
    if (a > kMinBoxHalfWidthPx) EXPECT_NEAR(g.dA, dA, 1e3 * tol * (1 + std::abs(dA))) << where;
    ++compared;
  }
  EXPECT_GT(compared, 19000);
}

// The tabulated ESF of the corner fits against the closed form, over PSFs and
// edge directions like the ones the fits meet (axis-aligned sides included,
// where one pixel box is nearly zero wide).
// The widened box has the variance of the curved edge's normal displacement
// (x along the motion, uniform, and u the disk's tangential part:
// x cos + k ((x sin)^2 / 2 + u x sin), the disk's own k u^2 / 2 aside), and
// its derivatives are those of finite differences.
// The joint fit's ESF over a block of samples (the corners one after
// another, the samples in the vector lanes) gives the numbers of the ESF
// sample by sample: for one, two and three boxes, r from 0 to 6 px, samples
// inside and beyond the support, at its ends, and NaN. The same expression,
// each sample's sums in the same order; where the compiler fuses a multiply
// and an add in one loop and not in the other, the last bits of the corners'
// terms may differ (in the estimator the Fig. 6 session's estimates came out
// identical).
TEST(EdgeModel, BlockOfSamplesIsTheSpreadSampleBySample) {
  std::mt19937 rng(20261224);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  int compared = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const double r = trial % 10 == 0 ? 0.0 : (trial % 10 == 1 ? 1e-7 : 6.0 * u(rng));
    const double a = trial % 3 == 0 ? 0.0 : 4.0 * u(rng);
    const double phi = trial % 7 == 0 ? 0.0 : 2 * M_PI * u(rng);
    const detail::EsfBoxes boxes(a, 0.5 * std::abs(std::cos(phi)), 0.5 * std::abs(std::sin(phi)));
    if (boxes.n == 0) continue;
    const double support = r + boxes.support, shift = 4.0 * u(rng) - 2.0;
    const size_t count = 1 + static_cast<size_t>(u(rng) * (kEsfBlock - 1));
    std::vector<double> s(count);
    for (size_t k = 0; k < count; ++k) s[k] = shift + (2.6 * u(rng) - 1.3) * support;
    s[0] = shift + support, s[count - 1] = shift - support;  // (the ends themselves)
    if (trial % 11 == 0) s[count / 2] = std::nan("");
    double value[kEsfBlock], dS[kEsfBlock], dR[kEsfBlock], dA[kEsfBlock];
    exactEdgeSpreadBlock(s.data(), count, shift, r, boxes, value, dS, dR, dA);
    for (size_t k = 0; k < count; ++k) {
      const EdgeSpreadGradient g = exactEdgeSpreadBoxes<true>(s[k] - shift, r, boxes);
      auto same = [](double x, double y) {
        // (the corners' terms reach (r + a + b + c)^3 / 6 and cancel to E: a few of their ulps)
        return (std::isnan(x) && std::isnan(y)) || std::abs(x - y) <= 1e-12 * std::max(1.0, std::abs(y));
      };
      ASSERT_TRUE(same(value[k], g.value)) << trial << " " << k << ": " << value[k] << " " << g.value;
      ASSERT_TRUE(same(dS[k], g.dS)) << trial << " " << k;
      ASSERT_TRUE(same(dR[k], g.dR)) << trial << " " << k;
      ASSERT_TRUE(same(dA[k], g.dA)) << trial << " " << k;
      ++compared;
    }
  }
  EXPECT_GT(compared, 5000);
}

TEST(EdgeModel, CurvedEdgeMotionBoxHasTheDisplacementsVariance) {
  const double k = 1.0 / 35.0;
  for (double r : {0.0, 1.0, 4.5}) {
    // E[u^2] over the disk's tangential marginal (density ~ sqrt(r^2 - u^2)), by a midpoint sum.
    double mass = 0, second = 0;
    for (int i = 0; i < 20000 && r > 0; ++i) {
      const double u = -r + (i + 0.5) * 2.0 * r / 20000, w = std::sqrt(r * r - u * u);
      mass += w, second += w * u * u;
    }
    const double u2 = r > 0 ? second / mass : 0.0;
    for (double l : {0.5, 2.0, 4.5})
      for (double theta : {0.0, 0.3, 1.2, 1.5707963, 2.6})
        for (double phi : {0.1, 1.0, 2.2, -2.9}) {
          const double mx = l * std::cos(theta), my = l * std::sin(theta);
          const double cp = std::cos(phi), sp = std::sin(phi);
          const auto box = curvedEdgeMotionBox(mx, my, cp, sp, k * k, r);
          // Var = Var_x(x cos + k (x sin)^2 / 2) + E_x[(k x sin)^2] E[u^2], by a fine midpoint sum.
          const int n = 200000;
          double m1 = 0, m2 = 0, cross = 0;
          for (int i = 0; i < n; ++i) {
            const double tau = -1.0 + (i + 0.5) * 2.0 / n;
            const double along = tau * l * std::cos(theta - phi), across = tau * l * std::sin(theta - phi);
            const double d = along + 0.5 * k * across * across;
            m1 += d / n, m2 += d * d / n, cross += k * k * across * across * u2 / n;
          }
          EXPECT_NEAR(box.halfWidth * box.halfWidth / 3.0, m2 - m1 * m1 + cross, 1e-7)
              << "r " << r << " l " << l << " theta " << theta << " phi " << phi;
          const double h = 1e-6;
          auto width = [&](double x, double y, double rr) {
            return curvedEdgeMotionBox(x, y, cp, sp, k * k, rr).halfWidth;
          };
          EXPECT_NEAR(box.dMx, (width(mx + h, my, r) - width(mx - h, my, r)) / (2 * h), 1e-6);
          EXPECT_NEAR(box.dMy, (width(mx, my + h, r) - width(mx, my - h, r)) / (2 * h), 1e-6);
          EXPECT_NEAR(box.dR, (width(mx, my, r + h) - width(mx, my, r - h)) / (2 * h), 1e-6);
        }
  }
  // A straight edge: the box of the motion's normal part.
  EXPECT_DOUBLE_EQ(curvedEdgeMotionBox(2.0, 0.0, std::cos(0.5), std::sin(0.5), 0.0, 1.0).halfWidth, 2.0 * std::cos(0.5));
}

TEST(EdgeModel, TabulatedEsfMatchesTheClosedForm) {
  std::mt19937 rng(20261213);
  std::uniform_real_distribution<double> ur(0.0, 5.0), ua(0.0, 4.5), uphi(0.0, M_PI);
  double worstValue = 0, worstSlope = 0;
  for (int trial = 0; trial < 60; ++trial) {
    double r = ur(rng), a = ua(rng), phi = uphi(rng);
    if (trial % 10 == 0) phi = 0.0005 * trial;  // sides nearly along the pixel grid
    if (trial % 7 == 0) a = 0.0;                // no motion across this side
    const double b = 0.5 * std::abs(std::cos(phi)), c = 0.5 * std::abs(std::sin(phi));
    // At the default step and at the one stage C takes (longer for wide blurs).
    for (double step : {1.0 / 64.0, EsfTable::stepFor(r, a, b, c)}) {
      const EsfTable table(r, a, b, c, step);
      const double support = r + a + b + c;
      for (double s = -support - 0.5; s <= support + 0.5; s += 0.0137) {
        const EdgeSpreadGradient g = exactEdgeSpreadGradient(s, r, a, b, c);
        double v, d;
        table.eval(s, v, d);
        worstValue = std::max(worstValue, std::abs(v - g.value));
        worstSlope = std::max(worstSlope, std::abs(d - g.dS));
      }
    }
  }
  std::printf("tabulated ESF: worst |error| %.2e of the contrast, slope %.2e per px\n", worstValue, worstSlope);
  EXPECT_LT(worstValue, 1e-6);
  EXPECT_LT(worstSlope, 1e-3);
  // Beyond the support exactly 0 and 1, flat; at the last node the last
  // interval's end; NaN in, NaN out (the lookup has no branches to catch it).
  const EsfTable table(1.2, 0.7, 0.4, 0.3);
  double v = -1, d = -1;
  table.eval(-50.0, v, d);
  EXPECT_EQ(v, 0.0);
  EXPECT_EQ(d, 0.0);
  table.eval(50.0, v, d);
  EXPECT_EQ(v, 1.0);
  EXPECT_EQ(d, 0.0);
  table.eval(std::nextafter(table.supportPx(), 0.0), v, d);
  EXPECT_NEAR(v, 1.0, 1e-9);
  table.eval(std::nan(""), v, d);
  EXPECT_TRUE(std::isnan(v));
  EXPECT_TRUE(std::isnan(d));
}

// The exact ESF convolved with a Gaussian by a fine Riemann sum (step 0.002
// sigma over +-8 sigma): the reference for the quadratures below.
double fineGaussianConvolution(double s, double r, double a, double b, double c, double sigma) {
  const double h = 0.002 * sigma;
  double sum = 0, norm = 0;
  for (double x = -8 * sigma; x <= 8 * sigma; x += h) {
    const double w = std::exp(-0.5 * x * x / (sigma * sigma));
    sum += w * exactEdgeSpreadValue(s - x, r, a, b, c);
    norm += w;
  }
  return sum / norm;
}

// A camera model's extra Gaussian: the quadrature's ESF against a fine
// Riemann sum of the exact ESF times the Gaussian (step 0.002 sigma over
// +-8 sigma), and its derivatives against finite differences. An edge blurred
// by r + a >= 1 px is within 1e-4 of the contrast, and so is a sharp one (r =
// 0.2 px, no motion, along the pixel grid) under a Gaussian of 1 px or more,
// now integrated over the edge's spread (edge_model.h): by Gauss-Hermite over
// the Gaussian alone it was 3e-3 at 1 px, 8e-3 at 1.5 px.
TEST(EdgeModel, GaussianBlurredSpreadMatchesAFineConvolution) {
  double worst = 0, worstSlope = 0, worstSharp = 0;
  for (double sigma : {0.3, 1.0, 1.5}) {
    const GaussianNodes nodes = gaussianNodes(sigma);
    ASSERT_FALSE(nodes.offsetPx.empty());
    for (const auto& [r, a, phi] : {std::tuple{1.5, 1.0, 0.3}, std::tuple{0.2, 0.0, 0.0}, std::tuple{4.0, 3.0, 1.1}}) {
      const double b = 0.5 * std::abs(std::cos(phi)), c = 0.5 * std::abs(std::sin(phi));
      for (double s = -(r + a + 1 + 4 * sigma); s <= r + a + 1 + 4 * sigma; s += 0.37) {
        const double fine = fineGaussianConvolution(s, r, a, b, c, sigma);
        const EdgeSpreadGradient g = blurredEdgeSpreadGradient(s, r, a, b, c, &nodes);
        double& w = r + a >= 1.0 ? worst : worstSharp;
        w = std::max(w, std::abs(g.value - fine));
        // Steps large enough that the panels' count of the quadrature over
        // the spread (changing at whole multiples of 2 sigma) does not fall
        // between the two sides, as in the session fit's test below.
        const double e = 1e-4;
        const double dS = (blurredEdgeSpreadGradient(s + e, r, a, b, c, &nodes).value -
                           blurredEdgeSpreadGradient(s - e, r, a, b, c, &nodes).value) / (2 * e);
        const double dR = (blurredEdgeSpreadGradient(s, r + e, a, b, c, &nodes).value -
                           blurredEdgeSpreadGradient(s, r - e, a, b, c, &nodes).value) / (2 * e);
        worstSlope = std::max({worstSlope, std::abs(dS - g.dS), std::abs(dR - g.dR)});
      }
    }
  }
  std::printf("Gaussian-blurred ESF: worst |error| %.2e of the contrast (sharp edge %.2e), derivatives %.2e\n", worst,
              worstSharp, worstSlope);
  EXPECT_LT(worst, 1e-4);
  EXPECT_LT(worstSharp, 2e-4);
  EXPECT_LT(worstSlope, 2e-2);
  EXPECT_TRUE(gaussianNodes(0.0).offsetPx.empty());
}

}  // namespace
}  // namespace blurmatch::estimation

namespace blurmatch::estimation {

// The estimator's profiles come in order of s (sortBySignedDistance), and the
// paper fits then take the pixels beyond offset +- d from running sums: the
// fit of a sorted profile is the fit of the same pixels unsorted, where every
// pixel is evaluated.
TEST(EdgeModel, PaperEdgeFitOfASortedProfileIsTheFitOfTheUnsortedOne) {
  std::mt19937 rng(20261221);
  std::uniform_real_distribution<double> us(-6.0, 6.0);
  std::normal_distribution<double> noise(0.0, 1.5);
  for (double d : {0.8, 2.0, 3.5}) {
    EdgeProfile p;
    for (int i = 0; i < 150; ++i) {
      const double s = us(rng);
      p.s.push_back(s);
      p.value.push_back(30.0 + 170.0 * paperEdgeSpreadValue(s - 0.3, d) + noise(rng));
      p.position.emplace_back(i, 0.0);
    }
    EdgeProfile sorted = p;
    sortBySignedDistance(sorted);
    ASSERT_TRUE(std::is_sorted(sorted.s.begin(), sorted.s.end()));
    for (size_t i = 0; i < sorted.s.size(); ++i)  // each pixel keeps its value and position
      EXPECT_EQ(sorted.value[i], p.value[static_cast<size_t>(sorted.position[i].x)]);
    ASSERT_FALSE(std::is_sorted(p.s.begin(), p.s.end()));
    const PaperEdgeFit a = fitPaperEdge(p, 1e-12), b = fitPaperEdge(sorted, 1e-12);
    ASSERT_TRUE(a.ok && b.ok) << d;
    EXPECT_NEAR(a.dPx, d, 0.05);
    EXPECT_NEAR(a.dPx, b.dPx, 1e-7);
    EXPECT_NEAR(a.offsetPx, b.offsetPx, 1e-7);
    EXPECT_NEAR(a.iMin, b.iMin, 1e-6);
    EXPECT_NEAR(a.iMax, b.iMax, 1e-6);
    EXPECT_NEAR(a.sse, b.sse, 1e-7 * a.sse);
  }
}

// A fit far worse than the others (as a start from a neighbour that ended in
// a local minimum) is fitted again from the grid and the better fit kept; the
// others are left as they are.
TEST(EdgeModel, AnOutlyingPaperFitIsRefittedFromTheGrid) {
  std::mt19937 rng(20261222);
  std::uniform_real_distribution<double> us(-6.0, 6.0);
  std::normal_distribution<double> noise(0.0, 1.5);
  std::vector<EdgeProfile> profiles(12);
  std::vector<PaperEdgeFit> fits;
  for (auto& p : profiles) {
    for (int i = 0; i < 120; ++i) {
      const double s = us(rng);
      p.s.push_back(s);
      p.value.push_back(30.0 + 170.0 * paperEdgeSpreadValue(s + 0.2, 1.6) + noise(rng));
    }
    sortBySignedDistance(p);
    fits.push_back(fitPaperEdge(p, 1e-10));
    ASSERT_TRUE(fits.back().ok);
  }
  const std::vector<PaperEdgeFit> good = fits;
  // Profile 5's fit: the edge 2 px off, its residual ten times the others'.
  fits[5].offsetPx += 2.0;
  fits[5].sse *= 10.0;
  std::vector<size_t> all(profiles.size());
  for (size_t j = 0; j < all.size(); ++j) all[j] = j;
  EXPECT_EQ(refitOutlyingPaperEdges(profiles, fits, all, 1e-10), 1);
  EXPECT_NEAR(fits[5].offsetPx, good[5].offsetPx, 1e-6);
  EXPECT_NEAR(fits[5].sse, good[5].sse, 1e-6 * good[5].sse);
  for (size_t j = 0; j < fits.size(); ++j)
    if (j != 5) EXPECT_EQ(fits[j].sse, good[j].sse) << j;
  // Nothing outlying: nothing refitted.
  EXPECT_EQ(refitOutlyingPaperEdges(profiles, fits, all, 1e-10), 0);
}

// collectBand visits only the pixels of each line that can be in the band:
// the pixels it returns are those of every pixel of the image tested by the
// band's definition (|q| <= hw, s = d . n - k q^2 / 2 within [sMin, sMax],
// clear of the obstacles), in its order (rows or columns across the band's
// shorter dimension, in the normal's direction). With five obstacles, most bands
// test the obstacles line by line (Obstacles::nearInto). Their s is then
// nearly sorted, and sortBySignedDistance sorts it.
TEST(EdgeModel, BandPixelsAreThoseOfTheBandsDefinition) {
  cv::Mat image(120, 160, CV_8UC1);
  for (int y = 0; y < image.rows; ++y)
    for (int x = 0; x < image.cols; ++x) image.at<uint8_t>(y, x) = static_cast<uint8_t>((x * 7 + y * 13) % 251);
  Obstacles obstacles;
  obstacles.circles.push_back({cv::Point2d(70, 55), 6.0, 0.5});
  obstacles.segments.push_back({cv::Point2d(20, 100), cv::Point2d(150, 90)});
  // More than two near a band: each row tests only those near its own span.
  obstacles.circles.push_back({cv::Point2d(40, 30), 4.0, 0.0});
  obstacles.circles.push_back({cv::Point2d(118, 62), 8.0, 0.3});
  obstacles.segments.push_back({cv::Point2d(100, 10), cv::Point2d(108, 112)});
  std::mt19937 rng(20261223);
  std::uniform_real_distribution<double> angle(0.0, 2 * M_PI), pos(30.0, 130.0), len(2.0, 40.0), u(0.0, 1.0);
  int nonEmpty = 0;
  for (int trial = 0; trial < 300; ++trial) {
    BandSpec spec;
    const double phi = trial % 25 == 0 ? 0.5 * M_PI * (trial / 25 % 4) : angle(rng);  // some along the axes
    spec.originPx = cv::Point2d(pos(rng), pos(rng) * 0.8);
    spec.normal = cv::Point2d(std::cos(phi), std::sin(phi));
    spec.curvature = trial % 3 == 0 ? 0.0 : (u(rng) - 0.3) * 0.1;
    spec.sMinPx = -len(rng) * 0.5;
    spec.sMaxPx = len(rng) * 0.5;
    spec.lateralHalfWidthPx = trial % 2 ? 1.0 + 3.0 * u(rng) : len(rng);
    spec.clearancePx = 2.0 * u(rng);
    const EdgeProfile band = collectBand(image, spec, obstacles);
    std::vector<cv::Point2d> expected;
    const cv::Point2d n = spec.normal, t(-n.y, n.x);
    const bool byColumns = (std::abs(n.x) > std::abs(n.y)) == (spec.sMaxPx - spec.sMinPx >= 2.0 * spec.lateralHalfWidthPx);
    const int lines = byColumns ? image.cols : image.rows, along = byColumns ? image.rows : image.cols;
    const bool backwards = (byColumns ? n.x : n.y) < 0;
    for (int line = 0; line < lines; ++line)
      for (int k = 0; k < along; ++k) {
        const int c = backwards ? lines - 1 - line : line;
        const int x = byColumns ? c : k, y = byColumns ? k : c;
        const cv::Point2d d(x - spec.originPx.x, y - spec.originPx.y);
        const double q = d.dot(t), sv = d.dot(n) - 0.5 * spec.curvature * q * q;
        if (std::abs(q) <= spec.lateralHalfWidthPx && sv >= spec.sMinPx && sv <= spec.sMaxPx &&
            obstacles.isClear(cv::Point2d(x, y), spec.clearancePx))
          expected.emplace_back(x, y);
      }
    ASSERT_EQ(band.position.size(), expected.size()) << trial;
    for (size_t k = 0; k < expected.size(); ++k) ASSERT_EQ(band.position[k], expected[k]) << trial;
    nonEmpty += expected.empty() ? 0 : 1;
    // Sorted, each pixel with its own value and position, in a stable order.
    EdgeProfile sorted = band;
    sortBySignedDistance(sorted);
    ASSERT_TRUE(std::is_sorted(sorted.s.begin(), sorted.s.end())) << trial;
    std::vector<size_t> order(band.s.size());
    for (size_t k = 0; k < order.size(); ++k) order[k] = k;
    std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return band.s[a] < band.s[b]; });
    for (size_t k = 0; k < order.size(); ++k) {
      ASSERT_EQ(sorted.s[k], band.s[order[k]]) << trial;
      ASSERT_EQ(sorted.value[k], band.value[order[k]]) << trial;
      ASSERT_EQ(sorted.position[k], band.position[order[k]]) << trial;
    }
  }
  EXPECT_GT(nonEmpty, 250);
}

// The session fit's extra Gaussian (the forward model's, which fits sigma):
// against the same fine sum, on blurred edges and on nearly sharp ones (r 0.1
// to 0.23 px, no motion, along the pixel grid and across it) under Gaussians
// wider than the edge, with its derivatives in s, r, a and sigma^2 against
// finite differences. A 10-point Gauss-Hermite rule over the Gaussian (the
// forward model's before) is off by 1 to 4 % of the contrast on the sharp
// edges here, which fitted sigma 3 % low; this test fails for it.
TEST(EdgeModel, SessionFitGaussianIsExactOnSharpEdges) {
  double worst = 0, worstSharp = 0, worstSlope = 0;
  for (double sigma : {0.3, 0.9, 1.34, 3.0}) {
    for (const auto& [r, a, phi] : {std::tuple{1.5, 1.0, 0.3}, std::tuple{0.23, 0.0, 0.0}, std::tuple{0.1, 0.0, 0.7},
                                    std::tuple{4.0, 3.0, 1.1}}) {
      const double b = 0.5 * std::abs(std::cos(phi)), c = 0.5 * std::abs(std::sin(phi));
      const EsfBoxes boxes(a, b, c);
      auto value = [&](double s, double rr, double aa, double sg) {
        return gaussianBlurredEdgeSpread<false>(s, rr, EsfBoxes(aa, b, c), sg).value;
      };
      for (double s = -(r + a + 1 + 4 * sigma); s <= r + a + 1 + 4 * sigma; s += 0.37) {
        const double fine = fineGaussianConvolution(s, r, a, b, c, sigma);
        const BlurredEdgeSpread g = gaussianBlurredEdgeSpread<true>(s, r, boxes, sigma);
        EXPECT_DOUBLE_EQ(g.value, value(s, r, a, sigma));
        (r + a >= 1.0 ? worst : worstSharp) = std::max(r + a >= 1.0 ? worst : worstSharp, std::abs(g.value - fine));
        // Steps large enough that the panels' count, which changes at whole
        // multiples of 2 sigma, does not fall between the two sides.
        const double e = 1e-4, v2 = sigma * sigma;
        const double dS = (value(s + e, r, a, sigma) - value(s - e, r, a, sigma)) / (2 * e);
        const double dR = (value(s, r + e, a, sigma) - value(s, r - e, a, sigma)) / (2 * e);
        const double dVar = (value(s, r, a, std::sqrt(v2 + e)) - value(s, r, a, std::sqrt(v2 - e))) / (2 * e);
        worstSlope = std::max({worstSlope, std::abs(dS - g.dS), std::abs(dR - g.dR), std::abs(dVar - g.dVar)});
        if (a > 0.1) {
          const double dA = (value(s, r, a + e, sigma) - value(s, r, a - e, sigma)) / (2 * e);
          worstSlope = std::max(worstSlope, std::abs(dA - g.dA));
        }
      }
    }
  }
  std::printf("session fit's Gaussian-blurred ESF: worst |error| %.2e of the contrast (sharp edge %.2e), "
              "derivatives %.2e\n", worst, worstSharp, worstSlope);
  EXPECT_LT(worst, 3e-5);
  EXPECT_LT(worstSharp, 2e-4);
  EXPECT_LT(worstSlope, 2e-2);
}

}  // namespace blurmatch::estimation

namespace blurmatch::estimation {
namespace {

// The estimator's extra Gaussian through its table (edge_model.h,
// GaussianBoxTable: the pixel boxes under the Gaussian tabulated, the motion's
// box by differences of the table's antiderivative, the disk by Gauss-Chebyshev
// nodes): against the fine sum above, on blurred and nearly sharp edges, under
// narrow and wide Gaussians, within 1e-6 of the contrast (the rules before it
// were within 1e-4); its derivatives in s, r and a against finite differences
// (steps within one count of Chebyshev nodes).
TEST(EdgeModel, GaussianTableSpreadMatchesAFineConvolution) {
  double worst = 0, worstSlope = 0;
  int compared = 0;
  for (double sigma : {0.3, 0.725, 1.5}) {
    for (const auto& [r, a, phi] : {std::tuple{1.5, 1.0, 0.3}, std::tuple{0.2, 0.0, 0.0}, std::tuple{0.1, 0.0, 0.7},
                                    std::tuple{4.0, 3.0, 1.1}, std::tuple{0.6, 0.02, 1.5702}}) {
      const double b = 0.5 * std::abs(std::cos(phi)), c = 0.5 * std::abs(std::sin(phi));
      const GaussianBoxTable table(b, c, sigma);
      ASSERT_FALSE(table.empty());
      auto at = [&](double s, double rr, double aa) {
        EdgeSpreadGradient g;
        gaussianBoxSpreadBlock(&s, 1, 0.0, rr, aa, table, chebyshevNodesFor(rr, sigma), &g.value, &g.dS, &g.dR, &g.dA);
        return g;
      };
      for (double s = -(r + a + 1 + 4 * sigma); s <= r + a + 1 + 4 * sigma; s += 0.37) {
        const EdgeSpreadGradient g = at(s, r, a);
        worst = std::max(worst, std::abs(g.value - fineGaussianConvolution(s, r, a, b, c, sigma)));
        ++compared;
        const double e = 1e-5;
        ASSERT_EQ(chebyshevNodesFor(r - e, sigma), chebyshevNodesFor(r + e, sigma));
        const double dS = (at(s + e, r, a).value - at(s - e, r, a).value) / (2 * e);
        const double dR = (at(s, r + e, a).value - at(s, r - e, a).value) / (2 * e);
        worstSlope = std::max({worstSlope, std::abs(dS - g.dS), std::abs(dR - g.dR)});
        if (a > kMinBoxHalfWidthPx + e) {
          const double dA = (at(s, r, a + e).value - at(s, r, a - e).value) / (2 * e);
          worstSlope = std::max(worstSlope, std::abs(dA - g.dA));
        }
      }
    }
  }
  std::printf("Gaussian table's ESF: worst |error| %.2e of the contrast at %d points, derivatives %.2e\n", worst,
              compared, worstSlope);
  EXPECT_LT(worst, 1e-6);
  EXPECT_LT(worstSlope, 1e-4);
  EXPECT_TRUE(GaussianBoxTable(0.5, 0.0, 0.0).empty());
}

}  // namespace
}  // namespace blurmatch::estimation

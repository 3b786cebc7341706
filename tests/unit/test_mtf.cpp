// The MTF of the fitted PSF (estimation/mtf.h) against a numerical MTF of
// hw_sim's own PSF (its brute-force fine-grid kernel, hw_sim/psf_kernel.h,
// which shares no code with the estimator), projected onto the edge normal and
// Fourier-transformed by direct summation, times the pixel aperture summed
// over a fine grid of the pixel.
#include <cmath>
#include <complex>
#include <numbers>

#include <gtest/gtest.h>

#include "estimation/mtf.h"
#include "hw_sim/psf_kernel.h"

namespace blurmatch::estimation {
namespace {

constexpr double kPi = std::numbers::pi;

double numericalMtf(const hwsim::FinePsf& p, double phi, double f) {
  const double nx = std::cos(phi), ny = std::sin(phi), S = p.samplesPerPx;
  std::complex<double> psf = 0;
  for (int dy = -p.half; dy <= p.half; ++dy)
    for (int dx = -p.half; dx <= p.half; ++dx) {
      const double m = p.at(dx, dy);
      if (m == 0) continue;
      psf += m * std::exp(std::complex<double>(0, -2 * kPi * f * (nx * dx + ny * dy) / S));
    }
  std::complex<double> box = 0;
  constexpr int N = 64;
  for (int j = 0; j < N; ++j)
    for (int i = 0; i < N; ++i) {
      const double u = (i + 0.5) / N - 0.5, v = (j + 0.5) / N - 0.5;
      box += std::exp(std::complex<double>(0, -2 * kPi * f * (nx * u + ny * v)));
    }
  return std::abs(psf) * std::abs(box) / (N * N);
}

double numericalMtf50(const hwsim::FinePsf& p, double phi) {
  double lo = 0, hi = 0;
  for (double f = 1.0 / 64; f <= 1.0; f += 1.0 / 64)
    if (numericalMtf(p, phi, f) <= 0.5) {
      hi = f, lo = f - 1.0 / 64;
      break;
    }
  for (int k = 0; k < 30; ++k) {
    const double mid = 0.5 * (lo + hi);
    (numericalMtf(p, phi, mid) > 0.5 ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

struct Case {
  double r, l, theta, sigma, phi;
};

TEST(Mtf, Mtf50MatchesANumericalMtfOfHwSimsPsf) {
  for (const Case& c : {Case{2.0, 0.0, 0.0, 0.0, 0.0}, Case{1.0, 2.0, 0.6, 0.0, 0.6}, Case{1.0, 2.0, 0.6, 0.0, 2.17},
                        Case{0.5, 3.0, 1.0, 0.0, 0.3}, Case{1.0, 0.5, 2.5, 1.0, 1.2}, Case{3.0, 1.5, 0.2, 0.0, 0.785},
                        Case{0.0, 0.0, 0.0, 0.0, 0.0}}) {
    SCOPED_TRACE("r " + std::to_string(c.r) + " l " + std::to_string(c.l) + " phi " + std::to_string(c.phi));
    auto fine = hwsim::buildFinePsf({c.r, c.l, c.theta, c.sigma}, 16);
    ASSERT_TRUE(fine.hasValue()) << fine.status().message();
    PsfEstimate psf;
    psf.rPx = c.r, psf.lPx = c.l, psf.thetaRad = c.theta;
    const Mtf50 m = psfMtf50(PsfFamily::kExact, psf, c.sigma, c.phi);
    const double truth = numericalMtf50(*fine, c.phi);
    EXPECT_NEAR(m.cyclesPerPx, truth, 0.004 * truth) << "numerical " << truth;
    // And the curve itself at a few frequencies.
    for (double f : {0.05, 0.1, 0.2, 0.3})
      EXPECT_NEAR(psfMtf(PsfFamily::kExact, c.r, c.l, c.theta, c.sigma, c.phi, f), numericalMtf(*fine, c.phi, f), 2e-3)
          << "f " << f;
  }
}

TEST(Mtf, ThePixelApertureAloneGivesTheSincsMtf50AndMotionOnlyActsAlongTheta) {
  PsfEstimate sharp;
  // sinc(f) = 0.5 at f = 0.6034 cy/px (an edge along the pixel grid).
  EXPECT_NEAR(psfMtf50(PsfFamily::kExact, sharp, 0, 0).cyclesPerPx, 0.60335, 1e-4);
  PsfEstimate moving;
  moving.lPx = 3.0, moving.thetaRad = 0.0;
  const double along = psfMtf50(PsfFamily::kExact, moving, 0, 0.0).cyclesPerPx;
  const double across = psfMtf50(PsfFamily::kExact, moving, 0, kPi / 2).cyclesPerPx;
  EXPECT_LT(along, 0.2);
  EXPECT_NEAR(across, 0.60335, 1e-4);
}

TEST(Mtf, TheUncertaintyIsTheCovarianceThroughTheGradient) {
  PsfEstimate psf;
  psf.rPx = 2.0, psf.lPx = 1.0, psf.thetaRad = 0.4;
  psf.covValid = true;
  psf.cov = {{{1e-4, 0, 0}, {0, 0, 0}, {0, 0, 0}}};  // sd(r) = 0.01 px only
  const Mtf50 m = psfMtf50(PsfFamily::kExact, psf, 0, 0.4);
  PsfEstimate up = psf, down = psf;
  up.rPx += 0.01, down.rPx -= 0.01;
  const double slope = (psfMtf50(PsfFamily::kExact, up, 0, 0.4).cyclesPerPx -
                        psfMtf50(PsfFamily::kExact, down, 0, 0.4).cyclesPerPx) / 0.02;
  EXPECT_NEAR(m.sd, std::abs(slope) * 0.01, 0.02 * std::abs(slope) * 0.01);
  psf.covValid = false;
  EXPECT_TRUE(std::isnan(psfMtf50(PsfFamily::kExact, psf, 0, 0.4).sd));
}

}  // namespace
}  // namespace blurmatch::estimation

// Process (B): edge-profile fits and the PSF fit, for the two PSF families.
//
// Minimiser: Levenberg-Marquardt throughout. The problems are small, dense least
// squares with a good start, where LM converges in a few iterations and needs no
// line search. The per-profile paper fits (4 parameters) use a hand-written LM
// with analytic derivatives (Ceres' per-problem overhead dominated them); so
// does the exact family's joint problem (3 PSF parameters + 3 per profile),
// with the analytic Jacobian of edge_model.h, each step eliminating the
// per-profile blocks (a 3x3 Schur complement on the PSF); Eq. 11 uses Ceres'
// LM with Jets.
// The seed used a quasi-Newton method on the same sums of squares: LM minimises
// the same objective, so `paper` stays the seed's estimator.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <functional>
#include <limits>
#include <vector>

#include "estimation/edge_samples.h"

namespace blurmatch::estimation {

enum class PsfFamily { kExact, kPaper };

// "exact" / "paper"; parsePsfFamily returns false for anything else.
const char* psfFamilyName(PsfFamily family);
bool parsePsfFamily(const std::string& name, PsfFamily& out);

// 95 % intervals of the PSF. Away from the bounds, the
// covariance's (estimate +- 1.96 sd); where r or l is near 0, where the cost
// grows with its square and the covariance says too little, the profile
// likelihood: the values whose refit (every other parameter and every
// profile's edge fitted again) raises chi2 by at most 3.84; one-sided [0, u]
// when 0 itself is inside. theta is undetermined (nullopt) when l's interval
// reaches 0.
struct PsfInterval95 {
  bool valid = false;
  std::array<double, 2> r{}, l{};
  std::optional<std::array<double, 2>> theta;
  bool rProfiled = false, lProfiled = false;  // from the profile likelihood (else the covariance)
};

// How far one sigma of a camera model's parameter moves (r, l, theta): the
// shift of the fit's minimum (the implicit function theorem on its normal
// equations) when the parameter is moved by its sigma.
struct ModelParameterEffect {
  std::string name;  // "gaussian_blur.sigma_px"
  double sigma = 0;
  std::array<double, 3> shift{};  // d(r, l, theta) for one sigma (px, px, rad)
};

struct PsfEstimate {
  double rPx = 0, lPx = 0, thetaRad = 0;  // theta in [0, pi), image axes (x right, y down)
  // Covariance of (r, l, theta), scaled by the fit's residual variance. Not valid
  // when the problem is rank deficient (e.g. l = 0 exactly: theta undefined).
  // With a camera model whose parameters have sigmas, it includes covModel.
  std::array<std::array<double, 3>, 3> cov{};
  bool covValid = false;
  PsfInterval95 interval95;  // exact family only
  // The camera model's share of cov: sum over its parameters of shift shift'
  // (their sigmas taken as independent); modelCarried when it was computed.
  std::array<std::array<double, 3>, 3> covModel{};
  bool modelCarried = false;
  std::vector<ModelParameterEffect> modelEffects;
};

// A camera model's parameter moved by its sigma (model/model_uncertainty.h),
// as what that changes in the exact family's joint fit: the extra Gaussian's
// sigma, each profile's r scale, each profile's values (the frame linearised
// and divided by the shifted model's gain field: the change of every sample,
// in the profile's order). An empty or NaN field: unchanged.
struct ModelPerturbation {
  std::string name;
  double sigma = 0;
  double gaussianSigmaPx = std::numeric_limits<double>::quiet_NaN();
  std::vector<double> rScale;                   // by profile (as fitExactPsf's rScale)
  std::vector<std::vector<double>> valueShift;  // by profile, by sample
};

// The seed's per-profile fit of Eq. 7-10: width d, edge offset, levels.
struct PaperEdgeFit {
  bool ok = false;
  double dPx = 0;
  double offsetPx = 0;  // along the profile's normal, from its origin
  double iMin = 0, iMax = 0;
  double sse = 0;       // E_edge of Eq. 10
  int pixels = 0;
};

// One fitted edge as the estimate reports it.
struct EdgeReport {
  double normalRad = 0;  // the profile's normal (towards the bright side), image axes
  double widthPx = 0;    // exact: r + l |cos(normal - theta)| (the support); paper: d
  double rms = 0;        // residual RMS of the profile's pixels (grey levels)
  double offsetPx = 0;   // fitted edge position along the normal
  double inkLevel = 0, paperLevel = 0;
};

struct PsfFitResult {
  bool ok = false;
  std::string message;  // why not ok
  PsfEstimate psf;
  std::vector<EdgeReport> edges;  // one per profile used
  double rmsLevels = 0;           // residual RMS over all pixels
};

// Fits Eq. 7 to one profile (grid start, then LM, which stops once a step
// lowers the sum of squares by at most `relativeTolerance` of it). Not ok when
// the profile has too few pixels or no contrast. The paper family's widths are
// its result (1e-10); the exact family only starts from them.
PaperEdgeFit fitPaperEdge(const EdgeProfile& profile, double relativeTolerance = 1e-10);
// The same fit started from a neighbouring profile's (the next direction around
// the circle: its width, offset and levels differ little) instead of the grid;
// the grid's fit where that start fails (not ok, or the width at its floor).
// A start that led to a local minimum shows as a residual far above the other
// profiles': refitOutlyingPaperEdges finds those.
PaperEdgeFit fitPaperEdgeFrom(const EdgeProfile& profile, const PaperEdgeFit& neighbour, double relativeTolerance);

// Of the fits `which`, those whose residual per pixel is above twice the
// median of all ok `fits` are fitted again from the grid, and the better fit
// is kept. Returns how many were refitted. (Against each fit's neighbour, as
// before, the test fired on 5 of 64 profiles a frame by noise alone, a
// twentieth of stage B, and 3 in 400 of those refits found a better fit.)
int refitOutlyingPaperEdges(const std::vector<EdgeProfile>& profiles, std::vector<PaperEdgeFit>& fits,
                            const std::vector<size_t>& which, double relativeTolerance);

// The seed's Eq. 11-12 over the per-profile widths, weights 1 / E_edge.
PsfFitResult fitPaperPsf(const std::vector<EdgeProfile>& profiles, const std::vector<PaperEdgeFit>& fits);

// The exact family: all profiles jointly for (r, l, theta), per profile offset
// and levels, started from the per-profile paper fits. Not ok when fewer than 6
// profiles fitted, or the fit returned non-finite values. With
// gaussianSigmaPx > 0 (a camera model's gaussian_blur) the PSF is
// disk * segment * pixel * that Gaussian, so r and l are defocus and motion alone.
// With `intervals`, the 95 % intervals too (psf.interval95), where `keep`
// (when given) says the fit is kept: a fit to be redone on wider bands needs
// none, and they cost about as much as the fit.
// With `rScale` (one per profile, or empty), profile j's defocus radius is
// rScale[j] times the fitted r (a camera model whose r varies across the
// marker with the depth: a focus plane); r, its covariance and its interval
// are then the radius where the scale is 1 (the marker centre).
// With `model` (a camera model's parameters, each moved by its sigma; called
// only for the fit that is kept, whose profiles they are of), the fit also
// carries their uncertainty: psf.covModel (added to
// psf.cov), psf.modelEffects, and the intervals widened by it (each end
// moved out by 1.96 times the model's sd, added in quadrature to its distance
// from the estimate; for a profiled end in r^2 or l^2, in which the edge widths
// move linearly).
PsfFitResult fitExactPsf(const std::vector<EdgeProfile>& profiles, const std::vector<PaperEdgeFit>& start,
                         double gaussianSigmaPx = 0.0, bool intervals = true,
                         const std::function<bool(const PsfEstimate&)>& keep = {},
                         const std::vector<double>& rScale = {},
                         const std::function<std::vector<ModelPerturbation>()>& model = {});

// A quick estimate of the exact PSF's largest support r + l + 0.71 px (pixel)
// from the per-profile paper widths' second moments (the start of fitExactPsf),
// to size the profiles' bands before the joint fit. NaN with fewer than 6 fits.
double momentSupportPx(const std::vector<EdgeProfile>& profiles, const std::vector<PaperEdgeFit>& fits);

// The support half-width of the exact PSF across a normal at phi: r + l |cos(phi - theta)|.
double exactSupportPx(const PsfEstimate& psf, double phiRad);

}  // namespace blurmatch::estimation

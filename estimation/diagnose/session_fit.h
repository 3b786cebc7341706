// The fit over a session: per-frame parameters (pose, PSF, levels) and the
// session-wide parameters of the model's effects, jointly, with Ceres.
//
// Residual of pixel i: (observed - predicted) / sigma_i, sigma_i from the
// measured noise model at the starting prediction, held fixed. Minimiser:
// Levenberg-Marquardt; derivatives from the forward model's linearization
// (Jets over the pose for each pixel's geometry, then over the other
// parameters; Jets over every parameter where an effect distorts or mixes
// taps); with session parameters one problem whose frame blocks the Schur
// complement eliminates (DENSE_SCHUR), without them one small problem a frame.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "estimation/model/forward_model.h"
#include "estimation/model/noise_model.h"

namespace blurmatch::estimation::diagnose {

struct FitFrame {
  int64_t index = 0;
  model::FrameContext context;
  std::vector<model::ModelPixel> pixels;
};

// Parameter values of one model: frame blocks (model.frameParamCount() each)
// and session blocks (one per session-scope effect with parameters).
struct ModelParams {
  std::vector<std::vector<double>> frames;
  std::vector<std::vector<double>> session;
};

// A frame's Gram matrix G = [J | r]^T [J | r] (r its weighted residuals, J
// their derivatives with respect to every parameter block), taken at the
// parameters `at` (the blocks concatenated) of `model`, over the pixels that
// `pixelsKey` fingerprints (positions, values and sigmas).
struct FrameGram {
  std::vector<double> at;
  Eigen::MatrixXd g;
  const model::ForwardModel* model = nullptr;
  uint64_t pixelsKey = 0;
  int evaluated = 0;  // Jacobians the fit it belongs to evaluated for the frame (not taken from a warm one)
  std::vector<double> predicted;  // each pixel's prediction (DN) at `at`, until the fit's statistics take it
};

struct FitOptions {
  int maxIterations = 40;
  int threads = 2;
  // A fit stops once a step lowers chi2 by less than this times the reduced
  // chi2 (at least 1) per frame, or by less than 1e-7 of the cost; 0: the latter only.
  double chi2Tolerance = 0.05;
  // The session parameters held at their start: each frame fitted on its own
  // (a cheap first pass before a joint fit; they are still given uncertainties).
  bool holdSession = false;
  // The LM trust region's starting radius (0: Ceres's default): a fit that goes
  // on from another starts from where that one ended (SessionFit::trustRegionRadius).
  double initialTrustRegionRadius = 0;
  // The Gram matrices a fit that this one goes on from ended with
  // (SessionFit::grams, the same frames in the same order): a frame's Jacobian
  // asked for where that fit took its last one, with the same model and the
  // same pixels and sigmas, is taken from there instead of evaluated again.
  const std::vector<FrameGram>* warm = nullptr;
};


struct SessionFit {
  bool converged = false;
  std::string message;
  int iterations = 0;  // LM iterations (independent frames: the most any frame took)
  int64_t frameJacobians = 0;  // frames' Jacobians evaluated (those taken from FitOptions::warm not counted)
  double trustRegionRadius = 0;  // at the end of a joint fit (0 for independent frames)
  ModelParams params;
  ModelParams sigmas;  // 1-sigma, from the Gauss-Newton curvature (scaled up by chi2/dof when > 1)
  double chi2 = 0;
  int64_t residualCount = 0;
  int parameterCount = 0;  // free parameters
  double chi2Dof = 0;
  double rmsDn = 0;
  double logVarSum = 0;  // sum of ln sigma_i^2 (the Gaussian likelihood's normalisation)
  double bic = 0;  // -2 ln L + k ln N = chi2 + logVarSum + k ln N (Gaussian likelihood with the measured noise)
  std::vector<std::vector<double>> residualsDn;  // per frame, per pixel: observed - predicted
  std::vector<std::vector<double>> predictedDn;
  std::vector<FrameGram> grams;  // per frame, at its last Jacobian (for FitOptions::warm)
};

// `fit` (of `model` over `frames`) restricted to the frames `picked`: their
// parameters, residuals and the statistics over their pixels (chi2, counts,
// BIC), exactly as a fit of those frames that takes no step would give them,
// without its Jacobians. The sigmas are the whole fit's.
SessionFit restrictFit(const model::ForwardModel& model, const std::vector<FitFrame>& frames, const SessionFit& fit,
                       const std::vector<size_t>& picked);

// Starting values for `model`: the frame blocks from `previous` (another
// model's, mapped by effect and parameter name), the rest from each effect's start values.
ModelParams startParams(const model::ForwardModel& model, const model::ForwardModel& previousModel,
                        const ModelParams& previous);

// Sets each pixel's sigma from the noise model at the prediction of `params`.
void assignSigmas(const model::ForwardModel& model, const model::ModelCamera& cam, const model::NoiseModel& noise,
                  const ModelParams& params, std::vector<FitFrame>& frames, int threads = 2);

// True when the model's `response` hooks, at `params`, change the signal (a
// non-linear camera response is in the model and away from its neutral values).
bool hasResponse(const model::ForwardModel& model, const model::ModelCamera& cam, const ModelParams& params);

// The noise in the linear signal, for a model with a response: each plateau's
// measured output level y and variance are taken back through the fitted
// response f (x = f^-1(y), variance / f'(x)^2), the Poisson-Gaussian line is
// measured there, and each pixel gets sigma^2 = f'(x)^2 (read^2 + shot x) at
// its predicted linear signal x (never below the quantisation floor). Still
// measured on the plateaus, never fitted to the residuals; returns the linear
// noise model. The response is taken from the first frame (responses are
// session-wide).
Expected<model::NoiseModel> assignSigmasThroughResponse(const model::ForwardModel& model,
                                                        const model::ModelCamera& cam,
                                                        const std::vector<model::PlateauNoise>& plateaus,
                                                        const ModelParams& params, std::vector<FitFrame>& frames);

// Maps the photometry levels of `params` (in `model`'s layout) so that the
// model's output at each frame's ink and paper levels is the previous model's
// at `previous` (same frames): a start with a new or changed response then
// keeps the plateaus where they were fitted, and only the edges' shape
// changes. Unchanged where neither model has a response.
void matchOutputLevels(const model::ForwardModel& model, const model::ForwardModel& previousModel,
                       const ModelParams& previous, const model::ModelCamera& cam, ModelParams& params);

// One Levenberg-Marquardt step for each frame from `start` (the session
// parameters held), the step Ceres's first iteration takes (its first trust
// region, the bounds by projection), kept where it lowers the frame's chi2:
// one Jacobian and one residual evaluation a frame, where one iteration of
// fitSession takes two of each and the fit's statistics. Then, with `noise`,
// each pixel's sigma is assigned at the parameters returned (as assignSigmas
// would, from the predictions the step was judged by).
ModelParams stepFrames(const model::ForwardModel& model, const model::ModelCamera& cam,
                       std::vector<FitFrame>& frames, const ModelParams& start, int threads = 2,
                       const model::NoiseModel* noise = nullptr);

// chi2 of `model` at `params` over `frames` (the residuals alone, no fit).
double chi2At(const model::ForwardModel& model, const model::ModelCamera& cam, const std::vector<FitFrame>& frames,
              const ModelParams& params, int threads = 2);

// Fits; a fit that does not converge is an outcome (converged false, message),
// not an error.
SessionFit fitSession(const model::ForwardModel& model, const model::ModelCamera& cam,
                      const std::vector<FitFrame>& frames, const ModelParams& start, const FitOptions& options = {});

// A joint fit that first fits each frame with the session parameters held
// (frames far from their optimum would otherwise hold every step of the joint
// fit back), then all together; a plain fit without session parameters.
SessionFit fitSessionFramesFirst(const model::ForwardModel& model, const model::ModelCamera& cam,
                                 const std::vector<FitFrame>& frames, const ModelParams& start,
                                 const FitOptions& options = {});

// Predictions (DN) of every pixel of frame f.
std::vector<double> predictFrame(const model::ForwardModel& model, const model::ModelCamera& cam,
                                 const FitFrame& frame, const ModelParams& params, size_t f);

}  // namespace blurmatch::estimation::diagnose

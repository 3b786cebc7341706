// `blurmatch diagnose`: the model against the measurement over a session. Fits
// the model (the base effects plus any added ones) to every usable frame,
// shows where it fails (residuals per pixel, per edge profile, per direction,
// per position), tries each effect not in the model as a candidate, and names
// the missing one, or none, or says the residuals stay unexplained.
//
// Verdict rules (docs/diagnose.md has the why):
//   a candidate is named when  delta BIC <= kVerdictDeltaBic          (strong evidence)
//                         and  it lowers chi2/dof by >= kVerdictMinChi2DofDrop, the model's
//                              own approximation error kModelFloorChi2Dof (a material change:
//                              more than a candidate that only soaks up the approximation
//                              error of a complete model could give)
//                         and  it removes >= kVerdictExcessFraction of the excess chi2 beyond
//                              that floor, chi2 - (1 + kModelFloorChi2Dof) dof (what a complete
//                              model leaves is the floor; what is missing is what lies above it);
//   the best such candidate (lowest delta BIC) is the missing effect;
//   "unexplained" when chi2/dof after it (or of the model, if none is named) is
//   above what the noise explains for that many pixels: noiseBoundChi2Dof(dof, n)
//   = 1 + kModelFloorChi2Dof + kNoiseBoundSigmas sqrt(2 / dof + 2 / n), the
//   spread of a chi2 with dof degrees of freedom and of the noise's variance
//   measured from n plateau pairs (kNoiseBoundSigmas standard deviations: a
//   false alarm in about 1 of 1000 complete models) above the model's own
//   approximation error. Nothing is "missing" only within that bound.
//   kCompleteChi2Dof (1.1) is the bar a completed model must reach.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "config/status.h"
#include "estimation/camera_model.h"
#include "estimation/diagnose/analysis.h"
#include "estimation/diagnose/session_fit.h"

namespace blurmatch::estimation::diagnose {

inline constexpr double kVerdictDeltaBic = -10.0;
inline constexpr double kVerdictExcessFraction = 0.5;
inline constexpr double kCompleteChi2Dof = 1.1;
inline constexpr double kNoiseBoundSigmas = 3.0;
inline constexpr double kModelFloorChi2Dof = 0.01;
inline constexpr double kVerdictMinChi2DofDrop = kModelFloorChi2Dof;

// The largest chi2/dof the noise explains for a complete model with `dof`
// degrees of freedom, its sigmas from a noise line measured on `noiseSamples`
// plateau pairs (0: taken as exact), see above.
double noiseBoundChi2Dof(double dof, int noiseSamples = 0);

struct InputFrame {
  int64_t index = 0;
  cv::Mat image;            // CV_8UC1 or CV_16UC1
  double exposureUs = 0;    // 0: unknown
  int64_t timestampNs = 0;  // 0: unknown
};

struct InputSession {
  CameraModel camera;
  int width = 0, height = 0;
  int bitDepth = 8;
  double markerSizeM = 0;
  std::optional<int> markerId;
  std::vector<InputFrame> frames;
  // Where frames[i].image is empty: its image, loaded when the frame is
  // estimated and let go once its pixels are selected, so that a long session
  // is never in memory whole. Called from the estimating threads. An error
  // makes the frame "unreadable" with its message.
  std::function<Expected<cv::Mat>(size_t i)> loadImage;
};

struct DiagnoseOptions {
  std::vector<std::string> addedEffects;  // --effects +a,+b (registry names)
  bool motionFromExposure = false;        // --motion exposure
  bool candidates = true;                 // try every effect not in the model
  std::vector<std::string> skipCandidates;  // registered effects not to try
  FitOptions fit;
  int candidateIterations = 25;           // LM iterations of a candidate's refit (started from the model's fit)
  // Screening: every candidate is first refit with at most
  // candidateScreenIterations iterations, the best candidateSecondScreenKeep go
  // on to candidateSecondScreenIterations, and only the best one to
  // candidateIterations (a screen can only overstate a candidate's delta BIC,
  // never understate it).
  int candidateScreenIterations = 4;
  int candidateSecondScreenKeep = 2;
  int candidateSecondScreenIterations = 10;
  // Candidates are refit and compared on this many frames spread evenly over
  // the session (all frames when it has no more; 0: always all). Their cost is
  // a joint fit over these frames each, so it no longer grows with the session.
  int candidateFrames = 12;
  // Called at each step of the work (estimating frame i of n, fitting, trying
  // candidate k of m), from the calling thread; may be empty.
  std::function<void(const std::string& step, int done, int total)> progress;
};

struct CandidateResult {
  std::string effect;
  bool converged = false;
  int iterations = 0;  // LM iterations of its refits (screened ones stop at a screen's iterations)
  bool screened = false;  // stopped by a screen (not the best after it), not converged
  double deltaBic = 0;
  double chi2DofAfter = 0;
  double excessRemoved = 0;  // (chi2 without - chi2 with) / (chi2 without - dof without)
  std::vector<std::string> paramNames;
  std::vector<double> values, sigmas;
};

struct LadderStep {
  std::string label;  // "base", "+response_curve", ...
  std::vector<std::string> model;
  double chi2Dof = 0, rmsDn = 0;
};

struct FrameDiagnosis {
  int64_t index = 0;
  std::string status;  // "ok" (fitted) or the estimator's status
  std::string message;
  int pixels = 0;
  double chi2Dof = 0, rmsDn = 0;
  std::vector<std::pair<std::string, double>> params;  // frame-scope parameters, by "effect.param"
  double lMeasuredPx = std::nan(""), lPredictedPx = std::nan("");  // --motion exposure
  std::vector<std::pair<double, double>> measuredWidths;  // estimator: (normal angle, width)
};

struct Verdict {
  std::optional<std::string> missingEffect;
  bool unexplained = false;
  std::string reason;
  double chi2Dof = 0;       // after the named effect, or of the model when none is named
  double dof = 0;           // its degrees of freedom
  int noiseSamples = 0;     // the plateau pairs the noise was measured on
  double boundChi2Dof = 0;  // noiseBoundChi2Dof(dof, noiseSamples): above it, "unexplained"
};

struct DiagnoseResult {
  std::vector<std::string> model;
  model::NoiseModel noise;                       // measured on the plateaus, output signal
  std::optional<model::NoiseModel> noiseLinear;  // in the linear signal, when the model has a response
  double noiseSigmaMidDn = 0;
  SessionFit fit;  // of the model; its per-pixel vectors (residualsDn, predictedDn) hold one empty entry
                   // per fitted frame, the grams none: what the report shows of them is in `analysis`
  std::vector<std::pair<std::string, std::vector<std::tuple<std::string, double, double>>>> params;  // effect -> (param, value, sigma)
  std::vector<CandidateResult> candidates;  // best (lowest delta BIC) first
  int candidateFrames = 0;                  // frames the candidates were compared on
  double candidateBaseChi2Dof = 0;          // the model's chi2/dof on those frames
  double candidateBaseDof = 0;              // and its degrees of freedom there
  Verdict verdict;
  std::vector<LadderStep> ladder;
  std::vector<FrameDiagnosis> frames;
  ResidualAnalysis analysis;  // of the model's residuals
  bool motionFromExposure = false;
  double fullScale = 255;
  double estimateSeconds = 0, fitSeconds = 0, candidatesSeconds = 0;  // wall time of the stages
};

// CPU seconds the process has used so far (every thread, user and system): a
// stage's CPU time over its wall time is the cores it kept busy.
double processCpuSeconds();

// Runs the diagnosis. InvalidArgument for an unknown or duplicate effect, for
// --motion exposure without timestamps and exposures, or when no frame is usable
// (the message lists the frames' statuses).
Expected<DiagnoseResult> diagnoseSession(const InputSession& session, const DiagnoseOptions& options);

// How much of the model's excess chi2 (above what the noise explains) a candidate
// removes, in words that cannot look contradictory, by cases: "removes 62.1 % of
// the excess chi2"; "removes all of the excess chi2 (100.2 %: it fits a little
// noise too)"; beyond 105 % no percentage (its likelihood gain is beyond the
// excess: the noise it predicts changes too); where it removes none, that its
// gain is in the noise it predicts (delta BIC < 0) or that it does not help.
// With the model's chi2/dof and dof on the candidates' frames: "there was no
// excess to remove" only when the model is within noiseBoundChi2Dof.
std::string describeExcessRemoved(const CandidateResult& c);
std::string describeExcessRemoved(const CandidateResult& c, double baseChi2Dof, double baseDof, int noiseSamples = 0);
// The same as a table cell: "62.1 %", "all (100.2 %)", "all", "none", "no excess".
std::string excessRemovedCell(const CandidateResult& c, double baseChi2Dof, double baseDof, int noiseSamples = 0);
// The share of the excess chi2 beyond the model floor, chi2 - (1 + kModelFloorChi2Dof)
// dof, that a candidate removes, from its share of chi2 - dof (CandidateResult::excessRemoved)
// and the model's chi2/dof on the candidates' frames. A model within the floor has
// no such excess: whatever a candidate removes is then all of it (1), none is 0.
double excessBeyondFloorRemoved(const CandidateResult& c, double baseChi2Dof);
// The plateau pairs behind the sigmas of `r`'s fit (the linear noise's when it has one).
int noiseSamplesOf(const DiagnoseResult& r);

}  // namespace blurmatch::estimation::diagnose

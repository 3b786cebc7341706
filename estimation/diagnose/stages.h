// The diagnosis as named stages, in the order
// diagnoseSession runs them. Each takes what the stages before it made and is
// usable, and testable, alone:
//
//   1. estimateStage    every frame estimated (A-C) and its pixels selected
//   2. noiseStage       the noise, measured on the marker's plateaus
//   3. modelFitStage    the base model, then each added effect (the ladder),
//                       the noise taken through a fitted response
//      analyseResiduals where the model fails (analysis.h)
//   4. candidatesStage  every effect not in the model, refit and compared
//   5. verdictStage     the missing effect, or none, or "unexplained"
//   6. frameStage       each frame's fit
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "config/status.h"
#include "estimation/diagnose/diagnose.h"
#include "estimation/diagnose/session_fit.h"
#include "estimation/model/forward_model.h"
#include "estimation/model/noise_model.h"

namespace blurmatch::estimation::diagnose {

// What the estimates give the fit: the usable frames' pixels, the start
// (base model layout), which input frame each came from, the plateaus.
struct PreparedSession {
  model::ModelCamera cam;
  std::vector<FitFrame> frames;
  ModelParams start;
  std::vector<size_t> frameOfInput;  // index into the stage's `diag` for each frame
  std::vector<model::PlateauNoise> plateaus;
  double typicalDepthM = 0;  // the median marker depth of the start
};

// `diag` gets one entry per input frame (its estimate's status and message).
// InvalidArgument when no frame is usable or --motion exposure lacks what it needs.
Expected<PreparedSession> estimateStage(const InputSession& session, const DiagnoseOptions& options,
                                        std::vector<FrameDiagnosis>& diag);

Expected<model::NoiseModel> noiseStage(const PreparedSession& prepared);

struct ModelFitStage {
  model::ForwardModel model;  // the base model and the added effects
  SessionFit fit;
  std::vector<LadderStep> ladder;  // base, then +each added effect
  std::optional<model::NoiseModel> noiseLinear;  // when the model has a response
};
// Assigns the pixels' sigmas in `prepared` (from `noise`, or through the response).
Expected<ModelFitStage> modelFitStage(PreparedSession& prepared, const model::NoiseModel& noise,
                                      const DiagnoseOptions& options);

struct CandidatesStage {
  std::vector<CandidateResult> candidates;  // best (lowest delta BIC) first
  int frames = 0;            // the frames they were compared on
  double baseChi2Dof = 0;    // the model's chi2/dof there
  double baseDof = 0;        // and its degrees of freedom
};
CandidatesStage candidatesStage(const PreparedSession& prepared, const ModelFitStage& modelFit,
                                const DiagnoseOptions& options);

// The verdict rules of diagnose.h over the candidates; a named effect also
// gets its rung on the ladder ("+name (verdict)"). The reason states the noise
// bound (with the noise measured on `noiseSamples` plateau pairs), and, where
// the residuals stay unexplained, the structure `scores`.
Verdict verdictStage(const SessionFit& fit, const CandidatesStage& candidates, size_t frameCount,
                     const std::vector<std::string>& model, std::vector<LadderStep>& ladder,
                     const StructureScores* scores = nullptr, int noiseSamples = 0);

// Each frame's chi2/dof, rms and fitted frame parameters (and, with --motion
// exposure, the l the fitted model predicts), into `diag`.
void frameStage(const PreparedSession& prepared, const ModelFitStage& modelFit, bool motionFromExposure,
                std::vector<FrameDiagnosis>& diag);

}  // namespace blurmatch::estimation::diagnose

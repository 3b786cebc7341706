// Where the model fails: residuals per pixel (an image per frame), per edge
// profile, per direction and per position on the marker, worst first; and the
// structure scores that say why.
#pragma once

#include <string>
#include <vector>

#include "estimation/diagnose/session_fit.h"

namespace blurmatch::estimation::diagnose {

struct ProfilePoint {
  double sPx, observedDn, predictedDn;
};

// One edge profile: the pixels of one edge of one frame within one stretch
// (16 sectors of the circular edge, 4 stretches of each side).
struct EdgeProfileResidual {
  size_t frame = 0;
  int64_t frameIndex = 0;
  std::string edge;  // "disk", "side0".."side3"
  int sector = 0;
  double normalRad = 0;  // image angle of the normal (towards the bright side)
  double chi2PerPixel = 0;
  double widthChangePx = 0;  // residual projected on a blur-width change (>0: data wider than model)
  double shiftPx = 0;        // residual projected on an edge shift
  std::vector<ProfilePoint> points;
};

struct ResidualImage {
  size_t frame = 0;
  int64_t frameIndex = 0;
  int u0 = 0, v0 = 0, width = 0, height = 0;
  std::vector<float> z;  // (observed - predicted) / sigma; NaN where no pixel was fitted
};

// Scores of structure in the residuals; each is a z-like number (about 0..3 for
// a complete model, large when the structure is there).
struct StructureScores {
  double profileAsymmetry = 0;   // residuals odd in s across the edges (response curve)
  double tailExcess = 0;         // chi2 excess just outside the PSF's support (extra soft blur)
  double widthVsPosition = 0;    // blur width trending with depth across the marker (defocus gradient)
  double sideCurvature = 0;      // edge shifts bending along the straight sides (distortion)
  double levelVariation = 0;     // plateau levels varying around the marker (vignetting)
  double horizontalAsymmetry = 0;  // left/right asymmetry of the profiles (charge moving sideways)
};

// What a diagnosis keeps of its residuals, whatever the session's length (the
// report shows the worst few): the memory per frame is the fit's own.
inline constexpr size_t kKeptProfiles = 64;
inline constexpr size_t kKeptResidualImages = 8;

struct ResidualAnalysis {
  std::vector<EdgeProfileResidual> profiles;  // the worst kKeptProfiles (chi2 per pixel), worst first
  std::vector<ResidualImage> images;          // the worst kKeptResidualImages frames, worst first
  StructureScores scores;
};

// Analyses a fit of `model` over `frames` (frame by frame on `threads` threads;
// the result does not depend on them).
ResidualAnalysis analyseResiduals(const model::ForwardModel& model, const model::ModelCamera& cam,
                                  const std::vector<FitFrame>& frames, const SessionFit& fit, int threads = 2);

}  // namespace blurmatch::estimation::diagnose

#include "estimation/diagnose/diagnose.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <memory>
#include <set>
#include <sstream>
#include <thread>

#include <sys/resource.h>

#include "config/failpoint.h"
#include "config/log.h"
#include "config/parallel.h"
#include "estimation/diagnose/stages.h"
#include "estimation/estimator.h"
#include "estimation/model/pixel_selection.h"

namespace blurmatch::estimation::diagnose {
namespace {

using model::ForwardModel;

double medianOf(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// Image velocity of the marker centre (px / us) from neighbouring poses and
// timestamps. A blurred frame's pose is the marker's mid-exposure pose, and
// timestamp_ns is the start of exposure: the pose's time is the timestamp plus
// half the exposure (a constant exposure offset shifts every frame alike and
// cancels in the differences).
void tieMotion(const model::ModelCamera& cam, std::vector<FitFrame>& frames, const std::vector<int64_t>& tNs,
               const ModelParams& start) {
  std::vector<cv::Point2d> centre;
  for (const auto& b : start.frames) centre.emplace_back(cam.fx * b[3] / b[5] + cam.cx, cam.fy * b[4] / b[5] + cam.cy);
  auto poseTimeUs = [&](size_t i) { return (tNs[i] - tNs[0]) * 1e-3 + 0.5 * frames[i].context.exposureUs; };
  for (size_t i = 0; i < frames.size(); ++i) {
    const size_t a = i > 0 ? i - 1 : i, b = i + 1 < frames.size() ? i + 1 : i;
    const double dtUs = poseTimeUs(b) - poseTimeUs(a);
    if (a == b || dtUs <= 0) continue;
    const cv::Point2d v = (centre[b] - centre[a]) / dtUs;
    frames[i].context.motionFromExposure = true;
    frames[i].context.speedPxPerUs = std::hypot(v.x, v.y);
    double dir = std::atan2(v.y, v.x);
    if (dir < 0) dir += M_PI;
    if (dir >= M_PI) dir -= M_PI;
    frames[i].context.velocityRad = dir;
  }
}


// A delta BIC below this is very strong evidence (Kass and Raftery's scale).
constexpr double kVeryStrongDeltaBic = -10.0;

// Starts of a new effect screened by a short fit each (beyond kFittedStarts, by their chi2 at the start).
constexpr size_t kFittedStarts = 2;
constexpr int kStartScreenIterations = 2;

std::vector<size_t> candidateFrameIndices(size_t count, int limit);

// Fits `model` from `start` (in `startModel`'s layout); each session effect
// new to the model is tried from each of its starting points, the best kept.
SessionFit fitFrom(const ForwardModel& model, const ForwardModel& startModel, const ModelParams& start,
                   const PreparedSession& p, const DiagnoseOptions& options, double typicalDepthM) {
  ModelParams s0 = startParams(model, startModel, start);
  std::vector<ModelParams> starts{s0};
  for (size_t i = 0; i < model.effects().size(); ++i) {
    const int b = model.sessionBlock(i);
    if (b < 0 || startModel.effectIndex(model.effects()[i]->name()) >= 0) continue;
    const auto alternatives =
        model.effects()[i]->starts(model::StartContext{typicalDepthM, p.cam.cx, p.cam.cy, p.cam.width, p.cam.height});
    for (size_t k = 0; k < alternatives.size(); ++k) {
      if (k == 0) {
        starts[0].session[b] = alternatives[0];
        continue;
      }
      ModelParams alt = starts[0];
      alt.session[b] = alternatives[k];
      starts.push_back(alt);
    }
  }
  // A start with a new response keeps the plateaus' output levels.
  for (auto& s : starts) matchOutputLevels(model, startModel, start, p.cam, s);
  if (starts.size() == 1) return fitSession(model, p.cam, p.frames, starts[0], options.fit);
  // Several starts: each screened on at most 12 frames spread over the session
  // (beyond kFittedStarts, by the chi2 at the start; those by kStartScreenIterations
  // iterations of a fit), then the best one fitted on every frame.
  const std::vector<size_t> picked = candidateFrameIndices(p.frames.size(), 12);
  const bool allFrames = picked.size() == p.frames.size();
  std::vector<FitFrame> frames;
  for (size_t f : picked) frames.push_back(p.frames[f]);
  auto subsetOf = [&](const ModelParams& m) {
    ModelParams sub;
    sub.session = m.session;
    for (size_t f : picked) sub.frames.push_back(m.frames[f]);
    return sub;
  };
  if (starts.size() > kFittedStarts) {
    std::vector<std::pair<double, size_t>> order;
    for (size_t i = 0; i < starts.size(); ++i)
      order.emplace_back(chi2At(model, p.cam, frames, subsetOf(starts[i]), options.fit.threads), i);
    std::sort(order.begin(), order.end());
    for (const auto& [c, i] : order) {
      std::ostringstream v;
      for (const auto& b : starts[i].session)
        for (double x : b) v << " " << x;
      BM_LOG(Fit, Debug) << "start (session parameters" << v.str() << "): chi2 " << c;
    }
    std::vector<ModelParams> kept;
    for (size_t k = 0; k < kFittedStarts; ++k) kept.push_back(std::move(starts[order[k].second]));
    starts = std::move(kept);
  }
  FitOptions screen = options.fit;
  screen.maxIterations = std::min(kStartScreenIterations, options.fit.maxIterations);
  SessionFit best;
  size_t bestStart = 0;
  for (size_t i = 0; i < starts.size(); ++i) {
    SessionFit f = fitSession(model, p.cam, frames, subsetOf(starts[i]), screen);
    if (i == 0 || f.chi2 < best.chi2) best = std::move(f), bestStart = i;
  }
  FitOptions rest = options.fit;
  rest.maxIterations = options.fit.maxIterations - (allFrames ? screen.maxIterations : 0);
  if (allFrames) {
    if (best.converged || rest.maxIterations <= 0) return best;
    const int before = best.iterations;
    rest.initialTrustRegionRadius = best.trustRegionRadius;  // on from where the screen stopped
    rest.warm = &best.grams;
    SessionFit f = fitSession(model, p.cam, p.frames, best.params, rest);
    f.iterations += before;
    return f;
  }
  // Every frame from the best start's screened session parameters (the levels through its response).
  ModelParams full = starts[bestStart];
  full.session = best.params.session;
  matchOutputLevels(model, startModel, start, p.cam, full);
  return fitSessionFramesFirst(model, p.cam, p.frames, full, rest);
}

// The frames the candidates are compared on: all of them, or `limit` spread
// evenly over the session (first and last included).
std::vector<size_t> candidateFrameIndices(size_t count, int limit) {
  std::vector<size_t> out;
  if (limit <= 0 || count <= static_cast<size_t>(limit)) {
    for (size_t i = 0; i < count; ++i) out.push_back(i);
    return out;
  }
  for (int i = 0; i < limit; ++i)
    out.push_back(static_cast<size_t>(std::llround(static_cast<double>(i) * (count - 1) / (limit - 1))));
  return out;
}

std::vector<std::pair<std::string, std::vector<std::tuple<std::string, double, double>>>> paramTable(
    const ForwardModel& model, const SessionFit& fit) {
  std::vector<std::pair<std::string, std::vector<std::tuple<std::string, double, double>>>> out;
  for (size_t i = 0; i < model.effects().size(); ++i) {
    const auto& e = *model.effects()[i];
    const auto specs = e.params();
    std::vector<std::tuple<std::string, double, double>> rows;
    for (size_t k = 0; k < specs.size(); ++k) {
      if (model.sessionBlock(i) >= 0) {
        const int b = model.sessionBlock(i);
        rows.emplace_back(specs[k].name, fit.params.session[b][k], fit.sigmas.session[b][k]);
      } else if (model.frameOffset(i) >= 0) {
        std::vector<double> v, s;
        for (size_t f = 0; f < fit.params.frames.size(); ++f) {
          v.push_back(fit.params.frames[f][model.frameOffset(i) + k]);
          s.push_back(fit.sigmas.frames[f][model.frameOffset(i) + k]);
        }
        rows.emplace_back(specs[k].name, medianOf(v), medianOf(s));  // per frame: the medians
      }
    }
    out.push_back({e.name(), rows});
  }
  return out;
}

}  // namespace

Expected<PreparedSession> estimateStage(const InputSession& session, const DiagnoseOptions& options,
                                        std::vector<FrameDiagnosis>& diag) {
  PreparedSession p;
  p.cam.width = session.width, p.cam.height = session.height;
  p.cam.fx = session.camera.fx, p.cam.fy = session.camera.fy, p.cam.cx = session.camera.cx,
  p.cam.cy = session.camera.cy;
  p.cam.distortion = session.camera.distortion;
  p.cam.fullScale = std::pow(2.0, session.bitDepth) - 1;
  p.cam.markerSizeM = session.markerSizeM;
  if (!(session.markerSizeM > 0) || !(session.camera.fx > 0))
    return invalidArgument("diagnose needs the camera's intrinsics and the marker's size (session.json)");
  EstimatorOptions eo;
  eo.expectedId = session.markerId;
  eo.saturationLevel = p.cam.fullScale;
  eo.intervals = false;  // the fit starts from the estimates; their intervals are not needed
  // The estimates and the pixel selection, frame by frame on options.fit.threads
  // threads (each frame's dots from its own decoded ID; a frame of another
  // marker is rejected below); progress from the calling thread.
  struct Estimated {
    FrameEstimate e;
    model::FramePixels px;
  };
  const size_t n = session.frames.size();
  std::vector<Estimated> estimated(n);
  size_t reported = 0;  // progress: every frame once, in order, from the calling thread
  auto report = [&](size_t upTo) {
    for (; reported < upTo; ++reported)
      if (options.progress) options.progress("estimating frames", static_cast<int>(reported), static_cast<int>(n));
  };
  parallelFor(
      n, options.fit.threads,
      [&](size_t i) {
        const auto& in = session.frames[i];
        Estimated& w = estimated[i];
        cv::Mat loaded;  // this frame's alone, let go at the end of this call
        if (in.image.empty() && session.loadImage) {
          auto image = session.loadImage(i);
          if (!image) {
            w.e.status = "unreadable";
            w.e.message = image.status().message();
            return;
          }
          loaded = std::move(*image);
        }
        const cv::Mat& image = in.image.empty() ? loaded : in.image;
        w.e = estimateFrame(image, &session.camera, session.markerSizeM, eo);
        if (w.e.status == "ok" && w.e.pose) {
          model::ModelCamera cam = p.cam;
          cam.markerId = w.e.markerId;
          const std::array<double, 6> pose{w.e.pose->rvec[0], w.e.pose->rvec[1], w.e.pose->rvec[2],
                                           w.e.pose->tvec[0], w.e.pose->tvec[1], w.e.pose->tvec[2]};
          try {  // a failure here is this frame's, as the estimate's own is
            failpoint("diagnose.select_pixels");
            w.px = model::selectPixels(image, cam, pose, w.e.psf.rPx + w.e.psf.lPx);
          } catch (...) {
            w.px = {};
            w.e.status = "fit_failed";
            w.e.message = statusFromCurrentException("selecting its pixels").message();
          }
        }
      },
      report);
  report(n);
  int markerId = -1;
  std::vector<int64_t> tNs;
  std::ostringstream statuses;
  for (size_t i = 0; i < n; ++i) {
    const auto& in = session.frames[i];
    FrameDiagnosis d;
    d.index = in.index;
    const FrameEstimate& e = estimated[i].e;
    d.status = e.status;
    d.message = e.message;
    if (e.status == "ok" && !e.pose) d.status = "no_pose", d.message = "the estimator returned no pose";
    if (d.status == "ok" && markerId >= 0 && e.markerId != markerId)
      d.status = "wrong_id", d.message = "another marker than the session's first";
    if (d.status != "ok") {
      statuses << " " << in.index << ":" << d.status;
      diag.push_back(d);
      continue;
    }
    markerId = e.markerId;
    p.cam.markerId = markerId;
    for (const auto& edge : e.edges) d.measuredWidths.push_back({edge.normalRad, edge.widthPx});
    const std::array<double, 6> pose{e.pose->rvec[0], e.pose->rvec[1], e.pose->rvec[2],
                                     e.pose->tvec[0], e.pose->tvec[1], e.pose->tvec[2]};
    model::FramePixels& px = estimated[i].px;
    if (px.pixels.size() < 200 || px.ink.pairs < 20 || px.paper.pairs < 20) {
      d.status = "too_few_pixels";
      d.message = "fewer than 200 model pixels or no flat plateaus (marker too small or too blurred)";
      statuses << " " << in.index << ":" << d.status;
      diag.push_back(d);
      continue;
    }
    // Frame block of the base model: pose, r, l, theta, ink, paper.
    p.start.frames.push_back({pose[0], pose[1], pose[2], pose[3], pose[4], pose[5], e.psf.rPx, e.psf.lPx,
                              e.psf.thetaRad, px.ink.meanDn, px.paper.meanDn});
    p.plateaus.push_back(px.ink);
    p.plateaus.push_back(px.paper);
    FitFrame ff;
    ff.index = in.index;
    ff.context.exposureUs = in.exposureUs;
    ff.pixels = std::move(px.pixels);
    ff.pixels.shrink_to_fit();  // the selection's growth room, up to as much again, for every frame of the session
    p.frames.push_back(std::move(ff));
    p.frameOfInput.push_back(diag.size());
    tNs.push_back(in.timestampNs);
    d.lMeasuredPx = e.psf.lPx;
    diag.push_back(d);
  }
  if (p.frames.empty()) return invalidArgument("no frame could be used (index:status):" + statuses.str());
  if (options.motionFromExposure) {
    if (p.frames.size() < 2) return invalidArgument("--motion exposure needs at least two usable frames");
    for (size_t i = 0; i < p.frames.size(); ++i)
      if (!(p.frames[i].context.exposureUs > 0) || tNs[i] == 0)
        return invalidArgument("--motion exposure: frame " + std::to_string(p.frames[i].index) +
                               " has no exposure_us or timestamp_ns");
    tieMotion(p.cam, p.frames, tNs, p.start);
  }
  std::vector<double> depths;
  for (const auto& b : p.start.frames) depths.push_back(b[5]);
  p.typicalDepthM = medianOf(depths);
  return p;
}

double processCpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

Expected<model::NoiseModel> noiseStage(const PreparedSession& p) { return model::measureNoise(p.plateaus); }

Expected<ModelFitStage> modelFitStage(PreparedSession& p, const model::NoiseModel& noise,
                                      const DiagnoseOptions& options) {
  BM_ASSIGN_OR_RETURN(ForwardModel base, ForwardModel::create({}));
  // The base model: sigmas from the start, one LM step a frame (most of the
  // way from the estimates: a fifth of the cost, against a thousandth for the
  // next), sigmas from there (held fixed from here; from the predictions the
  // step was judged by), fit.
  assignSigmas(base, p.cam, noise, p.start, p.frames, options.fit.threads);
  ModelParams stepped = p.start;
  if (options.fit.maxIterations > 0) stepped = stepFrames(base, p.cam, p.frames, p.start, options.fit.threads, &noise);
  SessionFit fit = fitSession(base, p.cam, p.frames, stepped, options.fit);
  std::vector<LadderStep> ladder{{"base", base.names(), fit.chi2Dof, fit.rmsDn}};
  // The requested model, one added effect at a time (the error ladder).
  ForwardModel model = std::move(base);
  for (size_t k = 0; k < options.addedEffects.size(); ++k) {
    std::vector<std::string> names(options.addedEffects.begin(), options.addedEffects.begin() + k + 1);
    BM_ASSIGN_OR_RETURN(ForwardModel next, ForwardModel::create(names));
    fit = fitFrom(next, model, fit.params, p, options, p.typicalDepthM);
    model = std::move(next);
    ladder.push_back({"+" + options.addedEffects[k], model.names(), fit.chi2Dof, fit.rmsDn});
  }
  // With a non-linear response in the model, the noise is defined in the linear
  // signal (measured on the plateaus through the fitted response), then refit.
  std::optional<model::NoiseModel> noiseLinear;
  if (hasResponse(model, p.cam, fit.params)) {
    auto linear = assignSigmasThroughResponse(model, p.cam, p.plateaus, fit.params, p.frames);
    if (linear) {
      noiseLinear = *linear;
      fit = fitSessionFramesFirst(model, p.cam, p.frames, fit.params, options.fit);
      ladder.back().chi2Dof = fit.chi2Dof, ladder.back().rmsDn = fit.rmsDn;
    } else {
      BM_LOG(Diagnose, Warn) << "noise through the response: " << linear.status().message();
    }
  }
  return ModelFitStage{std::move(model), std::move(fit), std::move(ladder), noiseLinear};
}

namespace {

// The model on the frames the candidates are compared on (all, or
// options.candidateFrames spread over the session), and what a candidate's
// delta BIC is measured against there.
struct CandidateBaseline {
  PreparedSession subset;  // the camera and the picked frames
  SessionFit fit;          // the model's fit restricted to them (its chi2, counts and BIC there)
  double dof = 0;          // its degrees of freedom
  double excess = 0;       // its chi2 beyond them
  double l0 = 0;           // its -2 ln L = chi2 + sum ln sigma^2
  double lnN = 0;          // BIC's penalty per parameter: ln of the residual count

  // A candidate's delta BIC from its -2 ln L (at most the model's: the model is
  // nested in every candidate) and its parameter count.
  double deltaBic(double minus2LnL, int parameterCount) const {
    return std::min(l0, minus2LnL) - l0 + (parameterCount - fit.parameterCount) * lnN;
  }
  double deltaBic(const SessionFit& f) const { return deltaBic(f.chi2 + f.logVarSum, f.parameterCount); }
  // The best delta BIC a refit of `f` could still reach: chi2 down to
  // dof - 5 sqrt(2 dof), as if the candidate made the model complete.
  double bestReachableDeltaBic(const SessionFit& f) const {
    const double d = static_cast<double>(f.residualCount - f.parameterCount);
    const double floor = std::max(0.0, d - 5.0 * std::sqrt(2.0 * d));
    return deltaBic(floor + f.logVarSum, f.parameterCount);
  }
};

CandidateBaseline candidateBaseline(const PreparedSession& p, const ModelFitStage& modelFit,
                                    const DiagnoseOptions& options) {
  CandidateBaseline b;
  b.subset.cam = p.cam;
  const std::vector<size_t> picked = candidateFrameIndices(p.frames.size(), options.candidateFrames);
  for (size_t f : picked) b.subset.frames.push_back(p.frames[f]);
  b.fit = b.subset.frames.size() == p.frames.size() ? modelFit.fit
                                                    : restrictFit(modelFit.model, p.frames, modelFit.fit, picked);
  b.dof = static_cast<double>(b.fit.residualCount - b.fit.parameterCount);
  b.excess = b.fit.chi2 - b.dof;
  b.l0 = b.fit.chi2 + b.fit.logVarSum;
  b.lnN = std::log(std::max<double>(2.0, static_cast<double>(b.fit.residualCount)));
  return b;
}

// The candidates: every registered effect not in the model and not skipped,
// beyond the base model, with parameters to fit, and (where it needs it) with
// --motion exposure given. In the registry's order (by name).
std::vector<std::unique_ptr<model::Effect>> candidateEffects(const ForwardModel& model,
                                                             const DiagnoseOptions& options) {
  const std::vector<std::string> modelNames = model.names();
  const std::set<std::string> inModel(modelNames.begin(), modelNames.end());
  std::vector<std::unique_ptr<model::Effect>> out;
  for (const auto& name : model::EffectRegistry::instance().names()) {
    if (inModel.count(name) ||
        std::find(options.skipCandidates.begin(), options.skipCandidates.end(), name) != options.skipCandidates.end())
      continue;
    auto probe = model::EffectRegistry::instance().make(name);
    if (!probe || (*probe)->base() || (*probe)->params().empty()) continue;
    if ((*probe)->needsExposureMotion() && !options.motionFromExposure) continue;
    out.push_back(std::move(*probe));
  }
  return out;
}

// One candidate's refits so far.
struct Tried {
  ForwardModel model;
  std::vector<FitFrame> frames;  // set when the candidate's noise goes through its response
  SessionFit fit;
  int iterations = 0;      // over the refits so far
  bool complete = false;   // every refit of the chain converged
  bool continued = false;  // in the last round
};

// Refits a candidate on the baseline's frames: from the effect's starts (`from`
// null) or on from `from`, from the trust region where its last refit ended. A
// candidate that brings a response then has its noise taken through that
// response, and is refit with it.
struct CandidateRefit {
  const PreparedSession& p;
  const ModelFitStage& modelFit;
  const CandidateBaseline& base;
  const DiagnoseOptions& candidateOptions;

  void operator()(Tried& tr, const ModelParams* from, const FitOptions& fo) const {
    DiagnoseOptions o = candidateOptions;
    o.fit = fo;
    FitOptions on = fo;
    on.initialTrustRegionRadius = tr.fit.trustRegionRadius;
    on.warm = &tr.fit.grams;  // where the last refit stopped (unless its sigmas were others)
    tr.fit = from ? fitSession(tr.model, p.cam, base.subset.frames, *from, on)
                  : fitFrom(tr.model, modelFit.model, base.fit.params, base.subset, o, p.typicalDepthM);
    tr.iterations += tr.fit.iterations;
    tr.complete = tr.fit.converged;
    tr.frames.clear();
    if (modelFit.noiseLinear || !hasResponse(tr.model, p.cam, tr.fit.params)) return;
    tr.frames = base.subset.frames;
    if (!assignSigmasThroughResponse(tr.model, p.cam, p.plateaus, tr.fit.params, tr.frames)) {
      tr.frames.clear();
      return;
    }
    on.initialTrustRegionRadius = tr.fit.trustRegionRadius;
    tr.fit = fitSession(tr.model, p.cam, tr.frames, tr.fit.params, on);
    tr.iterations += tr.fit.iterations;
    tr.complete = tr.complete && tr.fit.converged;
  }
};

// The screening rounds: every candidate up to the first screen's iterations,
// the best candidateSecondScreenKeep on to the second screen's, the best one
// on to candidateIterations.
struct Round {
  size_t keep;
  int cap;  // the iterations a candidate has had at the end of the round
};
std::vector<Round> screeningRounds(size_t candidates, const DiagnoseOptions& options) {
  return {{candidates, options.candidateScreenIterations},
          {static_cast<size_t>(std::max(1, options.candidateSecondScreenKeep)),
           options.candidateSecondScreenIterations},
          {1, options.candidateIterations}};
}

// The first round: each candidate added to the model and refit from its starts.
void screenEveryCandidate(const std::vector<std::unique_ptr<model::Effect>>& tried, const CandidateRefit& refit,
                          const FitOptions& fo, const DiagnoseOptions& options,
                          std::vector<std::unique_ptr<Tried>>& fits) {
  for (size_t t = 0; t < tried.size(); ++t) {
    const std::string name = tried[t]->name();
    if (options.progress) options.progress("candidate " + name, static_cast<int>(t), static_cast<int>(tried.size()));
    std::vector<std::string> names(options.addedEffects);
    names.push_back(name);
    auto cm = ForwardModel::create(names);
    if (!cm) continue;
    fits[t] = std::make_unique<Tried>(Tried{std::move(*cm), {}, {}, 0, false, false});
    refit(*fits[t], nullptr, fo);
  }
}

// A later round: the `keep` best candidates by delta BIC so far, refit on from
// where they stopped. The last round takes every candidate whose screened
// delta BIC already says "very strong" (below -10), not the leader alone: a
// verdict comes from converged fits, never from one whose screen stopped it
// in the wrong basin while another led. A candidate that could not overtake
// the leader even if its refit made the model complete is not refined.
void refineLeaders(size_t keep, bool lastRound, const CandidateBaseline& base, const CandidateRefit& refit,
                   const FitOptions& fo, std::vector<std::unique_ptr<Tried>>& fits) {
  auto score = [&](size_t t) { return base.deltaBic(fits[t]->fit); };
  std::vector<size_t> order;
  for (size_t t = 0; t < fits.size(); ++t)
    if (fits[t]) order.push_back(t);
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return score(a) < score(b); });
  if (lastRound)
    keep = std::max<size_t>(keep, static_cast<size_t>(std::count_if(order.begin(), order.end(), [&](size_t t) {
                              return score(t) < kVeryStrongDeltaBic;
                            })));
  order.resize(std::min(order.size(), keep));
  if (order.empty()) return;
  const size_t leader = order.front();
  auto couldLead = [&](size_t t) {
    return t == leader || base.bestReachableDeltaBic(fits[t]->fit) < score(leader);
  };
  order.erase(std::remove_if(order.begin(), order.end(), [&](size_t t) { return !couldLead(t); }), order.end());
  for (size_t t : order) {
    fits[t]->continued = lastRound;
    if (fits[t]->complete) continue;
    const ModelParams from = fits[t]->fit.params;
    refit(*fits[t], &from, fo);
  }
}

// What the diagnosis reports of a candidate's refits. Compared by
// -2 ln L = chi2 + sum ln sigma^2 (the sigmas differ when the candidate brings
// a response). The model is nested in the candidate (at its neutral values the
// effect changes nothing): a refit that stopped above the model (a slow
// approach to a neutral bound) is replaced by the neutral point.
CandidateResult candidateResult(const model::Effect& effect, const Tried& tried, const CandidateBaseline& base) {
  const std::string name = effect.name();
  const ForwardModel& cmodel = tried.model;
  const SessionFit& cf = tried.fit;
  const int block = cmodel.sessionBlock(cmodel.effectIndex(name));
  const auto specs = effect.params();
  CandidateResult c;
  c.effect = name;
  c.converged = tried.complete;
  c.screened = !tried.complete && !tried.continued;
  c.iterations = tried.iterations;
  const bool neutralBetter = cf.chi2 + cf.logVarSum > base.l0;
  const double l1 = neutralBetter ? base.l0 : cf.chi2 + cf.logVarSum;
  const double chi2 = neutralBetter ? base.fit.chi2 : cf.chi2;
  c.deltaBic = base.deltaBic(cf);
  c.chi2DofAfter = chi2 / std::max(1.0, static_cast<double>(cf.residualCount - cf.parameterCount));
  c.excessRemoved = base.excess > 0 ? (base.l0 - l1) / base.excess : 0.0;
  for (size_t j = 0; j < specs.size(); ++j) {
    c.paramNames.push_back(specs[j].name);
    c.values.push_back(neutralBetter ? specs[j].neutral : cf.params.session[block][j]);
    c.sigmas.push_back(cf.sigmas.session[block][j]);
  }
  BM_LOG(Diagnose, Info) << "candidate " << name << ": delta BIC " << c.deltaBic << ", chi2/dof " << c.chi2DofAfter
                         << " (" << c.iterations << " iterations"
                         << (c.converged ? "" : c.screened ? ", screened" : ", at the iteration cap") << ")";
  return c;
}

}  // namespace

CandidatesStage candidatesStage(const PreparedSession& p, const ModelFitStage& modelFit,
                                const DiagnoseOptions& options) {
  // Every candidate effect refit jointly with the frames of the baseline and
  // compared with the model on the same frames. Each is screened with a few
  // iterations (a refit can only lower its chi2, so a screened delta BIC is an
  // upper bound); the best ones, where a screen stopped them, go on (rounds),
  // each refit on from where it stopped, with the model's noise again (a
  // response's noise is then taken at the new response).
  DiagnoseOptions candidateOptions = options;
  candidateOptions.fit.maxIterations = options.candidateIterations;
  const CandidateBaseline base = candidateBaseline(p, modelFit, options);
  const std::vector<std::unique_ptr<model::Effect>> tried = candidateEffects(modelFit.model, options);
  const CandidateRefit refit{p, modelFit, base, candidateOptions};
  std::vector<std::unique_ptr<Tried>> fits(tried.size());
  const std::vector<Round> rounds = screeningRounds(tried.size(), options);
  int done = 0;  // iterations given to every candidate still in the running
  for (size_t k = 0; k < rounds.size(); ++k) {
    const int cap = std::min(rounds[k].cap, options.candidateIterations);
    if (cap <= done) continue;
    FitOptions fo = candidateOptions.fit;
    fo.maxIterations = cap - done;
    if (done == 0)
      screenEveryCandidate(tried, refit, fo, options, fits);
    else
      refineLeaders(rounds[k].keep, k + 1 == rounds.size(), base, refit, fo, fits);
    done = cap;
  }
  CandidatesStage out;
  out.frames = static_cast<int>(base.subset.frames.size());
  out.baseChi2Dof = base.fit.chi2Dof;
  out.baseDof = base.dof;
  for (size_t t = 0; t < fits.size(); ++t)
    if (fits[t]) out.candidates.push_back(candidateResult(*tried[t], *fits[t], base));
  std::sort(out.candidates.begin(), out.candidates.end(),
            [](const CandidateResult& a, const CandidateResult& b) { return a.deltaBic < b.deltaBic; });
  return out;
}

double excessBeyondFloorRemoved(const CandidateResult& c, double baseChi2Dof) {
  // excessRemoved is the gain over chi2 - dof; the same gain over the excess beyond the floor.
  const double excess = baseChi2Dof - 1.0, beyond = excess - kModelFloorChi2Dof;
  if (!(c.excessRemoved > 0)) return 0.0;
  return beyond > 0 ? c.excessRemoved * excess / beyond : 1.0;
}

double noiseBoundChi2Dof(double dof, int noiseSamples) {
  const double spread2 = 2.0 / std::max(1.0, dof) + (noiseSamples > 0 ? 2.0 / noiseSamples : 0.0);
  return 1.0 + kModelFloorChi2Dof + kNoiseBoundSigmas * std::sqrt(spread2);
}

int noiseSamplesOf(const DiagnoseResult& r) { return r.noiseLinear ? r.noiseLinear->samples : r.noise.samples; }

namespace {

// "1.0321 for 71015 degrees of freedom and a noise measured on 120000 plateau
// pairs (1 + 0.01 model floor + 3 sqrt(2 / dof + 2 / pairs))"
std::string boundText(double bound, double dof, int noiseSamples) {
  std::ostringstream o;
  o << bound << " for " << static_cast<long long>(std::llround(dof)) << " degrees of freedom";
  if (noiseSamples > 0) o << " and a noise measured on " << noiseSamples << " plateau pairs";
  o << " (1 + " << kModelFloorChi2Dof << " model floor + " << kNoiseBoundSigmas << " sqrt(2 / dof"
    << (noiseSamples > 0 ? " + 2 / pairs" : "") << "))";
  return o.str();
}

// The structure scores, highest first: "horizontal_asymmetry 7.2, tail_excess 2.1, ...".
std::string scoresText(const StructureScores& s) {
  std::vector<std::pair<double, const char*>> v = {{s.profileAsymmetry, "profile_asymmetry"},
                                                   {s.tailExcess, "tail_excess"},
                                                   {s.widthVsPosition, "width_vs_position"},
                                                   {s.sideCurvature, "side_curvature"},
                                                   {s.levelVariation, "level_variation"},
                                                   {s.horizontalAsymmetry, "horizontal_asymmetry"}};
  std::stable_sort(v.begin(), v.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  std::ostringstream o;
  o.precision(3);
  for (size_t i = 0; i < v.size(); ++i) o << (i ? ", " : "") << v[i].second << " " << v[i].first;
  return o.str();
}

}  // namespace

Verdict verdictStage(const SessionFit& fit, const CandidatesStage& c, size_t frameCount,
                     const std::vector<std::string>& model, std::vector<LadderStep>& ladder,
                     const StructureScores* scores, int noiseSamples) {
  Verdict verdict;
  double dof = std::max(1.0, static_cast<double>(fit.residualCount - fit.parameterCount));
  const CandidateResult* named = nullptr;
  for (const auto& k : c.candidates) {
    if (k.deltaBic <= kVerdictDeltaBic && c.baseChi2Dof - k.chi2DofAfter >= kVerdictMinChi2DofDrop &&
        excessBeyondFloorRemoved(k, c.baseChi2Dof) >= kVerdictExcessFraction) {
      named = &k;
      break;
    }
  }
  double after = fit.chi2Dof;
  std::ostringstream why;
  if (named) {
    verdict.missingEffect = named->effect;
    after = named->chi2DofAfter;
    dof = std::max(1.0, c.baseDof);
    why << named->effect << ": delta BIC " << named->deltaBic << ", "
        << describeExcessRemoved(*named, c.baseChi2Dof, c.baseDof, noiseSamples) << " ("
        << 100.0 * excessBeyondFloorRemoved(*named, c.baseChi2Dof) << " % of the excess beyond the model floor "
        << kModelFloorChi2Dof << "), chi2/dof " << c.baseChi2Dof << " -> " << after << " (a drop of "
        << c.baseChi2Dof - after << ", more than the model floor)";
    const bool subset = c.frames < static_cast<int>(frameCount);
    if (subset) why << " (on " << c.frames << " of " << frameCount << " frames)";
    std::string label = "+" + named->effect + " (verdict";
    if (subset) label += ", " + std::to_string(c.frames) + " frames";
    ladder.push_back({label + ")", model, named->chi2DofAfter, 0});
    ladder.back().model.push_back(named->effect);
  } else if (!c.candidates.empty()) {
    why << "no candidate passes delta BIC <= " << kVerdictDeltaBic << " with a drop in chi2/dof >= "
        << kVerdictMinChi2DofDrop << " and >= " << 100 * kVerdictExcessFraction
        << " % of the excess chi2 beyond the model floor removed";
  } else {
    why << "no candidate was tried";
  }
  const double bound = noiseBoundChi2Dof(dof, noiseSamples);
  verdict.chi2Dof = after, verdict.dof = dof, verdict.noiseSamples = noiseSamples, verdict.boundChi2Dof = bound;
  verdict.unexplained = after > bound;
  if (verdict.unexplained) {
    why << "; residuals remain unexplained: chi2/dof " << after << (named ? " with it" : "")
        << " is above what the noise explains, " << boundText(bound, dof, noiseSamples);
    if (scores) why << "; structure scores (about 0..3 for a complete model): " << scoresText(*scores);
  } else {
    why << "; " << (named ? "with it nothing else is missing" : "nothing is missing") << ": chi2/dof " << after
        << " is within what the noise explains, " << boundText(bound, dof, noiseSamples);
  }
  verdict.reason = why.str();
  return verdict;
}

void frameStage(const PreparedSession& p, const ModelFitStage& modelFit, bool motionFromExposure,
                std::vector<FrameDiagnosis>& diag) {
  const ForwardModel& model = modelFit.model;
  const SessionFit& fit = modelFit.fit;
  const double* sessionParams[32];
  for (int b = 0; b < model.sessionBlockCount(); ++b) sessionParams[b] = fit.params.session[b].data();
  for (size_t f = 0; f < p.frames.size(); ++f) {
    FrameDiagnosis& d = diag[p.frameOfInput[f]];
    double c2 = 0, ss = 0;
    for (size_t i = 0; i < p.frames[f].pixels.size(); ++i) {
      const double r = fit.residualsDn[f][i];
      c2 += std::pow(r / p.frames[f].pixels[i].sigma, 2), ss += r * r;
    }
    const double n = static_cast<double>(p.frames[f].pixels.size());
    d.pixels = static_cast<int>(n);
    d.chi2Dof = c2 / std::max(1.0, n - model.frameParamCount());
    d.rmsDn = std::sqrt(ss / std::max(1.0, n));
    for (size_t i = 0; i < model.effects().size(); ++i) {
      if (model.frameOffset(i) < 0) continue;
      const auto specs = model.effects()[i]->params();
      for (size_t k = 0; k < specs.size(); ++k)
        d.params.push_back({specs[k].name, fit.params.frames[f][model.frameOffset(i) + k]});
    }
    if (motionFromExposure) {
      // l as the fitted model predicts it from the exposure: whatever effects shape it.
      const auto state = model.prepare(p.cam, p.frames[f].context, fit.params.frames[f].data(), sessionParams);
      d.lPredictedPx = model.centrePsf(state).lPx;
    } else {
      d.lMeasuredPx = std::nan("");
    }
  }
}

namespace {

// A stage's work, with any exception it throws (out of memory in a fit, a
// library's error) turned into a Status naming the stage: whole-session work
// has no frame to blame, so the verb fails with that message.
template <typename F>
auto inStage(const char* name, F&& f) -> decltype(f()) {
  return statusFromExceptions(std::string("diagnose stage '") + name + "'", [&] {
    failpoint(std::string("diagnose.") + name);
    return f();
  });
}

}  // namespace

Expected<DiagnoseResult> diagnoseSession(const InputSession& session, const DiagnoseOptions& options) {
  DiagnoseResult result;
  result.motionFromExposure = options.motionFromExposure;
  // The model is checked before the (slow) per-frame estimates.
  for (const auto& name : options.addedEffects) {
    BM_ASSIGN_OR_RETURN(auto e, model::EffectRegistry::instance().make(name));
    if (e->base()) return invalidArgument("effect \"" + name + "\" is in the base model already");
    if (e->needsExposureMotion() && !options.motionFromExposure)
      return invalidArgument("effect \"" + name + "\" needs --motion exposure");
  }
  BM_RETURN_IF_ERROR(ForwardModel::create(options.addedEffects).status());
  using Clock = std::chrono::steady_clock;
  auto seconds = [](Clock::time_point a) { return std::chrono::duration<double>(Clock::now() - a).count(); };
  auto t0 = Clock::now();
  double cpu0 = processCpuSeconds();
  // A stage's wall and CPU time (the CPU over the wall: the cores it kept busy).
  auto stage = [&](const char* name, double wall) {
    const double cpu = processCpuSeconds();
    BM_LOG(Diagnose, Debug) << name << ": " << wall << " s, CPU " << cpu - cpu0 << " s";
    cpu0 = cpu;
  };

  std::vector<FrameDiagnosis> diag;
  BM_ASSIGN_OR_RETURN(PreparedSession p, inStage("estimates", [&] { return estimateStage(session, options, diag); }));
  result.estimateSeconds = seconds(t0);
  stage("estimates", result.estimateSeconds);
  t0 = Clock::now();
  result.fullScale = p.cam.fullScale;
  BM_ASSIGN_OR_RETURN(result.noise, inStage("noise", [&] { return noiseStage(p); }));
  result.noiseSigmaMidDn = result.noise.sigmaDn(0.5 * p.cam.fullScale);

  if (options.progress) options.progress("fitting the model", 0, 1);
  BM_ASSIGN_OR_RETURN(ModelFitStage modelFit, inStage("model_fit", [&] { return modelFitStage(p, result.noise, options); }));
  result.noiseLinear = modelFit.noiseLinear;
  result.model = modelFit.model.names();
  // The result's copy of the fit without its per-pixel vectors (a frame's
  // worth each; the analysis keeps what is shown of them).
  {
    SessionFit& f = modelFit.fit;
    auto residuals = std::move(f.residualsDn);
    auto predicted = std::move(f.predictedDn);
    auto grams = std::move(f.grams);
    result.fit = f;
    f.residualsDn = std::move(residuals), f.predictedDn = std::move(predicted), f.grams = std::move(grams);
    result.fit.residualsDn.assign(f.residualsDn.size(), {});
    result.fit.predictedDn.assign(f.predictedDn.size(), {});
    result.fit.grams.clear();
  }
  result.params = paramTable(modelFit.model, modelFit.fit);
  result.ladder = modelFit.ladder;
  {
    const auto ta = Clock::now();
    BM_RETURN_IF_ERROR(inStage("residual_analysis", [&] {
      result.analysis = analyseResiduals(modelFit.model, p.cam, p.frames, modelFit.fit, options.fit.threads);
      return Status::ok();
    }));
    BM_LOG(Diagnose, Debug) << "residual analysis: " << seconds(ta) << " s";
  }
  result.fitSeconds = seconds(t0);
  stage("model fit", result.fitSeconds);

  t0 = Clock::now();
  CandidatesStage candidates;
  if (options.candidates) {
    BM_ASSIGN_OR_RETURN(candidates, inStage("candidates", [&]() -> Expected<CandidatesStage> {
                          return candidatesStage(p, modelFit, options);
                        }));
  }
  result.candidates = candidates.candidates;
  result.candidateFrames = candidates.frames;
  result.candidateBaseChi2Dof = candidates.baseChi2Dof;
  result.candidateBaseDof = candidates.baseDof;
  result.candidatesSeconds = seconds(t0);
  stage("candidates", result.candidatesSeconds);

  BM_RETURN_IF_ERROR(inStage("verdict", [&] {
    result.verdict =
        verdictStage(modelFit.fit, candidates, p.frames.size(), result.model, result.ladder, &result.analysis.scores,
                     noiseSamplesOf(result));
    frameStage(p, modelFit, options.motionFromExposure, diag);
    return Status::ok();
  }));
  result.frames = std::move(diag);
  return result;
}

namespace {

// The cases of describeExcessRemoved; `noExcess` when the model on the
// candidates' frames is within what the noise explains.
enum class Removed { kNoExcess, kNone, kPart, kAll, kBeyond };

Removed removedCase(const CandidateResult& c, bool noExcess) {
  if (!(c.excessRemoved > 0.0005)) return noExcess ? Removed::kNoExcess : Removed::kNone;
  if (c.excessRemoved < 1.0) return Removed::kPart;
  return c.excessRemoved <= 1.05 ? Removed::kAll : Removed::kBeyond;
}

std::string describe(const CandidateResult& c, bool noExcess, double baseChi2Dof, double bound) {
  std::ostringstream o;
  const double percent = 100.0 * c.excessRemoved;
  switch (removedCase(c, noExcess)) {
    case Removed::kNoExcess:
      o << "there was no excess chi2 to remove (the model's chi2/dof " << baseChi2Dof
        << " is within what the noise explains, " << bound << ")";
      if (c.deltaBic < 0) o << "; what it gains is within the noise";
      return o.str();
    case Removed::kNone:
      o << "removes none of the excess chi2";
      if (c.deltaBic < 0)
        o << " (its gain is in the noise it predicts: the pixels' sigmas change with it, and so does the likelihood)";
      else
        o << " (it does not help here)";
      break;
    case Removed::kPart:
      o << "removes " << percent << " % of the excess chi2";
      break;
    case Removed::kAll:
      o << "removes all of the excess chi2 (" << percent << " %: it fits a little noise too)";
      break;
    case Removed::kBeyond:
      o << "removes all of the excess chi2 (its likelihood gains more than the excess: the noise it predicts "
           "changes too)";
      break;
  }
  if (noExcess)  // what it removes is an excess the noise explains
    o << "; the model's chi2/dof " << baseChi2Dof << " was within what the noise explains, " << bound;
  return o.str();
}

}  // namespace

std::string describeExcessRemoved(const CandidateResult& c) { return describe(c, false, 0, 0); }

std::string describeExcessRemoved(const CandidateResult& c, double baseChi2Dof, double baseDof, int noiseSamples) {
  const double bound = noiseBoundChi2Dof(baseDof, noiseSamples);
  return describe(c, baseDof > 0 && baseChi2Dof <= bound, baseChi2Dof, bound);
}

std::string excessRemovedCell(const CandidateResult& c, double baseChi2Dof, double baseDof, int noiseSamples) {
  const bool noExcess = baseDof > 0 && baseChi2Dof <= noiseBoundChi2Dof(baseDof, noiseSamples);
  std::ostringstream o;
  o.precision(3);
  switch (removedCase(c, noExcess)) {
    case Removed::kNoExcess: return "no excess";
    case Removed::kNone: return "none";
    case Removed::kPart: o << 100.0 * c.excessRemoved << " %"; return o.str();
    case Removed::kAll: o << "all (" << 100.0 * c.excessRemoved << " %)"; return o.str();
    case Removed::kBeyond: return "all";
  }
  return "";
}

}  // namespace blurmatch::estimation::diagnose

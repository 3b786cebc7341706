#include "estimation/diagnose/session_fit.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstring>
#include <functional>
#include <memory>
#include <limits>
#include <sstream>
#include <thread>

#include <Eigen/Dense>
#include <ceres/ceres.h>

#include "config/log.h"
#include "config/parallel.h"

namespace blurmatch::estimation::diagnose {
namespace {

using model::ForwardModel;
using model::ModelCamera;
using model::kPoseParams;

// One residual block per frame: every selected pixel of the frame.
// params[0] = the frame block (pose rvec, tvec, then the frame-scope effects'
// parameters), params[1..] = the session blocks in model order.
struct FrameResidual {
  const ForwardModel* model;
  const ModelCamera* cam;
  const FitFrame* frame;
  int sessionBlocks;
  template <typename T>
  bool operator()(T const* const* params, T* residuals) const {
    const T* session[32];
    for (int b = 0; b < sessionBlocks; ++b) session[b] = params[1 + b];
    const auto state = model->prepare(*cam, frame->context, params[0], session);
    for (size_t i = 0; i < frame->pixels.size(); ++i) {
      const auto& px = frame->pixels[i];
      residuals[i] = (T(px.value) - model->predict(*cam, state, px)) / px.sigma;
    }
    return true;
  }
};

// FNV-1a's step over 64-bit words of the pixels' positions, kinds, values and
// sigmas (a word that differs changes it): two fits see the same pixels when it agrees.
uint64_t pixelsKey(const FitFrame& frame) {
  uint64_t h = 1469598103934665603ull;
  auto mix = [&h](uint64_t w) { h = (h ^ w) * 1099511628211ull; };
  for (const auto& px : frame.pixels) {
    mix((static_cast<uint64_t>(static_cast<uint32_t>(px.u)) << 32) | static_cast<uint32_t>(px.v));
    mix(static_cast<uint64_t>(static_cast<uint8_t>(px.kind)));
    uint64_t w;
    std::memcpy(&w, &px.value, sizeof w);
    mix(w);
    std::memcpy(&w, &px.sigma, sizeof w);
    mix(w);
  }
  return h;
}

std::vector<double> concatenated(double const* const* params, const std::vector<int32_t>& sizes) {
  std::vector<double> at;
  for (size_t b = 0; b < sizes.size(); ++b) at.insert(at.end(), params[b], params[b] + sizes[b]);
  return at;
}

// The frame's residuals and Jacobian: values in double; derivatives from the
// model's linearization (Jets over the pose for the geometry only), or, where
// the model needs them (a fitted distortion, taps), Jets over every parameter.
//
// `threads` > 1 splits the frame's pixels between threads (each residual and
// Jacobian row is written by one of them, so the result does not depend on the
// split): the joint fits run Ceres itself on one thread, whose multithreaded
// sums over residual blocks come out in whatever order the threads finish and
// so made a fit's path (and a candidate's iterations) vary from run to run.
//
// `compress`: the frame's n residuals reach Ceres as the P + 1 rows of a square
// root F of the Gram matrix G = [J | r]^T [J | r] (P the block's parameters):
// F^T F = G, from G's eigendecomposition after scaling its diagonal to 1. The
// cost (|F e|^2 = |r|^2, e the last unit vector) and the Gauss-Newton model
// (|F (d, 1)|^2 = |J d + r|^2 for every step d) are the same, so the fit is;
// Ceres's linear algebra then works on P + 1 rows a frame instead of thousands
// (its Schur and normal-equation solvers form J^T J anyway). Residual-only
// evaluations return the cost alone (|r| in the first row), all that Ceres
// takes from them.
//
// `gram` (optional): receives G and the parameters at every Jacobian
// evaluation, so that the uncertainties after the fit need no Jacobian of
// their own; `warm` (optional): a previous fit's G for this frame, used instead
// of an evaluation where it was taken at the same point (FitOptions::warm).
class FrameCost final : public ceres::CostFunction {
 public:
  FrameCost(const ForwardModel& model, const ModelCamera& cam, const FitFrame& frame, int threads, bool compress,
            FrameGram* gram = nullptr, const FrameGram* warm = nullptr)
      : model_(model), cam_(cam), frame_(frame), threads_(std::max(1, threads)), gram_(gram), warm_(warm) {
    if (gram_ || warm_) key_ = pixelsKey(frame);
    if (warm_ && (warm_->model != &model || warm_->pixelsKey != key_ || warm_->at.empty())) warm_ = nullptr;
    auto* generic = new ceres::DynamicAutoDiffCostFunction<FrameResidual, model::kJetStride>(
        new FrameResidual{&model, &cam, &frame, model.sessionBlockCount()});
    generic->AddParameterBlock(model.frameParamCount());
    for (int b = 0; b < model.sessionBlockCount(); ++b) generic->AddParameterBlock(model.sessionBlockSize(b));
    generic->SetNumResiduals(static_cast<int>(frame.pixels.size()));
    generic_.reset(generic);
    *mutable_parameter_block_sizes() = generic_->parameter_block_sizes();
    params_ = 0;
    for (int32_t w : parameter_block_sizes()) params_ += w;
    compressed_ = compress && frame.pixels.size() > static_cast<size_t>(params_ + 1);
    set_num_residuals(compressed_ ? params_ + 1 : generic_->num_residuals());
  }

  bool Evaluate(double const* const* params, double* residuals, double** jacobians) const override {
    const size_t n = frame_.pixels.size();
    const int nb = model_.sessionBlockCount();
    if (!jacobians) {
      // The bounded LM's line search and its step evaluate the same point in
      // turn (the full step again after a failed search, so the last two are
      // kept): the second time comes from the cache.
      std::vector<double> at = concatenated(params, parameter_block_sizes());
      const size_t out = static_cast<size_t>(num_residuals());
      for (const auto& c : cache_)
        if (at == c.at && c.residuals.size() == out) {
          std::copy(c.residuals.begin(), c.residuals.end(), residuals);
          return true;
        }
      const double* session[32];
      for (int b = 0; b < nb; ++b) session[b] = params[1 + b];
      const auto state = model_.prepare(cam_, frame_.context, params[0], session);
      // Compressed: the sum of squares by blocks, added in block order (the same whatever the threads).
      std::vector<double> blockSums(compressed_ ? blockCount(n) : 0, 0.0);
      forChunks(n, [&](size_t first, size_t last) {
        double sum = 0;
        for (size_t i = first; i < last; ++i) {
          const auto& px = frame_.pixels[i];
          const double r = (px.value - model_.predict(cam_, state, px)) / px.sigma;
          if (compressed_) sum += r * r;
          else residuals[i] = r;
        }
        if (compressed_) blockSums[first / kBlock] = sum;
      });
      if (compressed_) {
        double sum = 0;
        for (double x : blockSums) sum += x;
        std::fill(residuals, residuals + out, 0.0);
        residuals[0] = std::sqrt(sum);
      }
      auto& slot = cache_[next_++ % cache_.size()];
      slot.at = std::move(at);
      slot.residuals.assign(residuals, residuals + out);
      return true;
    }
    return compressed_ ? evaluateCompressed(params, residuals, jacobians) : evaluatePixels(params, residuals, jacobians);
  }

  // G = [J | r]^T [J | r] at `params` (every block); false if the model cannot be evaluated there.
  bool gramAt(double const* const* params, Eigen::MatrixXd& g) const {
    if (warm_ && warm_->at == concatenated(params, parameter_block_sizes())) {
      g = warm_->g;
      if (gram_) {
        gram_->at = warm_->at, gram_->g = warm_->g, gram_->model = warm_->model, gram_->pixelsKey = key_;
        gram_->predicted.clear();  // the statistics' predictions come from their own pass then
      }
      warm_ = nullptr;  // once: the fit goes on from there
      return true;
    }
    std::vector<double> predicted;
    if (gramFromLinearization(params, g, gram_ ? &predicted : nullptr)) {
      if (gram_) {
        gram_->at = concatenated(params, parameter_block_sizes()), gram_->g = g, gram_->model = &model_;
        gram_->pixelsKey = key_, gram_->predicted = std::move(predicted), ++gram_->evaluated;
      }
      return true;
    }
    // The generic Jets: every pixel's row, then G.
    const size_t n = frame_.pixels.size();
    const int P = params_;
    std::vector<double> r(n);
    std::vector<double*> blockJac;
    std::vector<std::vector<double>> blocks(parameter_block_sizes().size());
    for (size_t b = 0; b < blocks.size(); ++b) {
      blocks[b].resize(n * parameter_block_sizes()[b]);
      blockJac.push_back(blocks[b].data());
    }
    if (!evaluatePixels(params, r.data(), blockJac.data(), gram_ ? &predicted : nullptr)) return false;
    Eigen::MatrixXd a(static_cast<Eigen::Index>(n), P + 1);
    int col = 0;
    for (size_t b = 0; b < blocks.size(); ++b) {
      const int w = parameter_block_sizes()[b];
      a.middleCols(col, w) = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
          blocks[b].data(), static_cast<Eigen::Index>(n), w);
      col += w;
    }
    a.col(P) = Eigen::Map<const Eigen::VectorXd>(r.data(), static_cast<Eigen::Index>(n));
    g = Eigen::MatrixXd::Zero(P + 1, P + 1);
    g.selfadjointView<Eigen::Lower>().rankUpdate(a.transpose());
    for (int i = 0; i <= P; ++i)
      for (int j = i + 1; j <= P; ++j) g(i, j) = g(j, i);
    if (gram_) {
      gram_->at = concatenated(params, parameter_block_sizes()), gram_->g = g, gram_->model = &model_;
      gram_->pixelsKey = key_, gram_->predicted = std::move(predicted), ++gram_->evaluated;
    }
    return true;
  }

 private:
  // Every pixel's residual and Jacobian row (all requested blocks).
  // `predicted` (optional): each pixel's prediction (DN), where the model's
  // linearization serves (left empty where the generic Jets do).
  bool evaluatePixels(double const* const* params, double* residuals, double** jacobians,
                      std::vector<double>* predicted = nullptr) const {
    const size_t n = frame_.pixels.size();
    const int nb = model_.sessionBlockCount();
    ForwardModel::Linearization lin;
    if (predicted) predicted->clear();
    if (!model_.linearize(cam_, frame_.context, params[0], params + 1, lin))
      return generic_->Evaluate(params, residuals, jacobians);
    if (predicted) predicted->resize(n);
    const int nf = model_.frameParamCount();
    forChunks(n, [&](size_t first, size_t last) {
      std::vector<double> dFrame(nf);
      std::vector<std::vector<double>> dSession(nb);
      std::vector<double*> dSessionPtr(nb, nullptr);
      for (int b = 0; b < nb; ++b)
        if (jacobians[1 + b]) dSession[b].resize(model_.sessionBlockSize(b)), dSessionPtr[b] = dSession[b].data();
      for (size_t i = first; i < last; ++i) {
        const auto& px = frame_.pixels[i];
        const double inv = 1.0 / px.sigma;
        const double pred = model_.predictWithDerivatives(cam_, lin, px, dFrame.data(), dSessionPtr.data());
        residuals[i] = (px.value - pred) * inv;
        if (predicted) (*predicted)[i] = pred;
        if (jacobians[0])
          for (int k = 0; k < nf; ++k) jacobians[0][i * nf + k] = -dFrame[k] * inv;
        for (int b = 0; b < nb; ++b)
          if (jacobians[1 + b]) {
            const int w = model_.sessionBlockSize(b);
            for (int j = 0; j < w; ++j) jacobians[1 + b][i * w + j] = -dSession[b][j] * inv;
          }
      }
    });
    return true;
  }

  // The Gram matrix of [J | r], then its square root F (F^T F = G): the
  // diagonal scaled to 1 (exact in the scaling), G_s = V diag(lambda) V^T, F = diag(sqrt lambda) V^T D.
  bool evaluateCompressed(double const* const* params, double* residuals, double** jacobians) const {
    const int P = params_;
    Eigen::MatrixXd g;
    if (!gramAt(params, g)) return false;
    Eigen::VectorXd d = g.diagonal().cwiseMax(0.0).cwiseSqrt();
    for (Eigen::Index k = 0; k <= P; ++k)
      if (!(d(k) > 0)) d(k) = 1.0;
    const Eigen::MatrixXd gs = d.cwiseInverse().asDiagonal() * g * d.cwiseInverse().asDiagonal();
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(gs);
    if (es.info() != Eigen::Success) return false;
    Eigen::MatrixXd f =
        es.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal() * es.eigenvectors().transpose() * d.asDiagonal();
    // A parameter the pixels do not see (theta at l = 0) keeps an exactly zero
    // column: the decomposition's roundoff (1e-8 after the square root) would
    // otherwise give it a spurious curvature, and the solver steps of 70.
    for (Eigen::Index k = 0; k < P; ++k)
      if (!(g(k, k) > 0)) f.col(k).setZero();
    for (int k = 0; k <= P; ++k) residuals[k] = f(k, P);
    int col = 0;
    for (size_t b = 0; b < parameter_block_sizes().size(); ++b) {
      const int w = parameter_block_sizes()[b];
      if (jacobians[b])
        for (int k = 0; k <= P; ++k)
          for (int j = 0; j < w; ++j) jacobians[b][k * w + j] = f(k, col + j);
      col += w;
    }
    return true;
  }

  // G = [J | r]^T [J | r] from the model's linearization, without the n rows
  // at once: each block of forChunks fills its rows (P + 1 wide) and takes
  // their Gram matrix, and those are added in block order (the same whatever
  // the threads). `predicted` (optional): each pixel's prediction (DN). False
  // where the model needs the generic Jets.
  bool gramFromLinearization(double const* const* params, Eigen::MatrixXd& g, std::vector<double>* predicted) const {
    const size_t n = frame_.pixels.size();
    const int nb = model_.sessionBlockCount();
    ForwardModel::Linearization lin;
    if (!model_.linearize(cam_, frame_.context, params[0], params + 1, lin)) return false;
    if (predicted) predicted->resize(n);
    const int nf = model_.frameParamCount(), P = params_;
    std::vector<Eigen::MatrixXd> partial(blockCount(n));
    forChunks(n, [&](size_t first, size_t last) {
      Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> a(static_cast<Eigen::Index>(last - first),
                                                                               P + 1);
      std::vector<double> dFrame(nf);
      std::vector<std::vector<double>> dSession(nb);
      std::vector<double*> dSessionPtr(nb);
      for (int b = 0; b < nb; ++b) dSession[b].resize(model_.sessionBlockSize(b)), dSessionPtr[b] = dSession[b].data();
      for (size_t i = first; i < last; ++i) {
        const auto& px = frame_.pixels[i];
        const double inv = 1.0 / px.sigma;
        const double pred = model_.predictWithDerivatives(cam_, lin, px, dFrame.data(), dSessionPtr.data());
        double* row = a.row(static_cast<Eigen::Index>(i - first)).data();
        int col = 0;
        for (int k = 0; k < nf; ++k) row[col++] = -dFrame[k] * inv;
        for (int b = 0; b < nb; ++b)
          for (double d : dSession[b]) row[col++] = -d * inv;
        row[P] = (px.value - pred) * inv;
        if (predicted) (*predicted)[i] = pred;
      }
      Eigen::MatrixXd& gb = partial[first / kBlock];
      gb = Eigen::MatrixXd::Zero(P + 1, P + 1);
      gb.selfadjointView<Eigen::Lower>().rankUpdate(a.transpose());
    });
    g = Eigen::MatrixXd::Zero(P + 1, P + 1);
    for (const auto& gb : partial) g.triangularView<Eigen::Lower>() += gb;
    for (int i = 0; i <= P; ++i)
      for (int j = i + 1; j <= P; ++j) g(i, j) = g(j, i);
    return true;
  }

  // f(first, last) over [0, n) in blocks of kBlock (first a multiple of it),
  // taken in turn by threads_ threads (edge pixels cost several times a
  // plateau's, and halves of a frame hold different shares of them); in order
  // on the calling thread for a small frame or one thread.
  static constexpr size_t kBlock = 512;
  static size_t blockCount(size_t n) { return (n + kBlock - 1) / kBlock; }
  template <typename F>
  void forChunks(size_t n, F&& f) const {
    if (n < 4096 || threads_ < 2) {
      for (size_t first = 0; first < n; first += kBlock) f(first, std::min(n, first + kBlock));
      return;
    }
    parallelFor(blockCount(n), threads_, [&](size_t b) { f(b * kBlock, std::min(n, (b + 1) * kBlock)); });
  }

  const ForwardModel& model_;
  const ModelCamera& cam_;
  const FitFrame& frame_;
  int threads_;
  int params_ = 0;
  bool compressed_ = false;
  FrameGram* gram_;
  mutable const FrameGram* warm_;
  uint64_t key_ = 0;
  std::unique_ptr<ceres::CostFunction> generic_;
  // The last two residual-only evaluations (one thread evaluates a residual block at a time).
  struct Cached {
    std::vector<double> at, residuals;
  };
  mutable std::array<Cached, 2> cache_;
  mutable size_t next_ = 0;
};

// The cost of a frame: compressed for the solver, per pixel for the residuals and uncertainties.
FrameCost* makeCost(const ForwardModel& model, const ModelCamera& cam, const FitFrame& frame, int threads = 1,
                    bool compress = false, FrameGram* gram = nullptr, const FrameGram* warm = nullptr) {
  return new FrameCost(model, cam, frame, threads, compress, gram, warm);
}

// Bounds and fixed parameters of a frame block.
void constrainFrame(const ForwardModel& model, const FitFrame& frame, ceres::Problem& problem, double* block) {
  std::vector<int> fixed;
  for (size_t i = 0; i < model.effects().size(); ++i) {
    const int off = model.frameOffset(i);
    if (off < 0) continue;
    const auto specs = model.effects()[i]->params();
    for (size_t k = 0; k < specs.size(); ++k) {
      if (specs[k].lower > -1e8) problem.SetParameterLowerBound(block, off + static_cast<int>(k), specs[k].lower);
      if (specs[k].upper < 1e8) problem.SetParameterUpperBound(block, off + static_cast<int>(k), specs[k].upper);
    }
    if (model.effects()[i]->frameParamsFromExposure() && frame.context.motionFromExposure)
      for (size_t k = 0; k < specs.size(); ++k) fixed.push_back(off + static_cast<int>(k));
  }
  if (!fixed.empty()) problem.SetManifold(block, new ceres::SubsetManifold(model.frameParamCount(), fixed));
}

std::vector<int> fixedFrameParams(const ForwardModel& model, const FitFrame& frame) {
  std::vector<int> fixed;
  if (!frame.context.motionFromExposure) return fixed;
  for (size_t i = 0; i < model.effects().size(); ++i)
    if (model.effects()[i]->frameParamsFromExposure() && model.frameOffset(i) >= 0)
      for (size_t k = 0; k < model.effects()[i]->params().size(); ++k)
        fixed.push_back(model.frameOffset(i) + static_cast<int>(k));
  return fixed;
}

// Stops the fit once a step lowers chi2 by less than `tolerance` times the
// reduced chi2 (at least 1), or once a full Gauss-Newton step from the current
// point would (`decrement`, NaN when unknown; a frame parameter at a bound that
// the step would push beyond it is held there): the parameters then move by a small fraction of
// their uncertainty (sigmas scale with the square root of the reduced chi2),
// where a relative tolerance on the cost would go on for a misspecified
// model's large chi2, and the last step's confirmation costs a Jacobian.
class Chi2Tolerance final : public ceres::IterationCallback {
 public:
  Chi2Tolerance(double tolerance, double dof, std::function<double()> decrement)
      : tolerance_(tolerance), dof_(std::max(1.0, dof)), decrement_(std::move(decrement)) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& it) override {
    if (!it.step_is_successful) return ceres::SOLVER_CONTINUE;
    const double reduced = std::max(1.0, 2.0 * it.cost / dof_);
    const double bar = tolerance_ * reduced;
    std::ostringstream m;
    if (it.iteration > 0 && 2.0 * it.cost_change < bar) {
      m << "chi2 tolerance reached: the last step lowered chi2 by " << 2.0 * it.cost_change;
    } else if (const double d = decrement_ ? decrement_() : std::nan(""); d < bar) {
      m << "chi2 tolerance reached: a Gauss-Newton step would lower chi2 by " << d;
    } else {
      return ceres::SOLVER_CONTINUE;
    }
    m << " (< " << tolerance_ << " x chi2/dof " << reduced << ")";
    message = m.str();
    return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
  }
  std::string message;  // set when it stopped the fit

 private:
  double tolerance_, dof_;
  std::function<double()> decrement_;
};

// The chi2 decrease of a full Gauss-Newton step, from the frames' Gram
// matrices (each at the current point): the frame blocks less their fixed
// parameters, and the session blocks (their Schur complement) unless held.
// NaN when a frame has none.
double gaussNewtonDecrement(const ForwardModel& model, const FitFrame* frames, const FrameGram* grams, size_t count,
                            bool sessionFree) {
  const int pf = model.frameParamCount();
  std::vector<double> lower(pf, -1e300), upper(pf, 1e300);
  for (size_t i = 0; i < model.effects().size(); ++i) {
    const int off = model.frameOffset(i);
    if (off < 0) continue;
    const auto specs = model.effects()[i]->params();
    for (size_t k = 0; k < specs.size(); ++k) lower[off + k] = specs[k].lower, upper[off + k] = specs[k].upper;
  }
  Eigen::MatrixXd schur;
  Eigen::VectorXd rhs;
  double dec = 0;
  for (size_t f = 0; f < count; ++f) {
    const Eigen::MatrixXd& g = grams[f].g;
    if (grams[f].at.empty() || g.rows() < pf + 1) return std::nan("");
    const int P = static_cast<int>(g.rows()) - 1, S = P - pf;
    Eigen::MatrixXd hff = g.topLeftCorner(pf, pf);
    Eigen::VectorXd gf = g.block(0, P, pf, 1);
    Eigen::MatrixXd hfs = g.block(0, pf, pf, S);
    auto drop = [&](int k) { hff.row(k).setZero(), hff.col(k).setZero(), gf(k) = 0, hfs.row(k).setZero(); };
    for (int k : fixedFrameParams(model, frames[f])) drop(k);
    // A parameter at its bound that the step would push beyond it is held there (the active set).
    {
      const Eigen::VectorXd step = -hff.completeOrthogonalDecomposition().solve(gf);
      for (int k = kPoseParams; k < pf; ++k) {
        const double x = grams[f].at[k], tol = 1e-9 * (1.0 + std::abs(x));
        if ((x <= lower[k] + tol && step(k) < 0) || (x >= upper[k] - tol && step(k) > 0)) drop(k);
      }
    }
    const auto cod = hff.completeOrthogonalDecomposition();
    dec += gf.dot(cod.solve(gf));
    if (!sessionFree || S == 0) continue;
    if (schur.size() == 0) schur = Eigen::MatrixXd::Zero(S, S), rhs = Eigen::VectorXd::Zero(S);
    schur += g.block(pf, pf, S, S) - hfs.transpose() * cod.solve(hfs);
    rhs += g.block(pf, P, S, 1) - hfs.transpose() * cod.solve(gf);
  }
  if (schur.size() > 0) dec += rhs.dot(schur.completeOrthogonalDecomposition().solve(rhs));
  return dec;
}

bool solve(ceres::Problem& problem, const FitOptions& options, bool schur, double dof,
           const std::function<double()>& decrement, std::string& message, int& iterations, double& radius) {
  ceres::Solver::Options so;
  Chi2Tolerance chi2Tolerance(options.chi2Tolerance, dof, decrement);
  if (options.chi2Tolerance > 0) so.callbacks.push_back(&chi2Tolerance);
  so.linear_solver_type = schur ? ceres::DENSE_SCHUR : ceres::DENSE_QR;
  so.max_num_iterations = options.maxIterations;
  if (options.initialTrustRegionRadius > 0) so.initial_trust_region_radius = options.initialTrustRegionRadius;
  so.num_threads = 1;  // the frames' pixels are split between threads instead (FrameCost)
  so.function_tolerance = 1e-7;
  so.parameter_tolerance = 1e-8;
  so.logging_type = ceres::SILENT;
  // With bounds, Ceres follows every step with a projected Armijo line search;
  // cubic interpolation would evaluate the Jacobian there (one more a step),
  // quadratic needs only the cost.
  so.line_search_interpolation_type = ceres::QUADRATIC;
  // and at most two of its step sizes: a poor LM step is then rejected (and the
  // trust region shrunk) instead of backtracked on for up to 20 cost
  // evaluations (75 for 7 steps of the lens_distortion candidate, twice the
  // time of its Jacobians); with one or none the bounded fits stall.
  so.max_num_line_search_step_size_iterations = 2;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  message = chi2Tolerance.message.empty() ? summary.message : chi2Tolerance.message;
  iterations = static_cast<int>(summary.iterations.size());
  radius = summary.iterations.empty() ? 0.0 : summary.iterations.back().trust_region_radius;
  BM_LOG(Fit, Trace) << "solve: " << summary.num_successful_steps << " + " << summary.num_unsuccessful_steps
                     << " steps, " << summary.num_jacobian_evaluations << " jacobians ("
                     << summary.jacobian_evaluation_time_in_seconds << " s), " << summary.num_residual_evaluations
                     << " residuals (" << summary.residual_evaluation_time_in_seconds << " s), linear solver "
                     << summary.linear_solver_time_in_seconds << " s, total " << summary.total_time_in_seconds
                     << " s";
  if (logEnabled(LogCategory::kFit, LogLevel::kTrace))
    for (const auto& it : summary.iterations) {
      BM_LOG(Fit, Trace) << "  it " << it.iteration << " cost " << it.cost << " change " << it.cost_change
                         << " rel " << it.relative_decrease << " step " << it.step_norm << " radius "
                         << it.trust_region_radius << " ls " << it.line_search_iterations
                         << (it.step_is_successful ? "" : " rejected");
    }
  return summary.IsSolutionUsable() && summary.termination_type != ceres::NO_CONVERGENCE;
}

}  // namespace

namespace {
// The model's per-frame state in double at `params` (`session`: 32 pointers the state refers to).
model::ForwardModel::FrameState<double> stateOf(const ForwardModel& model, const ModelCamera& cam,
                                                const FitFrame& frame, const ModelParams& params, size_t f,
                                                const double** session) {
  for (int b = 0; b < model.sessionBlockCount(); ++b) session[b] = params.session[b].data();
  return model.prepare(cam, frame.context, params.frames[f].data(), session);
}
}  // namespace

std::vector<double> predictFrame(const ForwardModel& model, const ModelCamera& cam, const FitFrame& frame,
                                 const ModelParams& params, size_t f) {
  const double* session[32];
  std::vector<double> out;
  out.reserve(frame.pixels.size());
  const auto state = stateOf(model, cam, frame, params, f, session);
  for (const auto& px : frame.pixels) out.push_back(model.predict(cam, state, px));
  return out;
}

namespace {
// The fit's parameter count, chi2/dof, rms and BIC from its chi2, logVarSum,
// residualCount, the free parameters and the residuals' sum of squares (DN^2).
void setStatistics(SessionFit& fit, int freeCount, double sumSq) {
  fit.parameterCount = freeCount;
  const double dof = std::max<double>(1.0, static_cast<double>(fit.residualCount - freeCount));
  fit.chi2Dof = fit.chi2 / dof;
  fit.rmsDn = fit.residualCount > 0 ? std::sqrt(sumSq / fit.residualCount) : 0;
  fit.bic = fit.chi2 + fit.logVarSum +
            freeCount * std::log(std::max<double>(2.0, static_cast<double>(fit.residualCount)));
}

// A frame's chi2 for the predictions `pred` (the pixels' sigmas as assigned).
double chi2Of(const FitFrame& frame, const std::vector<double>& pred) {
  double chi2 = 0;
  for (size_t i = 0; i < pred.size(); ++i) {
    const double z = (frame.pixels[i].value - pred[i]) / frame.pixels[i].sigma;
    chi2 += z * z;
  }
  return chi2;
}
}  // namespace

ModelParams startParams(const ForwardModel& model, const ForwardModel& previousModel, const ModelParams& previous) {
  ModelParams p;
  for (const auto& prevFrame : previous.frames) {
    std::vector<double> block(model.frameParamCount(), 0.0);
    std::copy(prevFrame.begin(), prevFrame.begin() + model::kPoseParams, block.begin());
    for (size_t i = 0; i < model.effects().size(); ++i) {
      const int off = model.frameOffset(i);
      if (off < 0) continue;
      const auto start = model::startValues(*model.effects()[i]);
      const int j = previousModel.effectIndex(model.effects()[i]->name());
      for (size_t k = 0; k < start.size(); ++k)
        block[off + k] = (j >= 0 && previousModel.frameOffset(j) >= 0) ? prevFrame[previousModel.frameOffset(j) + k]
                                                                        : start[k];
    }
    p.frames.push_back(block);
  }
  for (size_t i = 0; i < model.effects().size(); ++i) {
    if (model.sessionBlock(i) < 0) continue;
    const int j = previousModel.effectIndex(model.effects()[i]->name());
    if (j >= 0 && previousModel.sessionBlock(j) >= 0)
      p.session.push_back(previous.session[previousModel.sessionBlock(j)]);
    else
      p.session.push_back(model::startValues(*model.effects()[i]));
  }
  return p;
}

void assignSigmas(const ForwardModel& model, const ModelCamera& cam, const model::NoiseModel& noise,
                  const ModelParams& params, std::vector<FitFrame>& frames, int threads) {
  parallelFor(frames.size(), threads, [&](size_t f) {
    const auto pred = predictFrame(model, cam, frames[f], params, f);
    for (size_t i = 0; i < pred.size(); ++i) frames[f].pixels[i].sigma = noise.sigmaDn(pred[i]);
  });
}

bool hasResponse(const ForwardModel& model, const ModelCamera& cam, const ModelParams& params) {
  if (params.frames.empty()) return false;
  const double* session[32];
  const FitFrame none;
  const auto st = stateOf(model, cam, none, params, 0, session);
  for (double x : {0.1, 0.3, 0.5, 0.7, 0.9})
    if (std::abs(model.respond(cam, st, x * cam.fullScale) - x * cam.fullScale) > 1e-6 * cam.fullScale) return true;
  return false;
}

namespace {
// x = f^-1(y) for an increasing response f, by bisection from [0, fs] (widened up to 2^8 fs).
template <typename F>
double inverseOf(const F& f, double y, double fs) {
  double lo = 0, hi = fs;
  for (int k = 0; k < 8 && f(hi) < y; ++k) hi *= 2;
  for (int k = 0; k < 60; ++k) {
    const double mid = 0.5 * (lo + hi);
    (f(mid) < y ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}
}  // namespace

void matchOutputLevels(const ForwardModel& model, const ForwardModel& previousModel, const ModelParams& previous,
                       const ModelCamera& cam, ModelParams& params) {
  if (params.frames.size() != previous.frames.size()) return;
  if (!hasResponse(model, cam, params) && !hasResponse(previousModel, cam, previous)) return;
  // The effect whose frame parameters are the linear levels (Effect::linearLevels),
  // in both models.
  auto levels = [](const ForwardModel& m, std::array<int, 2>& at) {
    for (size_t e = 0; e < m.effects().size(); ++e)
      if (auto l = m.effects()[e]->linearLevels(); l && m.frameOffset(e) >= 0) {
        at = {m.frameOffset(e) + (*l)[0], m.frameOffset(e) + (*l)[1]};
        return true;
      }
    return false;
  };
  std::array<int, 2> now{}, before{};
  if (!levels(model, now) || !levels(previousModel, before)) return;
  const double fs = cam.fullScale;
  const FitFrame none;
  for (size_t f = 0; f < params.frames.size(); ++f) {
    const double* session[32];
    const double* previousSession[32];
    const auto st = stateOf(model, cam, none, params, f, session);
    const auto prev = stateOf(previousModel, cam, none, previous, f, previousSession);
    for (int k = 0; k < 2; ++k) {
      const double y = previousModel.respond(cam, prev, previous.frames[f][before[k]]);
      // Levels at or below the response of zero stay.
      auto response = [&](double x) { return model.respond(cam, st, x); };
      if (!(y > response(0.0))) continue;
      params.frames[f][now[k]] = inverseOf(response, y, fs);
    }
  }
}

ModelParams stepFrames(const ForwardModel& model, const ModelCamera& cam, std::vector<FitFrame>& frames,
                       const ModelParams& start, int threads, const model::NoiseModel* noise) {
  ModelParams out = start;
  const int pf = model.frameParamCount();
  std::vector<double> lower(pf, -std::numeric_limits<double>::infinity());
  std::vector<double> upper(pf, std::numeric_limits<double>::infinity());
  for (size_t i = 0; i < model.effects().size(); ++i) {
    const int off = model.frameOffset(i);
    if (off < 0) continue;
    const auto specs = model.effects()[i]->params();
    for (size_t k = 0; k < specs.size(); ++k) lower[off + k] = specs[k].lower, upper[off + k] = specs[k].upper;
  }
  parallelFor(frames.size(), threads, [&](size_t f) {
    std::vector<const double*> blocks{start.frames[f].data()};
    for (const auto& b : start.session) blocks.push_back(b.data());
    std::unique_ptr<FrameCost> cost(makeCost(model, cam, frames[f]));
    Eigen::MatrixXd g;
    if (!cost->gramAt(blocks.data(), g)) return;
    const Eigen::Index P = g.rows() - 1;
    // (J^T J + diag(J^T J) / radius) delta = -J^T r, the frame block alone (the
    // session's held); Ceres's diagonal floor and first radius.
    Eigen::MatrixXd a = g.topLeftCorner(pf, pf);
    Eigen::VectorXd b = -g.col(P).head(pf);
    const double radius = ceres::Solver::Options().initial_trust_region_radius;
    for (int k = 0; k < pf; ++k) a(k, k) += std::clamp(a(k, k), 1e-6, 1e32) / radius;
    for (int k : fixedFrameParams(model, frames[f])) a.row(k).setZero(), a.col(k).setZero(), a(k, k) = 1, b(k) = 0;
    const Eigen::VectorXd delta = a.ldlt().solve(b);
    if (!delta.allFinite()) return;
    std::vector<double> stepped = start.frames[f];
    for (int k = 0; k < pf; ++k) stepped[k] = std::clamp(stepped[k] + delta(k), lower[k], upper[k]);
    ModelParams one;
    one.frames = {stepped};
    one.session = start.session;
    const auto pred = predictFrame(model, cam, frames[f], one, 0);
    if (!(chi2Of(frames[f], pred) < g(P, P))) return;  // the sigmas at the start stay
    out.frames[f] = std::move(stepped);
    if (noise)
      for (size_t i = 0; i < pred.size(); ++i) frames[f].pixels[i].sigma = noise->sigmaDn(pred[i]);
  });
  return out;
}

double chi2At(const ForwardModel& model, const ModelCamera& cam, const std::vector<FitFrame>& frames,
              const ModelParams& params, int threads) {
  std::vector<double> chi2(frames.size(), 0.0);
  parallelFor(frames.size(), threads,
              [&](size_t f) { chi2[f] = chi2Of(frames[f], predictFrame(model, cam, frames[f], params, f)); });
  double sum = 0;
  for (double c : chi2) sum += c;
  return sum;
}

Expected<model::NoiseModel> assignSigmasThroughResponse(const ForwardModel& model, const ModelCamera& cam,
                                                        const std::vector<model::PlateauNoise>& plateaus,
                                                        const ModelParams& params, std::vector<FitFrame>& frames) {
  if (frames.empty() || params.frames.empty()) return invalidArgument("no frame to assign noise to");
  const double* session[32];
  const double fs = cam.fullScale;
  const FitFrame none;
  const auto st0 = stateOf(model, cam, none, params, 0, session);
  auto f = [&](double x) { return model.respond(cam, st0, x); };
  const double h = 1e-4 * fs;
  auto slope = [&](double x) {
    const double a = std::max(x - h, 2e-6), b = a + 2 * h;
    return (f(b) - f(a)) / (b - a);
  };
  // x = f^-1(y) by bisection (responses are increasing).
  auto inverse = [&](double y) { return inverseOf(f, y, fs); };
  // The rounding to whole DN comes after the response (effects.md's order): its
  // 1/12 DN^2 is taken off a plateau's variance before the rest goes back through
  // f, and added to every pixel's after. Taken back through f with the rest, it
  // became linear noise: under a response that compresses the dark level (gamma
  // below 1, f' about 0.4 at the ink) it was the larger part of the ink's variance,
  // the linear line's intercept came out several times the read noise, and every
  // pixel's sigma between the plateaus too large (gamma 0.72: chi2/dof 0.90 for a
  // complete model, the fitted parameters' sigmas too wide).
  constexpr double kQuantisationDn2 = 1.0 / 12.0;
  std::vector<model::PlateauNoise> linear;
  for (const auto& pl : plateaus) {
    if (pl.pairs <= 0) continue;
    model::PlateauNoise q = pl;
    q.meanDn = inverse(pl.meanDn);
    const double d = slope(q.meanDn);
    if (!(d > 0)) return invalidArgument("the fitted response is not increasing at the plateau level " +
                                         std::to_string(pl.meanDn) + " DN");
    // A plateau whose noise is below a DN reads partly as one level: what is left
    // after the rounding's share is floored, not negative.
    q.varianceDn2 = std::max(0.05 * pl.varianceDn2, pl.varianceDn2 - kQuantisationDn2) / (d * d);
    linear.push_back(q);
  }
  BM_ASSIGN_OR_RETURN(model::NoiseModel noise, model::measureNoise(linear));
  for (size_t i = 0; i < frames.size(); ++i) {
    const auto st = stateOf(model, cam, frames[i], params, i, session);
    for (auto& px : frames[i].pixels) {
      const double x = model.predictLinear(cam, st, px);
      const double d = slope(std::max(x, 0.0));
      const double var = d * d * std::max(0.0, noise.readDn * noise.readDn + noise.shotDn2PerDn * std::max(0.0, x));
      px.sigma = std::sqrt(var + kQuantisationDn2);
    }
  }
  return noise;
}

namespace {

// Where the last refit stopped for frame f (FitOptions::warm), or none.
const FrameGram* warmOf(const FitOptions& options, size_t f) {
  return options.warm && f < options.warm->size() ? &(*options.warm)[f] : nullptr;
}

ceres::Problem::Options problemOptions() {
  ceres::Problem::Options po;
  po.enable_fast_removal = false;
  return po;
}

// The fit's first step when the session parameters are free: every frame and
// the session blocks in one problem (Schur on the session blocks), the
// session parameters within their effects' bounds, the tolerance per frame as
// in the frames' own fits. Sets the fit's message, iterations and trust
// region; whether it converged.
bool solveJointly(const ForwardModel& model, const ModelCamera& cam, const std::vector<FitFrame>& frames,
                  const FitOptions& options, SessionFit& fit, std::vector<FrameGram>& grams) {
  ceres::Problem problem(problemOptions());
  for (size_t f = 0; f < frames.size(); ++f) {
    std::vector<double*> blocks{fit.params.frames[f].data()};
    for (auto& s : fit.params.session) blocks.push_back(s.data());
    problem.AddResidualBlock(makeCost(model, cam, frames[f], options.threads, true, &grams[f], warmOf(options, f)),
                             nullptr, blocks);
    constrainFrame(model, frames[f], problem, fit.params.frames[f].data());
  }
  for (size_t i = 0; i < model.effects().size(); ++i) {
    const int b = model.sessionBlock(i);
    if (b < 0) continue;
    const auto specs = model.effects()[i]->params();
    for (size_t k = 0; k < specs.size(); ++k) {
      problem.SetParameterLowerBound(fit.params.session[b].data(), static_cast<int>(k), specs[k].lower);
      problem.SetParameterUpperBound(fit.params.session[b].data(), static_cast<int>(k), specs[k].upper);
    }
  }
  double dof = -static_cast<double>(model.frameParamCount()) * static_cast<double>(frames.size());
  for (const auto& f : frames) dof += static_cast<double>(f.pixels.size());
  for (const auto& b : fit.params.session) dof -= static_cast<double>(b.size());
  FitOptions joint = options;
  joint.chi2Tolerance *= static_cast<double>(frames.size());
  const auto decrement = [&] { return gaussNewtonDecrement(model, frames.data(), grams.data(), frames.size(), true); };
  return solve(problem, joint, true, dof, decrement, fit.message, fit.iterations, fit.trustRegionRadius);
}

// The fit's first step when the session parameters are held (or there are
// none): the frames are independent, one small problem each, on `threads`
// threads. The fit's message is the first failing frame's (or "converged"),
// its iterations the most any frame took; whether every frame converged.
bool solveFramesAlone(const ForwardModel& model, const ModelCamera& cam, const std::vector<FitFrame>& frames,
                      const FitOptions& options, SessionFit& fit, std::vector<FrameGram>& grams) {
  std::vector<std::string> messages(frames.size());
  std::vector<char> oks(frames.size(), 1);
  std::vector<int> iterations(frames.size(), 0);
  parallelFor(frames.size(), options.threads, [&](size_t f) {
    ceres::Problem problem(problemOptions());
    std::vector<std::vector<double>> session = fit.params.session;  // held: a copy each
    std::vector<double*> blocks{fit.params.frames[f].data()};
    for (auto& b : session) blocks.push_back(b.data());
    problem.AddResidualBlock(makeCost(model, cam, frames[f], 1, true, &grams[f], warmOf(options, f)), nullptr,
                             blocks);
    for (auto& b : session) problem.SetParameterBlockConstant(b.data());
    constrainFrame(model, frames[f], problem, fit.params.frames[f].data());
    const double dof = static_cast<double>(frames[f].pixels.size()) - model.frameParamCount();
    const auto decrement = [&, f] { return gaussNewtonDecrement(model, &frames[f], &grams[f], 1, false); };
    double radius = 0;  // per frame: not kept
    oks[f] = solve(problem, options, false, dof, decrement, messages[f], iterations[f], radius);
  });
  bool ok = true;
  for (size_t f = 0; f < frames.size(); ++f)
    if (!oks[f]) ok = false, fit.message = "frame " + std::to_string(frames[f].index) + ": " + messages[f];
  if (ok) fit.message = "converged";
  for (int n : iterations) fit.iterations = std::max(fit.iterations, n);
  return ok;
}

// One frame's share of the fit's statistics and uncertainties.
struct FrameTotals {
  double chi2 = 0, logVarSum = 0, sumSq = 0;
  int free = 0;           // its free frame parameters
  Eigen::MatrixXd schur;  // its Schur complement on the session blocks (empty: no Gram matrix)
};

// Frame f at the fit: its residuals and predictions (into the fit's vectors),
// chi2, sum of ln sigma^2 and of squares, its frame parameters' sigmas
// (unscaled, into fit.sigmas) and its Schur complement on the session blocks,
// from the Gram matrix of [J | r] of the solver's last Jacobian when that was
// at the fit (else evaluated here). Writes only frame f's entries.
FrameTotals frameTotals(const ForwardModel& model, const ModelCamera& cam, const FitFrame& frame, size_t f,
                        int sessionCount, FrameGram& gram, SessionFit& fit) {
  FrameTotals t;
  const int pf = model.frameParamCount();
  const auto& pixels = frame.pixels;
  const size_t n = pixels.size();
  std::vector<const double*> blocks{fit.params.frames[f].data()};
  for (const auto& s : fit.params.session) blocks.push_back(s.data());
  std::vector<int32_t> sizes{pf};
  for (const auto& s : fit.params.session) sizes.push_back(static_cast<int32_t>(s.size()));
  Eigen::MatrixXd g;
  bool evaluated = false;
  if (!gram.at.empty() && gram.at == concatenated(blocks.data(), sizes)) {
    g = gram.g, evaluated = true;
  } else {
    std::unique_ptr<FrameCost> cost(makeCost(model, cam, frame, 1, false, &gram));
    evaluated = cost->gramAt(blocks.data(), g);
  }
  std::vector<double>& res = fit.residualsDn[f];
  std::vector<double>& pred = fit.predictedDn[f];
  // The predictions of that Jacobian's pass where it was at the fit, else their own pass.
  if (evaluated && gram.predicted.size() == n && gram.at == concatenated(blocks.data(), sizes))
    pred = std::move(gram.predicted);
  else
    pred = predictFrame(model, cam, frame, fit.params, f);
  gram.predicted.clear();
  res.resize(n);
  for (size_t i = 0; i < n; ++i) res[i] = pixels[i].value - pred[i];
  for (size_t i = 0; i < n; ++i) {
    const double z = res[i] / pixels[i].sigma;
    t.chi2 += z * z;
    t.logVarSum += 2.0 * std::log(pixels[i].sigma);
    t.sumSq += res[i] * res[i];
  }
  const auto fixed = fixedFrameParams(model, frame);
  t.free = pf - static_cast<int>(fixed.size());
  if (!evaluated) return t;
  // J^T J by blocks: the frame's (fixed parameters' rows and columns zeroed), the session's.
  Eigen::MatrixXd hff = g.topLeftCorner(pf, pf);
  Eigen::MatrixXd hfs = g.block(0, pf, pf, sessionCount);
  for (int k : fixed) hff.row(k).setZero(), hff.col(k).setZero(), hfs.row(k).setZero();
  hff.diagonal().array() += 1e-12 * (1.0 + hff.diagonal().array());
  const Eigen::MatrixXd hffInv = hff.completeOrthogonalDecomposition().pseudoInverse();
  for (int k = 0; k < pf; ++k) fit.sigmas.frames[f][k] = std::sqrt(std::max(0.0, hffInv(k, k)));
  if (sessionCount > 0) t.schur = g.block(pf, pf, sessionCount, sessionCount) - hfs.transpose() * hffInv * hfs;
  return t;
}

// The frames' totals summed in frame order into the fit's chi2, logVarSum,
// residual count and statistics; every sigma scaled by sqrt(chi2/dof) (at
// least 1), the session parameters' from the summed Schur complement. Returns
// the free parameters.
int addUpFrames(const std::vector<FitFrame>& frames, const std::vector<FrameTotals>& totals, int sessionCount,
                SessionFit& fit) {
  Eigen::MatrixXd schur = Eigen::MatrixXd::Zero(sessionCount, sessionCount);
  double sumSq = 0;
  int freeCount = sessionCount;
  for (size_t f = 0; f < frames.size(); ++f) {
    const FrameTotals& t = totals[f];
    fit.chi2 += t.chi2, fit.logVarSum += t.logVarSum, sumSq += t.sumSq, freeCount += t.free;
    fit.residualCount += static_cast<int64_t>(frames[f].pixels.size());
    if (t.schur.size() > 0) schur += t.schur;
  }
  setStatistics(fit, freeCount, sumSq);
  const double scale = std::sqrt(std::max(1.0, fit.chi2Dof));
  for (auto& fs : fit.sigmas.frames)
    for (double& s : fs) s *= scale;
  if (sessionCount > 0) {
    const Eigen::MatrixXd cov = schur.completeOrthogonalDecomposition().pseudoInverse();
    int k = 0;
    for (auto& block : fit.sigmas.session)
      for (double& s : block) s = std::sqrt(std::max(0.0, cov(k, k))) * scale, ++k;
  }
  return freeCount;
}

}  // namespace

// The fit in three steps: solve (jointly, or frame by frame with the session
// held), each frame's totals at the solution (on `threads` threads), their sum.
SessionFit fitSession(const ForwardModel& model, const ModelCamera& cam, const std::vector<FitFrame>& frames,
                      const ModelParams& start, const FitOptions& options) {
  SessionFit fit;
  fit.params = start;
  std::vector<FrameGram> grams(frames.size());  // at each frame's last Jacobian
  const bool joint = model.sessionBlockCount() > 0 && !options.holdSession;
  fit.converged = joint ? solveJointly(model, cam, frames, options, fit, grams)
                        : solveFramesAlone(model, cam, frames, options, fit, grams);

  // Residuals, chi2, curvature for the uncertainties (Schur complement on the
  // session blocks): each frame on its own (on `threads` threads), then summed.
  int sessionCount = 0;
  for (const auto& s : fit.params.session) sessionCount += static_cast<int>(s.size());
  std::vector<FrameTotals> totals(frames.size());
  fit.sigmas = fit.params;
  fit.residualsDn.resize(frames.size());
  fit.predictedDn.resize(frames.size());
  parallelFor(frames.size(), options.threads, [&](size_t f) {
    totals[f] = frameTotals(model, cam, frames[f], f, sessionCount, grams[f], fit);
  });
  const int freeCount = addUpFrames(frames, totals, sessionCount, fit);
  for (const auto& g : grams) fit.frameJacobians += g.evaluated;
  fit.grams = std::move(grams);
  BM_LOG(Fit, Debug) << "session fit (" << fit.residualCount << " px, " << freeCount << " params, "
                     << fit.iterations << " iterations, " << fit.frameJacobians
                     << " frame Jacobians): chi2/dof " << fit.chi2Dof << ", " << fit.message;
  return fit;
}

}  // namespace blurmatch::estimation::diagnose

namespace blurmatch::estimation::diagnose {

SessionFit restrictFit(const ForwardModel& model, const std::vector<FitFrame>& frames, const SessionFit& fit,
                       const std::vector<size_t>& picked) {
  SessionFit out;
  out.converged = fit.converged;
  out.message = "the fit restricted to " + std::to_string(picked.size()) + " frames";
  out.params.session = fit.params.session;
  out.sigmas.session = fit.sigmas.session;
  int freeCount = 0;
  for (const auto& b : fit.params.session) freeCount += static_cast<int>(b.size());
  double sumSq = 0;
  for (size_t f : picked) {
    out.params.frames.push_back(fit.params.frames.at(f));
    out.sigmas.frames.push_back(fit.sigmas.frames.at(f));
    out.residualsDn.push_back(fit.residualsDn.at(f));
    out.predictedDn.push_back(fit.predictedDn.at(f));
    const auto& pixels = frames.at(f).pixels;
    const auto& res = fit.residualsDn[f];
    for (size_t i = 0; i < pixels.size(); ++i) {
      const double z = res[i] / pixels[i].sigma;
      out.chi2 += z * z;
      out.logVarSum += 2.0 * std::log(pixels[i].sigma);
      sumSq += res[i] * res[i];
    }
    out.residualCount += static_cast<int64_t>(pixels.size());
    freeCount += model.frameParamCount() - static_cast<int>(fixedFrameParams(model, frames[f]).size());
  }
  setStatistics(out, freeCount, sumSq);
  return out;
}

SessionFit fitSessionFramesFirst(const ForwardModel& model, const ModelCamera& cam, const std::vector<FitFrame>& frames,
                                 const ModelParams& start, const FitOptions& options) {
  if (model.sessionBlockCount() == 0) return fitSession(model, cam, frames, start, options);
  FitOptions held = options;
  held.holdSession = true;
  const SessionFit first = fitSession(model, cam, frames, start, held);
  FitOptions joint = options;
  joint.warm = &first.grams;  // the joint fit's first Jacobians are the held fit's last
  SessionFit fit = fitSession(model, cam, frames, first.params, joint);
  fit.iterations += first.iterations;
  return fit;
}

}  // namespace blurmatch::estimation::diagnose

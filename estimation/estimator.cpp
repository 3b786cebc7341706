#include "estimation/estimator.h"

#include <algorithm>
#include <ctime>
#include <cmath>
#include <cstdint>
#include <exception>
#include <functional>
#include <vector>
#include <numbers>
#include <optional>
#include <sstream>

#include "config/failpoint.h"
#include "config/status.h"
#include "config/log.h"
#include "estimation/detect.h"
#include "estimation/lens.h"
#include "estimation/marker_geometry.h"
#include "estimation/model/effect.h"
#include "marker/marker_spec.h"

namespace blurmatch::estimation {
namespace {


// This thread's CPU time in microseconds (other threads and processes on a
// shared machine do not inflate it).
double threadCpuUs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e6 + ts.tv_nsec * 1e-3;
}
constexpr double kPixelSupportPx = 0.71;  // half-diagonal of a pixel
constexpr int kMaxBandRounds = 6;         // (B) rounds of widening the bands at most
constexpr double kFlatPx = 3.0;           // flat stretch kept beyond the blur on each side

struct DiskDirection {
  cv::Point2d origin, normal;  // normal towards the disk's centre (the bright side)
  double curvature = 0;
};

std::vector<DiskDirection> diskDirections(const cv::Matx33d& h, int count) {
  std::vector<DiskDirection> out;
  const double rad = marker::kDiskRadius;
  const double da = 1e-3;
  for (int k = 0; k < count; ++k) {
    const double a = 2 * std::numbers::pi * (k + 0.5) / count;
    const cv::Point2d p = applyHomography(h, rad * std::cos(a), rad * std::sin(a));
    const cv::Point2d pm = applyHomography(h, rad * std::cos(a - da), rad * std::sin(a - da));
    const cv::Point2d pp = applyHomography(h, rad * std::cos(a + da), rad * std::sin(a + da));
    cv::Point2d t = pp - pm;
    t /= cv::norm(t);
    cv::Point2d n(-t.y, t.x);
    const cv::Point2d centre = applyHomography(h, 0, 0);
    if ((centre - p).dot(n) < 0) n = -n;
    // Curvature from the second difference (the circle's image bends towards its centre).
    const cv::Point2d second = pp - 2 * p + pm;
    const double ds = 0.5 * cv::norm(pp - pm);
    DiskDirection d;
    d.origin = p;
    d.normal = n;
    d.curvature = std::max(0.0, second.dot(n) / (ds * ds));
    out.push_back(d);
  }
  return out;
}

std::vector<EdgeProfile> collectDiskProfiles(const cv::Mat& image, const Detection& det, const EstimatorOptions& opt,
                                             const std::vector<DiskDirection>& dirs, const Obstacles& obstacles,
                                             double supportPx, const LensUndistortion* lens,
                                             std::vector<size_t>* keptDirections = nullptr, bool positions = false) {
  const double diskRadiusPx = marker::kDiskRadius * pixelsPerUnit(det.markerToImage, 0, 0);
  std::vector<EdgeProfile> out;
  const double sMin = -(supportPx + kFlatPx), sMax = std::min(supportPx + kFlatPx, 0.8 * diskRadiusPx);
  const double clearancePx = supportPx + 1.0;
  // The obstacles near any of the bands (without a lens: the box of their
  // origins, grown by a band's reach), so that each band looks through a few
  // instead of every dot and side: for points in the box the answers are the
  // same (Obstacles::nearInto).
  Obstacles nearBands;
  const Obstacles* forBands = &obstacles;
  if (!lens && !dirs.empty()) {
    double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
    for (const auto& d : dirs) {
      x0 = std::min(x0, d.origin.x), x1 = std::max(x1, d.origin.x);
      y0 = std::min(y0, d.origin.y), y1 = std::max(y1, d.origin.y);
    }
    // (a band's pixels lie within |s| + |q| + its bend of the origin)
    const double reach = std::max(-sMin, sMax) + opt.bandHalfWidthPx + 1.0;
    obstacles.nearInto(x0 - reach, y0 - reach, x1 + reach, y1 + reach, clearancePx, nearBands);
    forBands = &nearBands;
  }
  if (keptDirections) keptDirections->clear();
  for (size_t k = 0; k < dirs.size(); ++k) {
    const DiskDirection& d = dirs[k];
    BandSpec spec;
    spec.originPx = d.origin;
    spec.normal = d.normal;
    spec.curvature = d.curvature;
    spec.sMinPx = sMin;
    spec.sMaxPx = sMax;
    spec.lateralHalfWidthPx = opt.bandHalfWidthPx;
    spec.clearancePx = clearancePx;
    spec.positions = positions;  // the fits of (B) take s and the values alone (a model's uncertainty: the pixels too)
    spec.lattice = opt.lattice;
    EdgeProfile p = collectBand(image, spec, *forBands, lens);
    if (p.s.empty()) continue;
    const auto [mn, mx] = std::minmax_element(p.s.begin(), p.s.end());
    // Both levels must be seen beyond the blur: otherwise the profile is left out.
    if (*mn > -(supportPx + 0.5) || *mx < supportPx + 0.5) continue;
    out.push_back(std::move(p));
    if (keptDirections) keptDirections->push_back(k);
  }
  return out;
}

double normalizeAngle(double a) {
  while (a <= -std::numbers::pi) a += 2 * std::numbers::pi;
  while (a > std::numbers::pi) a -= 2 * std::numbers::pi;
  return a;
}

// The frame in the camera's linear signal, 16 bits: 65535 linear(y) / fs (the
// inverse of the model's response), its neighbour mix undone (the model's taps
// hooks), divided by the model's gain field (scaled by the field's smallest
// gain over the frame, so that nothing clips).
cv::Mat linearised(const cv::Mat& image, double saturationLevel, const model::AppliedCameraModel& cameraModel) {
  const bool eight = image.depth() == CV_8U;
  const double fs = saturationLevel > 0 ? saturationLevel : (eight ? 255.0 : 65535.0);
  std::vector<float> lut(eight ? 256 : 65536);
  const bool sameScale = fs == cameraModel.fullScale();
  const std::vector<double>& table = cameraModel.linearTable();
  for (size_t v = 0; v < lut.size(); ++v) {
    const double y = std::min(static_cast<double>(v), fs);
    const double lin = sameScale && v < table.size() ? table[v] : cameraModel.linearOf(y * cameraModel.fullScale() / fs);
    lut[v] = static_cast<float>(65535.0 * std::min(1.0, lin / cameraModel.fullScale()));
  }
  const bool gain = cameraModel.hasGain();
  auto gainAt = [&](double u, double v) { return cameraModel.gainAt(u, v); };
  double gMin = 1.0;
  if (gain) {
    gMin = 1e300;
    for (int y = 0; y < image.rows; y += std::max(1, image.rows / 64))
      for (int x = 0; x < image.cols; x += std::max(1, image.cols / 64)) gMin = std::min(gMin, gainAt(x, y));
    for (double u : {0.0, image.cols - 1.0})
      for (double v : {0.0, image.rows - 1.0}) gMin = std::min(gMin, gainAt(u, v));
    gMin = std::clamp(gMin, 0.05, 1.0);
  }
  cv::Mat out(image.size(), CV_16UC1);
  std::vector<float> scale(static_cast<size_t>(image.cols), 1.0f);
  // The model's field, computed once for the camera (a frame of another size: here).
  const bool fieldFits = gain && cameraModel.context().width == image.cols && cameraModel.context().height == image.rows;
  const double* field = fieldFits ? cameraModel.gainField().data() : nullptr;
  // The model's neighbour mix (its taps hooks) acts between the gain and the
  // response: undone on the whole linear frame, in double, before the gain.
  cv::Mat unmixed;
  if (cameraModel.mixesPixels()) {
    unmixed.create(image.size(), CV_64FC1);
    for (int y = 0; y < image.rows; ++y) {
      double* u = unmixed.ptr<double>(y);
      for (int x = 0; x < image.cols; ++x) u[x] = eight ? lut[image.ptr<uint8_t>(y)[x]] : lut[image.ptr<uint16_t>(y)[x]];
    }
    cameraModel.unmixTaps(unmixed.ptr<double>(0), unmixed.cols, unmixed.rows, unmixed.step1());
  }
  for (int y = 0; y < image.rows; ++y) {
    if (gain)
      for (int x = 0; x < image.cols; ++x)
        scale[x] = static_cast<float>(gMin / std::max(0.05, field ? field[static_cast<size_t>(y) * image.cols + x]
                                                                  : gainAt(x, y)));
    uint16_t* o = out.ptr<uint16_t>(y);
    if (!unmixed.empty()) {
      const double* u = unmixed.ptr<double>(y);
      for (int x = 0; x < image.cols; ++x)
        o[x] = static_cast<uint16_t>(std::clamp(u[x] * scale[x] + 0.5, 0.0, 65535.0));
      continue;
    }
    for (int x = 0; x < image.cols; ++x) {
      const float lin = eight ? lut[image.ptr<uint8_t>(y)[x]] : lut[image.ptr<uint16_t>(y)[x]];
      o[x] = static_cast<uint16_t>(std::min(65535.0f, lin * scale[x] + 0.5f));
    }
  }
  return out;
}

// The camera-frame depth of marker points (marker units, as the homography's)
// from the homography and the intrinsics: H ~ K [S r1, S r2, t] (S the marker's
// side in metres), so K^-1 H = mu [S r1, S r2, t], and a point's depth is the
// third row of K^-1 H (H's own) at (x, y, 1) over mu. The relative depths are
// the homography's alone (no planar ambiguity); the intrinsics and the size
// give the scale. Invalid (depth 0) when the homography is degenerate.
struct MarkerDepth {
  cv::Matx33d h;
  double mu = 0;
  bool valid() const { return mu != 0 && std::isfinite(mu) && at(0, 0) > 0; }
  double at(double x, double y) const { return (h(2, 0) * x + h(2, 1) * y + h(2, 2)) / mu; }
};
MarkerDepth markerDepth(const cv::Matx33d& h, const CameraModel& camera, double markerSizeM) {
  MarkerDepth d;
  d.h = h;
  if (!(camera.fx > 0 && camera.fy > 0 && markerSizeM > 0)) return d;
  auto col = [&](int c) {
    const double x = (h(0, c) - camera.cx * h(2, c)) / camera.fx, y = (h(1, c) - camera.cy * h(2, c)) / camera.fy;
    return std::sqrt(x * x + y * y + h(2, c) * h(2, c));
  };
  d.mu = 0.5 * (col(0) + col(1)) / markerSizeM;
  if (h(2, 2) < 0) d.mu = -d.mu;  // in front of the camera
  return d;
}

// Where a camera model's r varies with depth, the scale of r at each profile's
// edge point against the marker centre; a note (empty when applied) saying why
// it could not be. (The sides are fitted with the centre's r: their ESF is
// symmetric, and a side's line does not move with its width; a scale per side,
// at its middle, put the distance further off: 0.021 % against 0.008 % worst
// on the gradient test's session.)
struct DepthScales {
  std::vector<double> profile;  // by direction
  std::string note;
  bool applied() const { return note.empty(); }
};

DepthScales depthScalesFor(const model::AppliedCameraModel* cameraModel, PsfFamily family, const CameraModel* camera,
                           double markerSizeM, const cv::Matx33d& markerToImage, size_t directions) {
  DepthScales out;
  out.profile.assign(directions, 1.0);
  if (!cameraModel || !cameraModel->rVariesWithDepth()) return out;
  std::string names;
  for (const auto& n : cameraModel->depthEffects()) names += (names.empty() ? "" : ", ") + n;
  if (family != PsfFamily::kExact) {
    out.note = names + " not applied: the paper family has one width per profile, not a PSF (--psf exact applies it)";
    return out;
  }
  if (!camera || !(markerSizeM > 0)) {
    out.note = names + " not applied: the depth across the marker needs the calibration and the marker's size";
    return out;
  }
  const MarkerDepth depth = markerDepth(markerToImage, *camera, markerSizeM);
  const double zc = depth.valid() ? depth.at(0, 0) : 0.0;
  if (!(zc > 0)) {
    out.note = names + " not applied: the marker's depth could not be found from its outline";
    return out;
  }
  for (size_t k = 0; k < directions; ++k) {
    const double a = 2 * std::numbers::pi * (k + 0.5) / static_cast<double>(directions);
    const double z = depth.at(marker::kDiskRadius * std::cos(a), marker::kDiskRadius * std::sin(a));
    out.profile[k] = z > 0 ? cameraModel->rScaleAt(z, zc) : 1.0;
  }
  return out;
}

DetectOptions detectOptionsFor(const cv::Mat& image, const EstimatorOptions& opt) {
  DetectOptions dopt;
  dopt.expectedId = opt.expectedId;
  dopt.minSidePx = opt.minSidePx;
  dopt.saturationLevel = opt.saturationLevel > 0 ? opt.saturationLevel : (image.depth() == CV_16U ? 65535.0 : 255.0);
  return dopt;
}

// depthHomography: where r varies with depth (a camera model's focus plane),
// the marker's homography the depths come from; null: the detection's. The
// detection's outline sits inside the blurred marker by a fraction of the blur,
// which puts the marker too far by about that fraction of its side, and the
// scale of r, near the focus, changes fast with the distance: the frame is
// then estimated again with the depths from the blur-free corners.
// The frame as the camera gave it, where `image` is its linearised copy (a
// camera model that transfers the pixels): the model's uncertainty moves each
// sample's value through it.
struct RawFrame {
  const cv::Mat* image = nullptr;
  double fullScale = 255;
};

// Each sample's change of value when the frame is linearised and divided by
// the gain field of `shifted` instead of `base` (linearised(), above: the
// field's smallest gain, a scale of the whole frame the levels absorb, held):
// value * (lin'(y) / lin(y)) (g(u, v) / g'(u, v)) - value, y the raw value at
// the sample's pixel. The samples' positions are the undistorted ones through
// a lens (put back through it here).
std::vector<std::vector<double>> valueShifts(const std::vector<EdgeProfile>& profiles, const RawFrame& raw,
                                             const model::AppliedCameraModel& base,
                                             const model::AppliedCameraModel& shifted, bool gainShifts,
                                             const LensUndistortion* lens) {
  std::vector<std::vector<double>> out(profiles.size());
  const cv::Mat& im = *raw.image;
  const bool eight = im.depth() == CV_8U;
  const double fsM = base.fullScale();
  const bool sameScale = raw.fullScale == fsM;
  const std::vector<double>& t0 = base.linearTable();
  const std::vector<double>& t1 = shifted.linearTable();
  const bool fieldFits = base.hasGain() && base.context().width == im.cols && base.context().height == im.rows;
  const double* field = fieldFits ? base.gainField().data() : nullptr;
  for (size_t j = 0; j < profiles.size(); ++j) {
    const EdgeProfile& p = profiles[j];
    if (p.position.size() != p.value.size()) return {};
    std::vector<double>& d = out[j];
    d.resize(p.value.size());
    for (size_t i = 0; i < p.value.size(); ++i) {
      const cv::Point2d at = lens ? lens->distort(p.position[i]) : p.position[i];
      const int x = std::clamp(static_cast<int>(std::lround(at.x)), 0, im.cols - 1);
      const int y = std::clamp(static_cast<int>(std::lround(at.y)), 0, im.rows - 1);
      const double v = std::min(eight ? double(im.ptr<uint8_t>(y)[x]) : double(im.ptr<uint16_t>(y)[x]), raw.fullScale);
      const size_t k = static_cast<size_t>(v);
      const double lin0 = sameScale && k < t0.size() ? t0[k] : base.linearOf(v * fsM / raw.fullScale);
      const double lin1 = sameScale && k < t1.size() ? t1[k] : shifted.linearOf(v * fsM / raw.fullScale);
      double ratio = lin0 > 0 ? std::min(fsM, lin1) / std::min(fsM, lin0) : 1.0;
      if (gainShifts) {
        const double g0 = field ? field[static_cast<size_t>(y) * im.cols + x] : base.gainAt(x, y);
        ratio *= std::max(0.05, g0) / std::max(0.05, shifted.gainAt(x, y));
      }
      d[i] = p.value[i] * (ratio - 1.0);
    }
  }
  return out;
}

// (A) The marker's detection (the options' own, or found in the detection
// image or the frame); out.detectUs.
Detection detectFrameMarker(const cv::Mat& image, const EstimatorOptions& opt, FrameEstimate& out, double& t0) {
  const bool ownDetection = !opt.detectionImage.empty() && opt.detectionImage.size() == image.size();
  const Detection det = opt.detection ? *opt.detection
                                      : detectMarker(ownDetection ? opt.detectionImage : image,
                                                     detectOptionsFor(ownDetection ? opt.detectionImage : image, opt));
  const double t = threadCpuUs();
  out.detectUs = t - t0;
  t0 = t;
  out.markerId = det.status == "ok" || det.status == "wrong_id" ? det.markerId : -1;
  return det;
}

// Through a lens with distortion (the calibration's, or a camera model's),
// (B) and (C) run in undistorted geometry, where the sides are straight and
// the circle a conic, with distances in sensor pixels (lens.h): the detection
// there. False (out's status set) where the lens cannot be inverted at a corner.
bool undistortDetection(const LensUndistortion& lens, Detection& geo, FrameEstimate& out) {
  for (auto& c : geo.cornersPx)
    if (!lens.undistort(c, c)) {
      out.status = "fit_failed";
      out.message = "the calibration's distortion cannot be inverted at the marker's corner (" +
                    std::to_string(c.x) + ", " + std::to_string(c.y) + "): the model folds there";
      return false;
    }
  geo.markerToImage = markerHomography(geo.cornersPx);
  return true;
}

// (B) The PSF from profiles across the circular edge: what it works from. The
// band length depends on the blur, which is what is measured: fit() starts at
// a guess and widens while the fits ask for more.
class DiskStage {
 public:
  DiskStage(const cv::Mat& image, const Detection& geo, const CameraModel* camera, double markerSizeM,
            const EstimatorOptions& opt, const RawFrame& raw, const cv::Matx33d* depthHomography,
            const LensUndistortion* lens)
      : image_(image), geo_(geo), camera_(camera), markerSizeM_(markerSizeM), opt_(opt), raw_(raw),
        depthHomography_(depthHomography), lens_(lens), dirs_(diskDirections(geo.markerToImage, opt.directions)),
        obstacles_(diskObstacles(geo.markerToImage, geo.markerId)) {
    // A camera model's extra Gaussian (its psf hooks' variance) widens the
    // blur's reach (3 sigma: 0.3 % of it beyond).
    cameraModel_ = opt.cameraModel.get();
    gaussianSigmaPx_ = cameraModel_ ? std::sqrt(cameraModel_->extraGaussVarPx2()) : 0.0;
    gaussReachPx_ = gaussianSigmaPx_ > 0 ? 3.0 * gaussianSigmaPx_ : 0.0;
    // r across the marker, where the model's r varies with depth.
    depthScales_ = depthScalesFor(cameraModel_, opt.family, camera, markerSizeM, depthMarkerToImage(), dirs_.size());
    scaled_ = cameraModel_ && cameraModel_->rVariesWithDepth() && depthScales_.applied();
    if (scaled_) {
      double smallest = 1.0;
      for (double v : depthScales_.profile) largestScale_ = std::max(largestScale_, v), smallest = std::min(smallest, v);
      BM_LOG(Estimation, Debug) << "the camera model's r across the disk: " << smallest << " to " << largestScale_
                                << " times the centre's";
    }
    // The model's own uncertainty (exact family): its parameters, each moved by
    // its sigma, as what they change in the joint fit (ModelPerturbation).
    uncertainty_ = cameraModel_ && opt.family == PsfFamily::kExact && opt.modelUncertainty &&
                           !opt.modelUncertainty->empty()
                       ? opt.modelUncertainty.get()
                       : nullptr;
    if (uncertainty_ && raw.image)
      for (const auto& sh : uncertainty_->shifts)
        if (sh.hooks & (model::Effect::kResponseHook | model::Effect::kGainHook)) shiftsValues_ = true;
  }

  double gaussianSigmaPx() const { return gaussianSigmaPx_; }
  bool scaled() const { return scaled_; }
  const DepthScales& depthScales() const { return depthScales_; }

  // The rounds of widening bands: the fit kept, or false (out's status and
  // message set) when too few profiles are clear or the fit fails.
  bool fit(PsfFitResult& fit, FrameEstimate& out) const {
    double supportPx = 3.0 + gaussReachPx_;
    for (int iteration = 0; iteration < kMaxBandRounds; ++iteration) {
      Round round;
      round.profiles = collectDiskProfiles(image_, geo_, opt_, dirs_, obstacles_, supportPx, lens_,
                                           &round.keptDirections, shiftsValues_);
      if (scaled_)
        for (size_t k : round.keptDirections) round.profileScales.push_back(depthScales_.profile[k]);
      if (static_cast<int>(round.profiles.size()) < opt_.minDirections) {
        std::ostringstream m;
        m << "only " << round.profiles.size() << " of " << opt_.directions
          << " profiles across the circular edge are clear of the ID dots and sides at a blur support of "
          << supportPx << " px (need " << opt_.minDirections << ")";
        out.status = "too_blurred";
        out.message = m.str();
        return false;
      }
      PaperFits paper(round.profiles, opt_.family);
      if (opt_.family == PsfFamily::kExact && iteration < 4)
        if (const std::optional<double> wider = widerFromPaperFits(paper, supportPx)) {
          supportPx = *wider;
          continue;
        }
      paper.fitAll();
      BM_LOG(Estimation, Debug) << "PSF fit at a blur support of " << supportPx << " px (round " << iteration + 1
                                << ")";
      // The intervals only for the fit that is kept: the last round's, or one
      // whose bands were long enough.
      const bool lastRound = iteration == kMaxBandRounds - 1;
      auto kept = [&](const PsfEstimate& p) { return lastRound || neededPx(p) <= supportPx + 0.25; };
      fit = jointFit(round, paper.fits(), kept);
      if (!fit.ok) {
        out.status = "fit_failed";
        out.message = fit.message;
        return false;
      }
      if (kept(fit.psf)) break;
      supportPx = neededPx(fit.psf) + 0.5;
    }
    return true;
  }

 private:
  // One round's profiles, the directions they were taken in and r's scale at each.
  struct Round {
    std::vector<EdgeProfile> profiles;
    std::vector<size_t> keptDirections;
    std::vector<double> profileScales;
  };

  // The paper fits (each edge alone) the joint fit starts from, fitted on
  // demand. The exact family starts each from the nearest fitted profile before
  // it (the directions go round the circle in order), the grid where that
  // fails; and only starts from them (its joint fit refines every edge): their
  // widths to 1e-4 of the sum of squares are enough (to 1e-6, a twentieth of
  // stage B more, and the joint fit took as many steps).
  class PaperFits {
   public:
    PaperFits(std::vector<EdgeProfile>& profiles, PsfFamily family)
        : profiles_(profiles), family_(family), fits_(profiles.size(), PaperEdgeFit{}),
          fitted_(profiles.size(), 0), tolerance_(family == PsfFamily::kExact ? 1e-4 : 1e-10) {}
    void fit(size_t j) {
      if (fitted_[j]) return;
      const PaperEdgeFit* near = nullptr;
      if (family_ == PsfFamily::kExact)
        for (size_t k = j; k-- > 0 && j - k <= 4;)
          if (fitted_[k] && fits_[k].ok) {
            near = &fits_[k];
            break;
          }
      // In order of s: the fits take the pixels beyond the blur from sums (only
      // the profiles fitted are sorted: the first round fits a quarter of them).
      sortBySignedDistance(profiles_[j]);
      fits_[j] = near ? fitPaperEdgeFrom(profiles_[j], *near, tolerance_) : fitPaperEdge(profiles_[j], tolerance_);
      fitted_[j] = 1;
      if (near) started_.push_back(j);
    }
    // The fits started from a neighbour and not yet compared with the others:
    // those far worse than the median get the grid's start too.
    void recheck() {
      refitOutlyingPaperEdges(profiles_, fits_, started_, tolerance_);
      started_.clear();
    }
    void fitAll() {
      for (size_t j = 0; j < profiles_.size(); ++j) fit(j);
      recheck();
    }
    size_t size() const { return profiles_.size(); }
    const std::vector<EdgeProfile>& profiles() const { return profiles_; }
    const std::vector<PaperEdgeFit>& fits() const { return fits_; }

   private:
    std::vector<EdgeProfile>& profiles_;
    PsfFamily family_;
    std::vector<PaperEdgeFit> fits_;
    std::vector<char> fitted_;
    std::vector<size_t> started_;
    double tolerance_;
  };

  const cv::Matx33d& depthMarkerToImage() const { return depthHomography_ ? *depthHomography_ : geo_.markerToImage; }

  // The bands too short for the blur: widened before the (costly) joint fit.
  // Judged first on about 16 of the profiles (their paper fits, a third of this
  // stage, are then redone on the wider bands); a narrow band that passes here
  // is still caught after the joint fit. The wider support, or nullopt.
  static std::optional<double> widerFromPaperFits(PaperFits& paper, double supportPx) {
    const size_t stride = std::max<size_t>(1, paper.size() / 16);
    for (size_t j = 0; j < paper.size(); j += stride) paper.fit(j);
    paper.recheck();
    double quick = momentSupportPx(paper.profiles(), paper.fits());
    if (!std::isfinite(quick)) {  // too few of them fitted: judged on all
      paper.fitAll();
      quick = momentSupportPx(paper.profiles(), paper.fits());
    }
    if (std::isfinite(quick) && quick > supportPx + 0.25) return quick + 0.5;
    return std::nullopt;
  }

  // The support the bands must cover: the exact PSF's r + l (+ pixel).
  double neededPx(const PsfEstimate& p) const {
    return p.rPx * largestScale_ + p.lPx + kPixelSupportPx + (opt_.family == PsfFamily::kExact ? gaussReachPx_ : 0.0);
  }

  // For the fit that is kept: what each of the model's parameters, moved by
  // its sigma, changes (its extra Gaussian, r's scale across the marker, the
  // samples' values).
  std::vector<ModelPerturbation> perturbations(const Round& round) const {
    std::vector<ModelPerturbation> out;
    for (const auto& sh : uncertainty_->shifts) {
      ModelPerturbation p;
      p.name = sh.name, p.sigma = sh.sigma;
      const model::AppliedCameraModel& moved = *sh.shifted;
      if (sh.hooks & model::Effect::kPsfHook) {
        p.gaussianSigmaPx = std::sqrt(moved.extraGaussVarPx2());
        if (scaled_) {
          const DepthScales d2 =
              depthScalesFor(&moved, opt_.family, camera_, markerSizeM_, depthMarkerToImage(), dirs_.size());
          if (d2.applied())
            for (size_t k : round.keptDirections) p.rScale.push_back(d2.profile[k]);
        }
      }
      if (shiftsValues_ && (sh.hooks & (model::Effect::kResponseHook | model::Effect::kGainHook)))
        p.valueShift =
            valueShifts(round.profiles, raw_, *cameraModel_, moved, (sh.hooks & model::Effect::kGainHook) != 0, lens_);
      out.push_back(std::move(p));
    }
    return out;
  }

  // The fit of the family over every profile, from the paper fits.
  PsfFitResult jointFit(const Round& round, const std::vector<PaperEdgeFit>& paperFits,
                        const std::function<bool(const PsfEstimate&)>& kept) const {
    if (opt_.family == PsfFamily::kPaper) return fitPaperPsf(round.profiles, paperFits);
    return fitExactPsf(round.profiles, paperFits, gaussianSigmaPx_, opt_.intervals, kept, round.profileScales,
                       uncertainty_ ? std::function<std::vector<ModelPerturbation>()>(
                                          [this, &round] { return perturbations(round); })
                                    : std::function<std::vector<ModelPerturbation>()>());
  }

  const cv::Mat& image_;
  const Detection& geo_;
  const CameraModel* camera_;
  double markerSizeM_;
  const EstimatorOptions& opt_;
  const RawFrame& raw_;
  const cv::Matx33d* depthHomography_;
  const LensUndistortion* lens_;
  const std::vector<DiskDirection> dirs_;
  const Obstacles obstacles_;
  const model::AppliedCameraModel* cameraModel_ = nullptr;
  double gaussianSigmaPx_ = 0, gaussReachPx_ = 0;
  DepthScales depthScales_;
  bool scaled_ = false;
  double largestScale_ = 1.0;
  const model::ModelUncertainty* uncertainty_ = nullptr;
  bool shiftsValues_ = false;
};

// The PSF kept and the edges' widths into the estimate, with what its message
// must say of them (a rank-deficient fit, an r below 1 px, depth scales not applied).
void recordPsf(const PsfFitResult& fit, const DepthScales& depthScales, FrameEstimate& out) {
  out.psf = fit.psf;
  for (const auto& e : fit.edges) out.edges.push_back({normalizeAngle(e.normalRad + std::numbers::pi), e.widthPx, e.rms});
  if (!out.psf.covValid) out.message = "covariance unavailable (rank-deficient fit)";
  if (out.psf.rPx < 1.0 && out.psf.covValid) {
    std::ostringstream m;
    m << "r is below 1 px, where the edge widths hardly depend on it (they grow with r squared): "
         "sd(r) = " << std::sqrt(std::max(0.0, out.psf.cov[0][0])) << " px";
    out.message = m.str();
  }
  if (!depthScales.note.empty()) out.message += (out.message.empty() ? "" : "; ") + depthScales.note;
}

// MTF50 across each side of the marker and along and across the motion.
void recordMtf50(PsfFamily family, double gaussianSigmaPx, FrameEstimate& out) {
  const double sigma = family == PsfFamily::kExact ? gaussianSigmaPx : 0.0;
  for (int i = 0; i < 4; ++i) {
    const cv::Point2d d = out.corners[(i + 1) % 4] - out.corners[i];
    out.sideMtf50[i] = psfMtf50(family, out.psf, sigma, normalizeAngle(std::atan2(d.y, d.x) + 0.5 * std::numbers::pi));
  }
  out.mtf50AlongMotion = psfMtf50(family, out.psf, sigma, out.psf.thetaRad);
  out.mtf50AcrossMotion = psfMtf50(family, out.psf, sigma, out.psf.thetaRad + 0.5 * std::numbers::pi);
}

// Why a solved pose is not a measurement (behind the camera, or from a
// calibration no lens gives), or empty when it is one.
std::string implausiblePose(const CameraModel& camera, const cv::Mat& image, const Pose& pose) {
  const double w = image.cols, h = image.rows;
  if (!(camera.fx > 0.05 * w && camera.fx < 1000.0 * w && camera.fy > 0.05 * w && camera.fy < 1000.0 * w &&
        camera.fx < 20.0 * camera.fy && camera.fy < 20.0 * camera.fx))
    return "the calibration's focal lengths (fx " + std::to_string(camera.fx) + ", fy " + std::to_string(camera.fy) +
           " px) are implausible for a " + std::to_string(image.cols) + " px wide image";
  if (!(camera.cx > -0.5 * w && camera.cx < 1.5 * w && camera.cy > -0.5 * h && camera.cy < 1.5 * h))
    return "the calibration's principal point (" + std::to_string(camera.cx) + ", " + std::to_string(camera.cy) +
           ") is far outside the image";
  if (!(pose.tvec[2] > 0))
    return "the pose puts the marker behind the camera (tvec z " + std::to_string(pose.tvec[2]) +
           " m): the calibration or the marker size in session.json is probably wrong";
  return {};
}

// (C) The pose from the blur-free corners (lens: they are undistorted, the pose
// camera has no distortion left). False (out's status and message set, the
// estimate's pose withdrawn or its PSF cleared as the case requires) where it is
// not a measurement; ambiguous: both poses given.
bool solveFramePose(const CornerFit& corners, const CameraModel& camera, double markerSizeM,
                    const LensUndistortion* lens, const cv::Mat& image, FrameEstimate& out) {
  CameraModel poseCamera = camera;
  if (lens) poseCamera.distortion = {};
  out.pose = solvePose(corners, poseCamera, markerSizeM);
  if (!out.pose) {
    out.status = "fit_failed";
    out.message = "the pose could not be solved from the corners";
    out.edges.clear();
    out.psf = {};
    return false;
  }
  // A pose behind the camera, or from a calibration no lens gives, is not a
  // measurement: the PSF stands, the pose is withdrawn and the status says why.
  if (const std::string implausible = implausiblePose(camera, image, *out.pose); !implausible.empty()) {
    out.status = "implausible_pose";
    out.message = implausible;
    out.pose.reset();
    return false;
  }
  if (out.pose->ambiguous) {
    std::ostringstream m;
    m << "the pose is ambiguous: a second pose, tilted " << out.pose->alternative->rotationDifferenceRad * 180.0 / CV_PI
      << " deg the other way, fits the corners within their noise (" << out.pose->alternative->reprojectionRmsPx
      << " px against " << out.pose->reprojectionRmsPx << " px); both are given (a small or frontal marker: tilt it, or "
                                                         "bring it closer)";
    out.status = "ambiguous_pose";
    out.message = m.str();
    return false;
  }
  return true;
}

FrameEstimate estimateImpl(const cv::Mat& image, const CameraModel* camera, double markerSizeM,
                           const EstimatorOptions& opt, const RawFrame& raw = {},
                           const cv::Matx33d* depthHomography = nullptr) {
  FrameEstimate out;
  double t0 = threadCpuUs();
  if (opt.directions < 8 || opt.directions > 4096) {
    out.status = "unreadable";
    out.message = "directions must be 8..4096";
    return out;
  }
  // (A) The marker.
  const Detection det = detectFrameMarker(image, opt, out, t0);
  if (det.status != "ok") {
    out.status = det.status;
    out.message = det.message;
    return out;
  }
  const std::shared_ptr<const LensUndistortion> lensTable = camera ? lensFor(*camera, image.cols, image.rows) : nullptr;
  const LensUndistortion* lens = lensTable.get();
  Detection geo = det;
  if (lens && !undistortDetection(*lens, geo, out)) return out;

  // (B) The PSF from profiles across the circular edge.
  const DiskStage disk(image, geo, camera, markerSizeM, opt, raw, depthHomography, lens);
  PsfFitResult fit;
  if (!disk.fit(fit, out)) return out;
  recordPsf(fit, disk.depthScales(), out);
  {
    const double t = threadCpuUs();
    out.psfUs = t - t0;
    t0 = t;
  }

  // (C) Corners and pose.
  const double gaussianSigmaPx = disk.gaussianSigmaPx();
  const CornerFit corners =
      fitCorners(image, geo, out.psf, opt.family, opt.family == PsfFamily::kExact ? gaussianSigmaPx : 0.0, lens,
                 opt.lattice);
  if (!corners.ok) {
    out.status = "too_blurred";
    out.message = corners.message;
    out.edges.clear();
    out.psf = {};
    return out;
  }
  if (disk.scaled() && !depthHomography) {
    // Once more with the depths of the blur-free corners, where they put the
    // marker elsewhere (by more than 0.05 %).
    const cv::Matx33d blurFree = markerHomography(corners.cornersPx);
    const MarkerDepth before = markerDepth(geo.markerToImage, *camera, markerSizeM);
    const MarkerDepth after = markerDepth(blurFree, *camera, markerSizeM);
    if (after.valid() && std::abs(after.at(0, 0) - before.at(0, 0)) > 5e-4 * before.at(0, 0)) {
      BM_LOG(Estimation, Debug) << "the marker's depth from its blur-free corners: " << after.at(0, 0) << " m (from the "
                                << "detection " << before.at(0, 0) << " m): the frame again";
      return estimateImpl(image, camera, markerSizeM, opt, raw, &blurFree);
    }
  }
  out.corners = corners.cornersPx;
  if (lens)  // the sensor's corners; the pose takes the undistorted ones, with no distortion left
    for (auto& c : out.corners) c = lens->distort(c);
  recordMtf50(opt.family, gaussianSigmaPx, out);
  if (camera && markerSizeM > 0 && !solveFramePose(corners, *camera, markerSizeM, lens, image, out)) {
    if (out.status != "fit_failed") out.cornersUs = threadCpuUs() - t0;
    return out;
  }
  out.cornersUs = threadCpuUs() - t0;
  out.status = "ok";
  return out;
}

}  // namespace

FrameEstimate estimateFrame(const cv::Mat& image, const CameraModel* camera, double markerSizeM,
                            const EstimatorOptions& options) {
  const double start = threadCpuUs();
  FrameEstimate out;
  try {
    failpoint("estimate.frame");
    const model::AppliedCameraModel* cameraModel = options.cameraModel.get();
    if (cameraModel && cameraModel->transfersPixels() && !image.empty() &&
        (image.type() == CV_8UC1 || image.type() == CV_16UC1)) {
      const cv::Mat& forDetection =
          !options.detectionImage.empty() && options.detectionImage.size() == image.size() ? options.detectionImage : image;
      if (const Detection raw = options.detection ? *options.detection
                                                  : detectMarker(forDetection, detectOptionsFor(forDetection, options));
          raw.status != "ok") {
        // The frame's status is the raw frame's, as without a model: a clipped
        // paper stays `saturated` (linearised and divided by the gain it
        // would sit below full scale), and so does every other reason.
        out.status = raw.status;
        out.message = raw.message;
        out.markerId = raw.status == "wrong_id" ? raw.markerId : -1;
      } else {
        EstimatorOptions linearOptions = options;
        linearOptions.saturationLevel = 65535.0;
        if (!linearOptions.detectionImage.empty())
          linearOptions.detectionImage = linearised(linearOptions.detectionImage, options.saturationLevel, *cameraModel);
        const RawFrame rawFrame{&image, options.saturationLevel > 0 ? options.saturationLevel
                                                                    : (image.depth() == CV_8U ? 255.0 : 65535.0)};
        out = estimateImpl(linearised(image, options.saturationLevel, *cameraModel), camera, markerSizeM, linearOptions,
                           rawFrame);
      }
    } else {
      out = estimateImpl(image, camera, markerSizeM, options);
    }
  } catch (...) {  // this frame's status ("out of memory", a library's what()); the session goes on
    out = FrameEstimate{};
    out.status = "fit_failed";
    out.message = statusFromCurrentException("").message();
    BM_LOG(Estimation, Error) << out.message;
  }
  out.timeUs = threadCpuUs() - start;
  return out;
}

}  // namespace blurmatch::estimation

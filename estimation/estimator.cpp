#include "estimation/estimator.h"

#include <algorithm>
#include <ctime>
#include <cmath>
#include <cstdint>
#include <exception>
#include <functional>
#include <vector>
#include <numbers>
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
  const bool ownDetection = !opt.detectionImage.empty() && opt.detectionImage.size() == image.size();
  const Detection det = opt.detection ? *opt.detection
                                      : detectMarker(ownDetection ? opt.detectionImage : image,
                                                     detectOptionsFor(ownDetection ? opt.detectionImage : image, opt));
  {
    const double t = threadCpuUs();
    out.detectUs = t - t0;
    t0 = t;
  }
  out.markerId = det.status == "ok" || det.status == "wrong_id" ? det.markerId : -1;
  if (det.status != "ok") {
    out.status = det.status;
    out.message = det.message;
    return out;
  }

  // Through a lens with distortion (the calibration's, or a camera model's),
  // (B) and (C) run in undistorted geometry, where the sides are straight and
  // the circle a conic, with distances in sensor pixels (lens.h); `geo` is the
  // detection there. Without one, it is the detection itself.
  const std::shared_ptr<const LensUndistortion> lensTable = camera ? lensFor(*camera, image.cols, image.rows) : nullptr;
  const LensUndistortion* lens = lensTable.get();
  Detection geo = det;
  if (lens) {
    for (auto& c : geo.cornersPx)
      if (!lens->undistort(c, c)) {
        out.status = "fit_failed";
        out.message = "the calibration's distortion cannot be inverted at the marker's corner (" +
                      std::to_string(c.x) + ", " + std::to_string(c.y) + "): the model folds there";
        return out;
      }
    geo.markerToImage = markerHomography(geo.cornersPx);
  }

  // (B) Profiles across the circular edge. The band length depends on the blur,
  // which is what is measured: start at a guess, widen while the fits ask for more.
  const auto dirs = diskDirections(geo.markerToImage, opt.directions);
  const Obstacles obstacles = diskObstacles(geo.markerToImage, geo.markerId);
  // A camera model's extra Gaussian (its psf hooks' variance) widens the
  // blur's reach (3 sigma: 0.3 % of it beyond).
  const model::AppliedCameraModel* cameraModel = opt.cameraModel.get();
  const double gaussianSigmaPx = cameraModel ? std::sqrt(cameraModel->extraGaussVarPx2()) : 0.0;
  const double gaussReachPx = gaussianSigmaPx > 0 ? 3.0 * gaussianSigmaPx : 0.0;
  // r across the marker, where the model's r varies with depth.
  const DepthScales depthScales = depthScalesFor(cameraModel, opt.family, camera, markerSizeM,
                                                 depthHomography ? *depthHomography : geo.markerToImage, dirs.size());
  const bool scaled = cameraModel && cameraModel->rVariesWithDepth() && depthScales.applied();
  double largestScale = 1.0;
  if (scaled) {
    double smallest = 1.0;
    for (double v : depthScales.profile) largestScale = std::max(largestScale, v), smallest = std::min(smallest, v);
    BM_LOG(Estimation, Debug) << "the camera model's r across the disk: " << smallest << " to " << largestScale
                              << " times the centre's";
  }
  // The model's own uncertainty (exact family): its parameters, each moved by
  // its sigma, as what they change in the joint fit (ModelPerturbation).
  const model::ModelUncertainty* uncertainty =
      cameraModel && opt.family == PsfFamily::kExact && opt.modelUncertainty && !opt.modelUncertainty->empty()
          ? opt.modelUncertainty.get()
          : nullptr;
  bool shiftsValues = false;
  if (uncertainty && raw.image)
    for (const auto& sh : uncertainty->shifts)
      if (sh.hooks & (model::Effect::kResponseHook | model::Effect::kGainHook)) shiftsValues = true;
  double supportPx = 3.0 + gaussReachPx;
  std::vector<EdgeProfile> profiles;
  std::vector<PaperEdgeFit> paperFits;
  std::vector<size_t> keptDirections;
  std::vector<double> profileScales;
  PsfFitResult fit;
  for (int iteration = 0; iteration < kMaxBandRounds; ++iteration) {
    profiles = collectDiskProfiles(image, geo, opt, dirs, obstacles, supportPx, lens, &keptDirections, shiftsValues);
    profileScales.clear();
    if (scaled)
      for (size_t k : keptDirections) profileScales.push_back(depthScales.profile[k]);
    if (static_cast<int>(profiles.size()) < opt.minDirections) {
      std::ostringstream m;
      m << "only " << profiles.size() << " of " << opt.directions
        << " profiles across the circular edge are clear of the ID dots and sides at a blur support of " << supportPx
        << " px (need " << opt.minDirections << ")";
      out.status = "too_blurred";
      out.message = m.str();
      return out;
    }
    // The bands too short for the blur: widen them before the (costly) joint
    // fit. Judged first on about 16 of the profiles (their paper fits, a third
    // of this stage, are then redone on the wider bands); a narrow band that
    // passes here is still caught after the joint fit (below).
    paperFits.assign(profiles.size(), PaperEdgeFit{});
    // The exact family only starts from the paper fits (its joint fit refines
    // every edge): their widths to 1e-4 of the sum of squares are enough (to
    // 1e-6, a twentieth of stage B more, and the joint fit took as many steps).
    const double paperTolerance = opt.family == PsfFamily::kExact ? 1e-4 : 1e-10;
    std::vector<char> fitted(profiles.size(), 0);
    // The fits started from a neighbour and not yet compared with the others:
    // those far worse than the median get the grid's start too (recheck).
    std::vector<size_t> started;
    // The exact family's starts from the nearest fitted profile before (the
    // directions go round the circle in order), the grid where that fails.
    auto fitPaper = [&](size_t j) {
      if (fitted[j]) return;
      const PaperEdgeFit* near = nullptr;
      if (opt.family == PsfFamily::kExact)
        for (size_t k = j; k-- > 0 && j - k <= 4;)
          if (fitted[k] && paperFits[k].ok) {
            near = &paperFits[k];
            break;
          }
      // In order of s: the fits take the pixels beyond the blur from sums (only
      // the profiles fitted are sorted: the first round fits a quarter of them).
      sortBySignedDistance(profiles[j]);
      paperFits[j] = near ? fitPaperEdgeFrom(profiles[j], *near, paperTolerance) : fitPaperEdge(profiles[j], paperTolerance);
      fitted[j] = 1;
      if (near) started.push_back(j);
    };
    auto recheck = [&] {
      refitOutlyingPaperEdges(profiles, paperFits, started, paperTolerance);
      started.clear();
    };
    if (opt.family == PsfFamily::kExact && iteration < 4) {
      const size_t stride = std::max<size_t>(1, profiles.size() / 16);
      for (size_t j = 0; j < profiles.size(); j += stride) fitPaper(j);
      recheck();
      double quick = momentSupportPx(profiles, paperFits);
      if (!std::isfinite(quick)) {  // too few of them fitted: judged on all
        for (size_t j = 0; j < profiles.size(); ++j) fitPaper(j);
        recheck();
        quick = momentSupportPx(profiles, paperFits);
      }
      if (std::isfinite(quick) && quick > supportPx + 0.25) {
        supportPx = quick + 0.5;
        continue;
      }
    }
    for (size_t j = 0; j < profiles.size(); ++j) fitPaper(j);
    recheck();
    BM_LOG(Estimation, Debug) << "PSF fit at a blur support of " << supportPx << " px (round " << iteration + 1 << ")";
    // The support the bands must cover: the exact PSF's r + l (+ pixel).
    auto neededPx = [&](const PsfEstimate& p) {
      return p.rPx * largestScale + p.lPx + kPixelSupportPx + (opt.family == PsfFamily::kExact ? gaussReachPx : 0.0);
    };
    // The intervals only for the fit that is kept: the last round's, or one
    // whose bands were long enough.
    const bool lastRound = iteration == kMaxBandRounds - 1;
    auto kept = [&](const PsfEstimate& p) { return lastRound || neededPx(p) <= supportPx + 0.25; };
    // For the fit that is kept: what each of the model's parameters, moved by
    // its sigma, changes (its extra Gaussian, r's scale across the marker, the
    // samples' values).
    auto perturbations = [&]() {
      std::vector<ModelPerturbation> out;
      for (const auto& sh : uncertainty->shifts) {
        ModelPerturbation p;
        p.name = sh.name, p.sigma = sh.sigma;
        const model::AppliedCameraModel& moved = *sh.shifted;
        if (sh.hooks & model::Effect::kPsfHook) {
          p.gaussianSigmaPx = std::sqrt(moved.extraGaussVarPx2());
          if (scaled) {
            const DepthScales d2 = depthScalesFor(&moved, opt.family, camera, markerSizeM,
                                                  depthHomography ? *depthHomography : geo.markerToImage, dirs.size());
            if (d2.applied())
              for (size_t k : keptDirections) p.rScale.push_back(d2.profile[k]);
          }
        }
        if (shiftsValues && (sh.hooks & (model::Effect::kResponseHook | model::Effect::kGainHook)))
          p.valueShift = valueShifts(profiles, raw, *cameraModel, moved, (sh.hooks & model::Effect::kGainHook) != 0, lens);
        out.push_back(std::move(p));
      }
      return out;
    };
    fit = opt.family == PsfFamily::kPaper
              ? fitPaperPsf(profiles, paperFits)
              : fitExactPsf(profiles, paperFits, gaussianSigmaPx, opt.intervals, kept, profileScales,
                            uncertainty ? std::function<std::vector<ModelPerturbation>()>(perturbations)
                                        : std::function<std::vector<ModelPerturbation>()>());
    if (!fit.ok) {
      out.status = "fit_failed";
      out.message = fit.message;
      return out;
    }
    if (kept(fit.psf)) break;
    const double needed = neededPx(fit.psf);
    supportPx = needed + 0.5;
  }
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

  {
    const double t = threadCpuUs();
    out.psfUs = t - t0;
    t0 = t;
  }

  // (C) Corners and pose.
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
  if (scaled && !depthHomography) {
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
  {
    const double sigma = opt.family == PsfFamily::kExact ? gaussianSigmaPx : 0.0;
    for (int i = 0; i < 4; ++i) {
      const cv::Point2d d = out.corners[(i + 1) % 4] - out.corners[i];
      out.sideMtf50[i] = psfMtf50(opt.family, out.psf, sigma, normalizeAngle(std::atan2(d.y, d.x) + 0.5 * std::numbers::pi));
    }
    out.mtf50AlongMotion = psfMtf50(opt.family, out.psf, sigma, out.psf.thetaRad);
    out.mtf50AcrossMotion = psfMtf50(opt.family, out.psf, sigma, out.psf.thetaRad + 0.5 * std::numbers::pi);
  }
  if (camera && markerSizeM > 0) {
    CameraModel poseCamera = *camera;
    if (lens) poseCamera.distortion = {};
    out.pose = solvePose(corners, poseCamera, markerSizeM);
    if (!out.pose) {
      out.status = "fit_failed";
      out.message = "the pose could not be solved from the corners";
      out.edges.clear();
      out.psf = {};
      return out;
    }
    // A pose behind the camera, or from a calibration no lens gives, is not a
    // measurement: the PSF stands, the pose is withdrawn and the status says why.
    const double w = image.cols, h = image.rows;
    std::string implausible;
    if (!(camera->fx > 0.05 * w && camera->fx < 1000.0 * w && camera->fy > 0.05 * w && camera->fy < 1000.0 * w &&
          camera->fx < 20.0 * camera->fy && camera->fy < 20.0 * camera->fx))
      implausible = "the calibration's focal lengths (fx " + std::to_string(camera->fx) + ", fy " +
                    std::to_string(camera->fy) + " px) are implausible for a " + std::to_string(image.cols) +
                    " px wide image";
    else if (!(camera->cx > -0.5 * w && camera->cx < 1.5 * w && camera->cy > -0.5 * h && camera->cy < 1.5 * h))
      implausible = "the calibration's principal point (" + std::to_string(camera->cx) + ", " +
                    std::to_string(camera->cy) + ") is far outside the image";
    else if (!(out.pose->tvec[2] > 0))
      implausible = "the pose puts the marker behind the camera (tvec z " + std::to_string(out.pose->tvec[2]) +
                    " m): the calibration or the marker size in session.json is probably wrong";
    if (!implausible.empty()) {
      out.status = "implausible_pose";
      out.message = implausible;
      out.pose.reset();
      out.cornersUs = threadCpuUs() - t0;
      return out;
    }
    if (out.pose->ambiguous) {
      std::ostringstream m;
      m << "the pose is ambiguous: a second pose, tilted " << out.pose->alternative->rotationDifferenceRad * 180.0 / CV_PI
        << " deg the other way, fits the corners within their noise (" << out.pose->alternative->reprojectionRmsPx
        << " px against " << out.pose->reprojectionRmsPx << " px); both are given (a small or frontal marker: tilt it, or "
                                                           "bring it closer)";
      out.status = "ambiguous_pose";
      out.message = m.str();
      out.cornersUs = threadCpuUs() - t0;
      return out;
    }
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

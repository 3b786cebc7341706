#include "estimation/colour/bayer_estimate.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <sstream>
#include <ctime>

#include "config/status.h"
#include "estimation/detect.h"

namespace blurmatch::estimation::colour {

SampleLattice channelLattice(BayerPattern pattern, int channel) {
  SampleLattice l;
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x < 2; ++x) l.keep[static_cast<size_t>(y * 2 + x)] = bayerChannelAt(pattern, x, y) == channel;
  return l;
}

namespace {

// This thread's CPU time, microseconds (as the estimator's compute time).
double bayerThreadCpuUs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e6 + ts.tv_nsec * 1e-3;
}

template <typename T>
cv::Mat greenOf(const cv::Mat& mosaic, BayerPattern pattern) {
  cv::Mat out = mosaic.clone();
  const int w = mosaic.cols, h = mosaic.rows;
  if (w < 2 || h < 2) return out;
  // G where x + y is odd (RG, BG) or even (GR, GB).
  const int gParity = bayerChannelAt(pattern, 0, 0) == 1 ? 0 : 1;
  auto mirror = [](int v, int n) { return v < 0 ? -v : v >= n ? 2 * n - 2 - v : v; };
  for (int y = 0; y < h; ++y) {
    const T* row = mosaic.ptr<T>(y);
    const T* up = mosaic.ptr<T>(mirror(y - 1, h));
    const T* down = mosaic.ptr<T>(mirror(y + 1, h));
    T* o = out.ptr<T>(y);
    // The R and B sites of this row: x with x + y of the other parity.
    const int first = ((y + gParity) & 1) ^ 1;
    for (int x = first; x < w; x += 2) {
      const int left = x > 0 ? x - 1 : 1, right = x + 1 < w ? x + 1 : x - 1;
      const unsigned sum = static_cast<unsigned>(up[x]) + down[x] + row[left] + row[right];
      o[x] = static_cast<T>((sum + 2) / 4);
    }
  }
  return out;
}

double sdOfInterval(const ChannelEstimate& c) {
  return c.rIntervalValid ? std::max(1e-3, (c.rInterval95[1] - c.rInterval95[0]) / (2 * 1.96)) : NAN;
}

ChannelEstimate channelFrom(const FrameEstimate& e, const FrameEstimate& green, const cv::Point2d& p0) {
  ChannelEstimate c;
  c.status = e.status;
  c.message = e.message;
  // The PSF and the corners stand where only the pose failed.
  const bool fitted = e.status == "ok" || e.status == "ambiguous_pose" || e.status == "implausible_pose";
  if (!fitted) {
    c.lateral = c.lateralSd = NAN;
    return c;
  }
  c.status = "ok";
  c.rPx = e.psf.rPx;
  c.lPx = e.psf.lPx;
  c.thetaRad = e.psf.thetaRad;
  if (e.psf.interval95.valid) {
    c.rInterval95 = e.psf.interval95.r;
    c.rIntervalValid = true;
  } else if (e.psf.covValid) {
    const double sd = std::sqrt(std::max(0.0, e.psf.cov[0][0]));
    c.rInterval95 = {std::max(0.0, c.rPx - 1.96 * sd), c.rPx + 1.96 * sd};
    c.rIntervalValid = true;
  }
  c.corners = e.corners;
  // A side along the pixel grid with a sharp edge is seen by the channel's
  // sites (every other row and column) at one phase: where the edge's whole
  // transition, r + l |cos| + half a pixel each side, fits between two sites
  // (2 px apart across it), its position across the grid is not told. It is
  // told where the sites' phase against the side goes through half a period
  // (1 px across the grid) along it, or the blur spans a period. Such a
  // side's coordinate across it (x for a side near vertical) is left out at
  // both its corners.
  std::array<std::array<bool, 2>, 4> use{};
  for (auto& u : use) u = {true, true};
  std::string leftOut;
  for (int i = 0; i < 4; ++i) {
    const cv::Point2d d = green.corners[(i + 1) % 4] - green.corners[i];
    if (!(cv::norm(d) > 0)) continue;
    const double drift = std::min(std::abs(d.x), std::abs(d.y));  // across the grid, along the side
    const double normal = std::atan2(d.x, -d.y);
    const double support = e.psf.rPx + e.psf.lPx * std::abs(std::cos(normal - e.psf.thetaRad)) + 0.5;
    if (drift < 1.0 && support < 2.0) {
      const int axis = std::abs(d.y) > std::abs(d.x) ? 0 : 1;  // the coordinate across the side
      use[static_cast<size_t>(i)][static_cast<size_t>(axis)] = false;
      use[static_cast<size_t>((i + 1) % 4)][static_cast<size_t>(axis)] = false;
      leftOut += (leftOut.empty() ? "" : ", ") + std::to_string(i);
    }
  }
  // m from the corners: c_c - p0 = (1 + m)(c_G - p0), least squares over the
  // coordinates used; its sd from their residuals.
  double num = 0, den = 0;
  int used = 0;
  for (int i = 0; i < 4; ++i) {
    const cv::Point2d lever = green.corners[i] - p0, shift = e.corners[i] - green.corners[i];
    const double lv[2] = {lever.x, lever.y}, sh[2] = {shift.x, shift.y};
    for (int a = 0; a < 2; ++a)
      if (use[static_cast<size_t>(i)][static_cast<size_t>(a)]) num += sh[a] * lv[a], den += lv[a] * lv[a], ++used;
  }
  if (!leftOut.empty()) {
    std::ostringstream m;
    m << "side" << (leftOut.size() > 1 ? "s " : " ") << leftOut
      << " run along the pixel grid with a sharp edge in this channel: its sites see them at one phase, so the "
         "lateral magnification leaves out their coordinate across them ("
      << used << " of 8 corner coordinates used)";
    c.message += (c.message.empty() ? "" : "; ") + m.str();
  }
  if (used < 3 || !(den > 0)) {
    c.lateral = c.lateralSd = NAN;
    c.message += std::string(c.message.empty() ? "" : "; ") + "the lateral magnification is not measured";
    return c;
  }
  c.lateral = num / den;
  double sse = 0;
  for (int i = 0; i < 4; ++i) {
    const cv::Point2d lever = green.corners[i] - p0, shift = e.corners[i] - green.corners[i];
    const double lv[2] = {lever.x, lever.y}, sh[2] = {shift.x, shift.y};
    for (int a = 0; a < 2; ++a)
      if (use[static_cast<size_t>(i)][static_cast<size_t>(a)]) {
        const double res = sh[a] - c.lateral * lv[a];
        sse += res * res;
      }
  }
  c.lateralSd = std::sqrt(sse / (used - 1) / den);
  return c;
}

// The focus side: each side's predicted radii |s r + d_c| against the
// measured r_R and r_B (each with its sd, and green's r's), a side decided
// where the other's chi-square is worse by at least 9 (three standard
// deviations apart).
void focusSide(const FrameEstimate& green, const ColourOptions& options, ColourEstimate& out) {
  if (!options.axialPx) {
    out.focusReason = "the lens's axial chromatic aberration is not known (estimate --axial-ca D_R,D_B)";
    return;
  }
  if (out.red.status != "ok" || out.blue.status != "ok") {
    out.focusReason = "the red or the blue channel could not be fitted";
    return;
  }
  double sdG = NAN;
  if (green.psf.interval95.valid) sdG = (green.psf.interval95.r[1] - green.psf.interval95.r[0]) / (2 * 1.96);
  else if (green.psf.covValid) sdG = std::sqrt(std::max(0.0, green.psf.cov[0][0]));
  const double sdR = sdOfInterval(out.red), sdB = sdOfInterval(out.blue);
  if (!std::isfinite(sdG) || !std::isfinite(sdR) || !std::isfinite(sdB)) {
    out.focusReason = "a channel's r has no interval";
    return;
  }
  const double r = green.psf.rPx;
  const double d[2] = {(*options.axialPx)[0], (*options.axialPx)[1]};
  const double measured[2] = {out.red.rPx, out.blue.rPx};
  const double sd[2] = {sdR, sdB};
  auto chi2 = [&](int s) {
    double total = 0;
    for (int c = 0; c < 2; ++c) {
      const double predicted = std::abs(s * r + d[c]);
      const double var = sd[c] * sd[c] + sdG * sdG;
      total += (measured[c] - predicted) * (measured[c] - predicted) / var;
    }
    return total;
  };
  out.focusChi2Beyond = chi2(+1);
  out.focusChi2InFront = chi2(-1);
  std::ostringstream m;
  m.precision(3);
  m << "chi2 beyond " << out.focusChi2Beyond << ", in front " << out.focusChi2InFront << " (r_R " << measured[0]
    << " +- " << sdR << ", r_B " << measured[1] << " +- " << sdB << " px)";
  constexpr double kApart = 9.0;
  if (out.focusChi2InFront - out.focusChi2Beyond >= kApart) {
    out.defocusSign = 1;
    out.focusSide = "beyond";
  } else if (out.focusChi2Beyond - out.focusChi2InFront >= kApart) {
    out.defocusSign = -1;
    out.focusSide = "in_front";
  } else {
    out.focusReason = "the two sides fit r_R and r_B alike: " + m.str();
    return;
  }
  out.focusReason = m.str();
}

}  // namespace

cv::Mat greenForDetection(const cv::Mat& mosaic, BayerPattern pattern) {
  if (pattern == BayerPattern::kNone || mosaic.empty()) return mosaic.clone();
  return mosaic.depth() == CV_16U ? greenOf<uint16_t>(mosaic, pattern) : greenOf<uint8_t>(mosaic, pattern);
}

ColourFrameEstimate estimateBayerFrame(const cv::Mat& mosaic, const CameraModel* camera, double markerSizeM,
                                       const EstimatorOptions& base, const ColourOptions& options) {
  const double start = bayerThreadCpuUs();
  ColourFrameEstimate out;
  if (mosaic.empty() || (mosaic.type() != CV_8UC1 && mosaic.type() != CV_16UC1) ||
      options.pattern == BayerPattern::kNone) {
    out.green.status = "unreadable";
    out.green.message = "a Bayer frame is one channel of 8 or 16 bits, with its pattern";
    return out;
  }
  try {
    EstimatorOptions opt = base;
    opt.detectionImage = greenForDetection(mosaic, options.pattern);
    // (A) once for the three channels, on the green image.
    DetectOptions dopt;
    dopt.expectedId = base.expectedId;
    dopt.minSidePx = base.minSidePx;
    dopt.saturationLevel = base.saturationLevel > 0 ? base.saturationLevel : (mosaic.depth() == CV_16U ? 65535.0 : 255.0);
    opt.detection = std::make_shared<const Detection>(detectMarker(opt.detectionImage, dopt));
    opt.lattice = channelLattice(options.pattern, 1);
    opt.bandHalfWidthPx = options.greenBandHalfWidthPx;
    out.green = estimateFrame(mosaic, camera, markerSizeM, opt);
    const bool fitted =
        out.green.status == "ok" || out.green.status == "ambiguous_pose" || out.green.status == "implausible_pose";
    if (!fitted) {
      out.green.timeUs = bayerThreadCpuUs() - start;
      return out;
    }
    const cv::Point2d p0 = camera && camera->fx > 0 ? cv::Point2d(camera->cx, camera->cy)
                                                    : cv::Point2d(0.5 * (mosaic.cols - 1), 0.5 * (mosaic.rows - 1));
    ColourEstimate colour;
    for (int c : {0, 2}) {
      EstimatorOptions copt = opt;
      copt.lattice = channelLattice(options.pattern, c);
      copt.bandHalfWidthPx = options.redBlueBandHalfWidthPx;
      const FrameEstimate e = estimateFrame(mosaic, camera, markerSizeM, copt);
      (c == 0 ? colour.red : colour.blue) = channelFrom(e, out.green, p0);
    }
    focusSide(out.green, options, colour);
    // The frame's compute time: the green image, the three channels' fits.
    out.green.timeUs = bayerThreadCpuUs() - start;
    out.colour = colour;
  } catch (...) {
    out = ColourFrameEstimate{};
    out.green.status = "fit_failed";
    out.green.message = statusFromCurrentException("").message();
  }
  return out;
}

}  // namespace blurmatch::estimation::colour

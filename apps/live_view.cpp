#include "apps/live_view.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "render/live_window.h"

namespace blurmatch::app {

void FrameMailbox::put(int64_t index, const cv::Mat& image) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    ++offered_;
    if (slot_) ++skipped_;
    slot_ = Item{index, image};
  }
  ready_.notify_one();
}

std::optional<FrameMailbox::Item> FrameMailbox::take(std::chrono::milliseconds wait) {
  std::unique_lock<std::mutex> lock(mutex_);
  ready_.wait_for(lock, wait, [this] { return slot_.has_value(); });
  std::optional<Item> out;
  out.swap(slot_);
  return out;
}

int64_t FrameMailbox::offered() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return offered_;
}

int64_t FrameMailbox::skipped() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return skipped_;
}

RigMailbox::RigMailbox(size_t cameras) : cameras_(cameras), newest_(cameras, -1) {}

void RigMailbox::put(size_t camera, int64_t key, int64_t index, const cv::Mat& image) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    ++offered_;
    if (camera >= cameras_) return;
    newest_[camera] = std::max(newest_[camera], key);
    auto [it, fresh] = pending_.try_emplace(key);
    if (fresh) {
      it->second.frames.resize(cameras_);
      it->second.first = std::chrono::steady_clock::now();
    }
    if (it->second.frames[camera]) ++skipped_;  // a second frame of one trigger: the newer is kept
    it->second.frames[camera] = FrameMailbox::Item{index, image};
    while (pending_.size() > kMaxHeld) {
      for (const auto& f : pending_.begin()->second.frames) skipped_ += f ? 1 : 0;
      pending_.erase(pending_.begin());
    }
  }
  ready_.notify_one();
}

bool RigMailbox::ready(const Pending& p, int64_t key, std::chrono::steady_clock::time_point now,
                       std::chrono::milliseconds patience) const {
  if (closed_ || now - p.first >= patience) return true;
  for (size_t c = 0; c < cameras_; ++c)
    if (!p.frames[c] && newest_[c] <= key) return false;
  return true;
}

std::optional<RigMailbox::Set> RigMailbox::take(std::chrono::milliseconds wait, std::chrono::milliseconds patience) {
  std::unique_lock<std::mutex> lock(mutex_);
  const auto until = std::chrono::steady_clock::now() + wait;
  while (true) {
    const auto now = std::chrono::steady_clock::now();
    // The newest ready trigger; those before it are skipped.
    for (auto it = pending_.rbegin(); it != pending_.rend(); ++it) {
      if (!ready(it->second, it->first, now, patience)) continue;
      Set out{it->first, std::move(it->second.frames)};
      const auto end = std::next(it).base();  // the element `it` points at, as a forward iterator
      for (auto old = pending_.begin(); old != end; ++old)
        for (const auto& f : old->second.frames) skipped_ += f ? 1 : 0;
      pending_.erase(pending_.begin(), std::next(end));
      return out;
    }
    if (now >= until) return std::nullopt;
    // Woken by a frame, or in time for the oldest held trigger's patience.
    auto next = until;
    if (!pending_.empty()) next = std::min(next, pending_.begin()->second.first + patience);
    ready_.wait_until(lock, next);
  }
}

void RigMailbox::close() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    closed_ = true;
  }
  ready_.notify_one();
}

int64_t RigMailbox::offered() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return offered_;
}

int64_t RigMailbox::skipped() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return skipped_;
}

namespace {

const cv::Scalar kGreen(80, 220, 80), kAmber(40, 180, 255), kRed(60, 60, 240), kWhite(240, 240, 240);

void text(cv::Mat& img, const std::string& s, cv::Point at, const cv::Scalar& colour, double scale) {
  cv::putText(img, s, at + cv::Point(1, 1), cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(0, 0, 0), 2, cv::LINE_AA);
  cv::putText(img, s, at, cv::FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv::LINE_AA);
}

std::string fmt(const char* f, double a, double b = 0, double c = 0) {
  char buf[160];
  std::snprintf(buf, sizeof buf, f, a, b, c);
  return buf;
}

// The PSF's outline, magnified `k` times, centred at `c`: the seed's ellipse
// (semi-axes r + l along theta, r across), or the exact PSF's support (a disk
// of radius r swept along the segment of half-length l at theta).
std::vector<cv::Point> psfOutline(const render::BlurSpec& b, bool paper, cv::Point2d c, double k) {
  std::vector<cv::Point> pts;
  const double ct = std::cos(b.thetaRad), st = std::sin(b.thetaRad);
  constexpr int kSteps = 96;
  for (int i = 0; i < kSteps; ++i) {
    const double a = 2 * M_PI * i / kSteps;
    double x, y;  // along and across the motion
    if (paper) {
      x = (b.rPx + b.lPx) * std::cos(a);
      y = b.rPx * std::sin(a);
    } else {
      x = b.rPx * std::cos(a) + (std::cos(a) >= 0 ? b.lPx : -b.lPx);
      y = b.rPx * std::sin(a);
    }
    // Image y points down: theta is measured from +x towards +y, as the estimator's.
    pts.emplace_back(static_cast<int>(std::lround(c.x + k * (x * ct - y * st))),
                     static_cast<int>(std::lround(c.y + k * (x * st + y * ct))));
  }
  return pts;
}

}  // namespace

cv::Mat drawLiveOverlay(const FrameComposite& composite, double fullScale, int64_t index, const std::string& family,
                        const LiveCounters& counters, const std::string& pixelFormat) {
  cv::Mat bgr;
  if (auto shown = render::displayBgr(composite.image, pixelFormat, fullScale)) {
    bgr = std::move(*shown);
  } else {
    // An image that is not of its format (a grey composite of a colour frame): shown grey.
    cv::Mat grey;
    composite.image.convertTo(grey, CV_8U, 255.0 / std::max(1.0, fullScale));
    if (grey.channels() == 1) cv::cvtColor(grey, bgr, cv::COLOR_GRAY2BGR);
    else bgr = grey;
  }
  const FrameFacts& f = composite.facts;
  const bool ok = f.status == "ok";
  const double scale = std::clamp(bgr.cols / 1400.0, 0.4, 1.2);
  const int line = static_cast<int>(std::lround(26 * scale / 0.6));

  if (ok) {
    std::vector<cv::Point> quad;
    for (const auto& p : f.corners) quad.emplace_back(static_cast<int>(std::lround(p.x)), static_cast<int>(std::lround(p.y)));
    cv::polylines(bgr, quad, true, kGreen, 1, cv::LINE_AA);
    // The PSF at the marker's centre, magnified so that it reads at a glance.
    cv::Point2d c(0, 0);
    for (const auto& p : f.corners) c += p / 4.0;
    const double extent = std::max(0.5, f.blur.rPx + f.blur.lPx);
    const double k = std::clamp(40.0 * scale / extent, 2.0, 40.0);
    const auto outline = psfOutline(f.blur, family == "paper", c, k);
    cv::polylines(bgr, outline, true, kAmber, 2, cv::LINE_AA);
    text(bgr, fmt("PSF x%.0f", k), cv::Point(static_cast<int>(c.x + k * extent + 6), static_cast<int>(c.y)), kAmber,
         0.8 * scale);
  }
  const cv::Scalar statusColour = ok ? (composite.why.empty() ? kGreen : kAmber) : kRed;
  std::string first = "frame " + std::to_string(index) + "  " + f.status;
  if (ok) {
    first += fmt("  r %.2f px  l %.2f px  theta %.1f deg", f.blur.rPx, f.blur.lPx, f.blur.thetaRad * 180.0 / M_PI) +
             "  (psf " + family + ")";
  } else if (!f.message.empty()) {
    first += ": " + f.message;
  }
  text(bgr, first, cv::Point(10, line), statusColour, scale);
  std::string second = fmt("estimate %.1f ms  loop %.1f ms", f.timeUs / 1000.0, counters.loopMs) +
                       "   shown " + std::to_string(counters.shown) + "  skipped " + std::to_string(counters.skipped) +
                       "  recorded " + std::to_string(counters.captured);
  text(bgr, second, cv::Point(10, 2 * line), kWhite, 0.85 * scale);
  if (!composite.why.empty() && ok) text(bgr, "not composited: " + composite.why, cv::Point(10, 3 * line), kAmber, 0.85 * scale);
  return bgr;
}

}  // namespace blurmatch::app

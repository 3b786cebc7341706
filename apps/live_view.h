// The live view of `blurmatch run`: a one-frame mailbox between the capture's
// writer and the live loop (the writer never waits: a frame the live loop has
// not taken yet is replaced by the newer one and counted as skipped), and the
// overlay the live loop draws: the composited frame in colour with the
// marker's corners, the PSF's shape magnified, and the fit's status.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "apps/frame_composite.h"

namespace blurmatch::app {

class FrameMailbox {
 public:
  struct Item {
    int64_t index = 0;
    cv::Mat image;
  };
  // Never blocks for longer than a lock: replaces a frame not taken yet.
  void put(int64_t index, const cv::Mat& image);
  // The newest frame, waiting up to `wait` for one; nullopt when none came.
  std::optional<Item> take(std::chrono::milliseconds wait);
  int64_t offered() const;
  int64_t skipped() const;

 private:
  mutable std::mutex mutex_;
  std::condition_variable ready_;
  std::optional<Item> slot_;
  int64_t offered_ = 0, skipped_ = 0;
};

// The live view of a rig of several cameras: frames gathered by trigger, so
// that what is shown side by side is one instant seen by every camera. A
// trigger is ready to show when every camera has its frame, or when each
// camera without one has already answered a later trigger (its frame will not
// come), or when it has waited `patience` (a camera that stopped). The newest
// ready trigger is shown; older ones are skipped (they are in the sessions).
class RigMailbox {
 public:
  explicit RigMailbox(size_t cameras);
  // `key`: the frame's trigger index (its line index when untriggered).
  void put(size_t camera, int64_t key, int64_t index, const cv::Mat& image);
  struct Set {
    int64_t key = 0;
    std::vector<std::optional<FrameMailbox::Item>> frames;  // by camera; empty: no frame for this trigger
  };
  // The newest ready trigger, waiting up to `wait` for one; nullopt when none.
  std::optional<Set> take(std::chrono::milliseconds wait, std::chrono::milliseconds patience);
  // No more frames: every trigger still held is ready.
  void close();
  int64_t offered() const;
  int64_t skipped() const;

 private:
  struct Pending {
    std::vector<std::optional<FrameMailbox::Item>> frames;
    std::chrono::steady_clock::time_point first;
  };
  bool ready(const Pending& p, int64_t key, std::chrono::steady_clock::time_point now,
             std::chrono::milliseconds patience) const;
  static constexpr size_t kMaxHeld = 64;  // triggers held at most (the oldest skipped beyond)
  mutable std::mutex mutex_;
  std::condition_variable ready_;
  size_t cameras_;
  std::map<int64_t, Pending> pending_;
  std::vector<int64_t> newest_;  // per camera, the newest key it answered (-1: none)
  bool closed_ = false;
  int64_t offered_ = 0, skipped_ = 0;
};

struct LiveCounters {
  int64_t shown = 0;     // frames the live loop drew
  int64_t skipped = 0;   // frames it could not keep up with (they are in the session)
  int64_t captured = 0;  // frames with an image written to the session so far
  double loopMs = 0;     // the last frame's estimate + composite + draw
};

// An 8-bit BGR picture of `composite` (frames of any bit depth, scaled by
// fullScale; of a colour `pixelFormat`, a Bayer mosaic demosaiced for display
// only: render::displayBgr) with the overlay. `family` is "exact" (the PSF's
// support: a disk swept along the motion segment) or "paper" (the seed's ellipse).
cv::Mat drawLiveOverlay(const FrameComposite& composite, double fullScale, int64_t index, const std::string& family,
                        const LiveCounters& counters, const std::string& pixelFormat = "Mono8");

}  // namespace blurmatch::app

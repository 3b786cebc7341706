// The "gpiod" trigger backend: pulses on a GPIO output line through libgpiod
// (v1 API), and optionally the camera's strobe / ExposureActive output read
// back on an input line with edge events. With gpio_probe.cpp, the only code
// that includes gpiod.h.
#include <gpiod.h>
#include <time.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <thread>

#include "acquisition/pulse_trigger.h"
#include "config/log.h"

namespace blurmatch::acquisition {
namespace {

int64_t clockNs(clockid_t c) {
  timespec ts{};
  clock_gettime(c, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

class GpiodTrigger final : public PulseTrigger {
 public:
  static Expected<std::unique_ptr<TriggerBackend>> create(const TriggerOptions& o) {
    auto t = std::unique_ptr<GpiodTrigger>(new GpiodTrigger());
    errno = 0;
    t->chip_ = o.chip.rfind("/", 0) == 0 ? gpiod_chip_open(o.chip.c_str()) : gpiod_chip_open_lookup(o.chip.c_str());
    if (!t->chip_)
      return notFound("no GPIO chip " + o.chip + ": " + std::strerror(errno ? errno : ENOENT) +
                      " (`blurmatch doctor` lists the chips; a rig file names one in trigger.chip)");
    t->label_ = "gpiod " + std::string(gpiod_chip_name(t->chip_)) + " line " + std::to_string(o.line);
    int lines = static_cast<int>(gpiod_chip_num_lines(t->chip_));
    if (o.line < 0 || o.line >= lines)
      return invalidArgument("GPIO line " + std::to_string(o.line) + " is out of range: " + o.chip + " has lines 0.." +
                             std::to_string(lines - 1));
    t->out_ = gpiod_chip_get_line(t->chip_, static_cast<unsigned>(o.line));
    if (!t->out_ || gpiod_line_request_output(t->out_, "blurmatch-trigger", 0) != 0) {
      int e = errno;
      t->out_ = nullptr;
      return deviceError("GPIO line " + std::to_string(o.line) + " of " + o.chip + " cannot be driven: " +
                         std::strerror(e) + (e == EBUSY ? " (another program holds it: `gpioinfo` shows which)" : ""));
    }
    if (o.strobeLine) {
      if (*o.strobeLine < 0 || *o.strobeLine >= lines)
        return invalidArgument("strobe line " + std::to_string(*o.strobeLine) + " is out of range: " + o.chip +
                               " has lines 0.." + std::to_string(lines - 1));
      t->in_ = gpiod_chip_get_line(t->chip_, static_cast<unsigned>(*o.strobeLine));
      if (!t->in_ || gpiod_line_request_both_edges_events(t->in_, "blurmatch-strobe") != 0) {
        int e = errno;
        t->in_ = nullptr;
        return deviceError("strobe line " + std::to_string(*o.strobeLine) + " of " + o.chip +
                           " cannot be read: " + std::strerror(e));
      }
      t->setReadsStrobes();
      t->reading_ = true;
      t->reader_ = std::thread([p = t.get()] { p->readStrobes(); });
    }
    return std::unique_ptr<TriggerBackend>(std::move(t));
  }
  ~GpiodTrigger() override {
    stopPulses();
    reading_ = false;
    if (reader_.joinable()) reader_.join();
    if (out_) gpiod_line_release(out_);
    if (in_) gpiod_line_release(in_);
    if (chip_) gpiod_chip_close(chip_);
  }
  std::string name() const override { return label_; }

 protected:
  Status setLevel(bool high, int64_t, int64_t) override {
    if (gpiod_line_set_value(out_, high ? 1 : 0) != 0)
      return deviceError(label_ + ": cannot set the line: " + std::strerror(errno));
    return Status::ok();
  }
  void finish() override { gpiod_line_set_value(out_, 0); }

 private:
  GpiodTrigger() = default;
  // Strobe edges carry the kernel's timestamp (CLOCK_MONOTONIC on kernels >= 5.7);
  // they are moved to CLOCK_REALTIME with the offset between the clocks now.
  // The kernel queues a line's edge events in order, so a rising edge read
  // says that every pulse before it is in (the watermark a frame waits on);
  // the queue is read until empty, then the pass is reported (settleStrobes).
  void readStrobes() {
    int64_t riseNs = -1;
    bool more = false;  // the last wait found events: look again at once
    gpiod_line_event events[16];
    while (reading_) {
      timespec timeout{0, more ? 0 : 10000000};
      int r = gpiod_line_event_wait(in_, &timeout);
      if (r < 0) {
        BM_LOG(Trigger, Error) << label_ << ": strobe line wait failed: " << std::strerror(errno);
        return;
      }
      more = r > 0;
      if (!more) {
        strobeInputDrained();
        continue;
      }
      const int n = gpiod_line_event_read_multiple(in_, events, 16);
      if (n <= 0) continue;
      const int64_t offset = clockNs(CLOCK_REALTIME) - clockNs(CLOCK_MONOTONIC);
      for (int i = 0; i < n; ++i) {
        const gpiod_line_event& ev = events[i];
        const int64_t t = static_cast<int64_t>(ev.ts.tv_sec) * 1000000000LL + ev.ts.tv_nsec + offset;
        if (ev.event_type == GPIOD_LINE_EVENT_RISING_EDGE) {
          // Two rising edges in a row: the kernel's queue overflowed and the
          // falling edge between them was lost; that pulse is not measured.
          if (riseNs >= 0) {
            BM_LOG(Trigger, Debug) << label_ << ": a strobe pulse lost its falling edge";
          }
          riseNs = t;
          strobeRose(t);
        } else if (riseNs >= 0) {
          addStrobe({riseNs, t - riseNs});
          riseNs = -1;
        }
      }
    }
  }
  gpiod_chip* chip_ = nullptr;
  gpiod_line* out_ = nullptr;
  gpiod_line* in_ = nullptr;
  std::string label_;
  std::atomic<bool> reading_{false};
  std::thread reader_;
};

}  // namespace

Expected<std::unique_ptr<TriggerBackend>> createGpiodTrigger(const TriggerOptions& options) {
  return GpiodTrigger::create(options);
}

}  // namespace blurmatch::acquisition

// The trigger interface: pulses on an output line at a rate and width, each
// rising edge timestamped (host CLOCK_REALTIME, the clock FrameMeta's
// systemTimestampNs uses), and optionally the camera's strobe / ExposureActive
// output read back on an input line.
//
// Backends: "gpiod" (libgpiod v1, acquisition/gpio/, the only code with gpiod.h)
// and "sim" (acquisition/sim/: the simulated GPIO line, a UDP "wire" on loopback
// to the simulated camera's Line1, see wire/trigger_wire.h).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "config/status.h"

namespace blurmatch::acquisition {

struct TriggerEdge {
  int64_t index = 0;        // 0, 1, 2 ... in firing order
  int64_t timestampNs = 0;  // CLOCK_REALTIME of the rising edge
};

// One exposure read back on the strobe line (rising to falling edge).
struct StrobePulse {
  int64_t startNs = 0;
  int64_t lengthNs = 0;
};

// What the strobe reader delivered since the last call: the pulses, in the
// order they started, and how far the line is known to be complete.
struct StrobeBatch {
  std::vector<StrobePulse> pulses;
  // Every pulse that started at or before this host time has been delivered
  // (in this batch or an earlier one); 0: nothing known. The reader reads the
  // line's edges in order, so it is at least the start of the last pulse.
  int64_t completeThroughNs = 0;
};

struct TriggerOptions {
  std::string backend = "sim";  // "gpiod" | "sim"
  // gpiod: the chip (a path such as /dev/gpiochip0, or a chip name or label)
  // and the output line offset; strobeLine: an input line, read with edge events.
  std::string chip = "/dev/gpiochip0";
  int line = 0;
  std::optional<int> strobeLine;
  // sim: where the simulated camera listens for edges ("127.0.0.2"); the port
  // is the wire's (wire/trigger_wire.h) unless set.
  std::string simAddress = "127.0.0.2";
  int simPort = 0;
  // More simulated cameras on the same wire (a multi-camera rig): each edge
  // goes to every one, as one GPIO line fans out to several trigger inputs.
  std::vector<std::string> simMoreAddresses;
  // sim with a strobe line: the one camera address whose strobe datagrams are
  // read (every simulated camera sends its own back); empty: any.
  std::string simStrobeFrom;
};

class TriggerBackend {
 public:
  virtual ~TriggerBackend() = default;
  virtual std::string name() const = 0;
  // Starts pulsing: a rising edge every 1/rateHz seconds, held high widthUs.
  // InvalidArgument if the rate is not positive or the width is not shorter
  // than the period; DeviceError if the line cannot be driven.
  virtual Status start(double rateHz, double widthUs) = 0;
  // Stops pulsing (the line is left low) and joins the pulse thread. Safe twice.
  virtual void stop() = 0;
  // Edges fired since the last call (moves them out), in order.
  virtual std::vector<TriggerEdge> takeEdges() = 0;
  // Strobe pulses read back since the last call; empty without a strobe line.
  virtual std::vector<StrobePulse> takeStrobes() = 0;
  // The same with the reader's watermark (a frame waits for its pulse until
  // the watermark says it will not come: acquisition/strobe_matcher.h). The
  // default: takeStrobes(), the watermark the last pulse's start.
  virtual StrobeBatch takeStrobeBatch();
  // True where a strobe line is read: its pulses come, in order, and frames
  // wait for theirs. False (the default) where none is read.
  virtual bool readsStrobes() const { return false; }
  // Returns once the strobe reader has read every edge the line had delivered
  // to this host when it was called (a full pass over its input that began
  // after the call), or after `limitMs` (a reader that stopped); false then.
  // The end of a capture: the last frames' pulses are in before they are
  // written. The default (no reader) returns true at once.
  virtual bool settleStrobes(int limitMs) {
    (void)limitMs;
    return true;
  }
  // Total edges fired since start.
  virtual int64_t edgesFired() const = 0;
};

// Creates a trigger backend. For gpiod: NotFound "no GPIO chip /dev/gpiochip0:
// <reason>" where the chip is not there, DeviceError if the line is busy or out
// of range; for sim: IoError if the socket cannot be made. InvalidArgument for
// an unknown backend name.
Expected<std::unique_ptr<TriggerBackend>> createTrigger(const TriggerOptions& options);

}  // namespace blurmatch::acquisition

// The simulated GPIO wire between the simulated trigger (acquisition's "sim"
// trigger backend, the output line) and the simulated camera's Line1 input:
// one UDP datagram on loopback per edge. A header library of its own
// (blurmatch::wire, no dependencies), which both sides link: acquisition/sim
// (the trigger, and the strobe input) and hw_sim/camera (the camera).
//
// Order: each side sends its edges in the order they happen, and loopback
// keeps a sender's datagrams in order. The camera's strobe (line 2) for a
// frame goes out before the frame's first GVSP packet, exposures in the order
// they started; so the strobe reader, reading in order, knows that every
// pulse that started before the last one it read has been delivered.
//
// Datagram (24 bytes, little endian):
//   0  char[4]  magic "BMTW"
//   4  uint8    version (1)
//   5  uint8    level after the edge: 1 = rising, 0 = falling
//   6  uint16   line (1 for Line1)
//   8  int64    edge index (rising edges counted from 0)
//  16  int64    CLOCK_REALTIME of the edge, ns
#pragma once

#include <cstdint>
#include <cstring>
#include <optional>

namespace blurmatch::wire {

// The UDP port the simulated camera listens on for edges (on its own address).
inline constexpr int kTriggerWirePort = 39561;
// The camera's strobe output (ExposureActive) on the same wire format, line 2,
// sent back to whoever sent the trigger edges: rising at the start of
// exposure, falling at its end, each with its instant.
inline constexpr uint16_t kStrobeWireLine = 2;
inline constexpr int kTriggerWireDatagramSize = 24;

struct WireEdge {
  bool rising = true;
  uint16_t line = 1;
  int64_t index = 0;
  int64_t timestampNs = 0;
};

inline void encodeWireEdge(const WireEdge& e, unsigned char out[kTriggerWireDatagramSize]) {
  std::memcpy(out, "BMTW", 4);
  out[4] = 1;
  out[5] = e.rising ? 1 : 0;
  out[6] = static_cast<unsigned char>(e.line & 0xff);
  out[7] = static_cast<unsigned char>(e.line >> 8);
  for (int i = 0; i < 8; ++i) out[8 + i] = static_cast<unsigned char>(static_cast<uint64_t>(e.index) >> (8 * i));
  for (int i = 0; i < 8; ++i) out[16 + i] = static_cast<unsigned char>(static_cast<uint64_t>(e.timestampNs) >> (8 * i));
}

// The edge, or nothing if the datagram is not one of ours.
inline std::optional<WireEdge> decodeWireEdge(const unsigned char* data, long size) {
  if (size != kTriggerWireDatagramSize || std::memcmp(data, "BMTW", 4) != 0 || data[4] != 1) return std::nullopt;
  WireEdge e;
  e.rising = data[5] != 0;
  e.line = static_cast<uint16_t>(data[6] | (data[7] << 8));
  uint64_t index = 0, ts = 0;
  for (int i = 0; i < 8; ++i) index |= static_cast<uint64_t>(data[8 + i]) << (8 * i);
  for (int i = 0; i < 8; ++i) ts |= static_cast<uint64_t>(data[16 + i]) << (8 * i);
  e.index = static_cast<int64_t>(index);
  e.timestampNs = static_cast<int64_t>(ts);
  return e;
}

}  // namespace blurmatch::wire

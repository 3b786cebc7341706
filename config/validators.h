// One validator per physical concept, shared by every reader of outside input
// (scenes, camera models, diagnosis JSON, rigs, calibrations, sessions), so that
// one value is judged by the same rule wherever it is read. Each returns the
// problem (the field, relative to the caller's block, and what is wrong with it)
// or nothing; the caller puts its file, line and block in front
// (Problem::where / toString), so every message names the file and the field.
//
// And text from files is data: escapeForTerminal() makes any string read from a
// file safe to print (control characters and escape sequences shown, not obeyed).
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace blurmatch::validators {

struct Problem {
  std::string field;  // relative to the caller's block: "fx", "distortion[2]", "k1"
  std::string text;   // "1e-300 is out of range [3.2, 640000] (0.01 to 1000 times the image's longer side, 320 px)"
  // "<prefix><field>: <text>", prefix such as "camera.yaml line 4: camera."
  std::string toString(std::string_view prefix = {}) const;
};
using Check = std::optional<Problem>;

// A number for a message: integers as integers, else up to 6 significant digits.
std::string formatValue(double v);

// --- Image size: integral, 1 .. limits::kMaxImageSide a side, at most
// limits::kMaxImagePixels (the limits every session is read with). Fields "width", "height".
Check imageSize(double width, double height);

// --- Bit depth: an integer 1..16. Field "bit_depth".
Check bitDepth(double bits);

// --- Intrinsics of a pinhole camera with OpenCV's distortion, for an image of
// width x height pixels: every value finite; fx, fy within kMinFocalPerSide ..
// kMaxFocalPerSide times the longer side; the principal point at most one image
// width (height) outside the image; skew at most kMaxSkewPerFocal of fx; K[2][2] 1
// and the rest of K's last row 0; each distortion coefficient within
// +-kMaxDistortion. Fields "fx", "fy", "cx", "cy", "skew", "K[2][2]", "distortion[i]".
inline constexpr double kMinFocalPerSide = 0.005;
inline constexpr double kMaxFocalPerSide = 1000.0;
inline constexpr double kMaxSkewPerFocal = 1e-3;
inline constexpr double kMaxDistortion = 100.0;
struct Intrinsics {
  double fx = 0, fy = 0, cx = 0, cy = 0;
  double skew = 0;                       // K[0][1]
  std::array<double, 3> lastRow{0, 0, 1};  // K[2][0], K[2][1], K[2][2]
  double k10 = 0;                        // K[1][0]
  std::array<double, 5> distortion{};    // k1, k2, p1, p2, k3
};
Check intrinsics(const Intrinsics& k, int width, int height);
// The distortion coefficients alone (a scene's, a fitted lens_distortion's).
Check distortion(const std::array<double, 5>& d);

// --- A gain field over the frame, radial about (cx, cy) (rho the distance from it
// over half the image diagonal), as its effect computes it: `gain(x, y)` is the
// effect's own formula, this the one rule on it. It must stay at least kMinGain
// over the whole frame [-0.5, w - 0.5] x [-0.5, h - 0.5]. Along the segment from
// the frame's point nearest the centre (the centre itself when inside) to its
// farthest corner, rho grows over the frame's whole range, so the field's least
// value over the frame is its least there: checked at both ends and where a
// scan of the segment, refined by golden section, finds it between them (exact
// for a profile with one turn in rho, vignetting's). `values` are the effect's
// parameters (each must be finite; the message names them); the problem's field
// is the first of them ("k1").
inline constexpr double kMinGain = 0.05;
using GainAt = std::function<double(double x, double y)>;
Check gainField(const GainAt& gain, double cx, double cy, const std::vector<std::pair<std::string, double>>& values,
                int width, int height);

// --- A noise model (variance read_dn^2 + shot_dn2_per_dn * signal): finite,
// read_dn >= 0, and the variance not negative anywhere over 0 .. fullScaleDn.
// Fields "read_dn", "shot_dn2_per_dn".
Check noiseModel(double readDn, double shotDn2PerDn, double fullScaleDn);

// --- A marker's side (metres): 1 mm to 10 m, as `marker --size-mm` prints. Field "size_m".
inline constexpr double kMinMarkerM = 0.001;
inline constexpr double kMaxMarkerM = 10.0;
Check markerSize(double sizeM);

// --- A timestamp series (frame index, timestamp_ns), in capture order.
struct TimestampFindings {
  int64_t count = 0;
  int64_t backwards = 0;           // steps where the timestamp decreases
  int64_t repeats = 0;             // steps where it equals the one before
  std::optional<int64_t> firstBackwardsIndex, firstRepeatIndex;  // the frame where it first happens
  bool allEqual = false;           // two or more, every one the same
  double spanS = 0;                // last - first, in seconds, computed without overflow
  bool spanAbsurd = false;         // above kMaxSpanS (a clock that is not a camera's)
  bool monotonic() const { return backwards == 0 && repeats == 0; }
  // What is wrong, in one sentence ("timestamp_ns runs backwards 3 times (first at frame 7), ..."),
  // empty when the series is monotonic and its span sane.
  std::string describe() const;
};
inline constexpr double kMaxSpanS = 366.0 * 86400.0 * 10;  // ten years
TimestampFindings timestampSeries(const std::vector<std::pair<int64_t, int64_t>>& indexAndTimestamp);

// --- Text from a file, made safe for a terminal: C0 controls (but tab), DEL and
// C1 controls (U+0080..U+009F, and the raw bytes 0x80..0x9F of invalid UTF-8) are
// written as \xNN (ESC as \x1b), a newline as \n, CR as \r; everything else (valid
// UTF-8 included) is kept. So an escape sequence in a session's `source`, a frame
// path or a camera name is printed as text, never obeyed.
std::string escapeForTerminal(std::string_view text);

}  // namespace blurmatch::validators

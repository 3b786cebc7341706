// The shared validators (config/validators.h).
#include "config/validators.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <tuple>

#include "config/limits.h"

namespace blurmatch::validators {
namespace {

Problem problem(std::string field, std::string text) { return Problem{std::move(field), std::move(text)}; }

std::string range(double lo, double hi) {
  std::string out = "[";
  out += formatValue(lo);
  out += ", ";
  out += formatValue(hi);
  out += "]";
  return out;
}

// Not finite: a message of its own (a range would say "nan is outside [...]").
Check finite(const std::string& field, double v) {
  if (std::isfinite(v)) return std::nullopt;
  return problem(field, formatValue(v) + " is not a finite number");
}

Check side(const char* field, double v) {
  if (!std::isfinite(v) || v != std::floor(v))
    return problem(field, formatValue(v) + " is not an integer (pixels)");
  if (v < 1 || v > limits::kMaxImageSide)
    return problem(field, formatValue(v) + " is out of range " + range(1, limits::kMaxImageSide) +
                              " (docs/input-limits.md)");
  return std::nullopt;
}

}  // namespace

std::string Problem::toString(std::string_view prefix) const {
  return std::string(prefix) + field + ": " + text;
}

std::string formatValue(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  if (v == std::floor(v) && std::abs(v) < 1e15) {
    char buf[32];
    std::snprintf(buf, sizeof(buf), "%.0f", v);
    return buf;
  }
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.6g", v);
  return buf;
}

Check imageSize(double width, double height) {
  if (auto p = side("width", width)) return p;
  if (auto p = side("height", height)) return p;
  const double pixels = width * height;
  if (pixels > static_cast<double>(limits::kMaxImagePixels))
    return problem("width", formatValue(width) + " x " + formatValue(height) + " is " +
                                formatValue(std::floor(pixels / double(1 << 20))) + " Mpx; a frame is at most " +
                                std::to_string(limits::kMaxImagePixels >> 20) + " Mpx (docs/input-limits.md)");
  return std::nullopt;
}

Check bitDepth(double bits) {
  if (!std::isfinite(bits) || bits != std::floor(bits))
    return problem("bit_depth", formatValue(bits) + " is not an integer from 1 to 16");
  if (bits < 1 || bits > 16) return problem("bit_depth", formatValue(bits) + " is out of range " + range(1, 16));
  return std::nullopt;
}

Check distortion(const std::array<double, 5>& d) {
  for (size_t i = 0; i < 5; ++i) {
    const std::string field = "distortion[" + std::to_string(i) + "]";
    if (auto p = finite(field, d[i])) return p;
    if (std::abs(d[i]) > kMaxDistortion)
      return problem(field, formatValue(d[i]) + " is out of range " + range(-kMaxDistortion, kMaxDistortion));
  }
  return std::nullopt;
}

Check intrinsics(const Intrinsics& k, int width, int height) {
  for (auto [field, v] : {std::pair<const char*, double>{"fx", k.fx}, {"fy", k.fy}, {"cx", k.cx}, {"cy", k.cy},
                          {"skew", k.skew}, {"K[1][0]", k.k10}, {"K[2][0]", k.lastRow[0]},
                          {"K[2][1]", k.lastRow[1]}, {"K[2][2]", k.lastRow[2]}})
    if (auto p = finite(field, v)) return p;
  const bool sized = width > 0 && height > 0;
  // Without the image's size (a calibration that gives none, read alone), the
  // bounds of any image blurmatch reads.
  const double longer = sized ? std::max(width, height) : 0.0;
  const double lo = kMinFocalPerSide * (sized ? longer : 1.0);
  const double hi = kMaxFocalPerSide * (sized ? longer : double(limits::kMaxImageSide));
  const std::string why = sized ? " (" + formatValue(kMinFocalPerSide) + " to " + formatValue(kMaxFocalPerSide) +
                                      " times the image's longer side, " + formatValue(longer) + " px)"
                                : " (pixels)";
  for (auto [field, v] : {std::pair<const char*, double>{"fx", k.fx}, {"fy", k.fy}})
    if (!(v >= lo && v <= hi)) return problem(field, formatValue(v) + " is out of range " + range(lo, hi) + why);
  for (auto [field, v, size] : {std::tuple<const char*, double, int>{"cx", k.cx, width}, {"cy", k.cy, height}}) {
    if (!sized) break;
    const double a = -0.5 - size, b = size - 0.5 + size;
    if (!(v >= a && v <= b))
      return problem(field, formatValue(v) + " is out of range " + range(a, b) +
                                " (the principal point lies at most one image " +
                                (field[1] == 'x' ? "width" : "height") + " outside the " + std::to_string(width) +
                                "x" + std::to_string(height) + " image)");
  }
  if (std::abs(k.skew) > kMaxSkewPerFocal * k.fx)
    return problem("skew", formatValue(k.skew) + " (K[0][1]) is more than " + formatValue(kMaxSkewPerFocal) +
                               " fx: the session holds no skew, so it must be 0 or negligible");
  if (k.k10 != 0.0) return problem("K[1][0]", formatValue(k.k10) + " must be 0 (a camera matrix is upper triangular)");
  if (k.lastRow[0] != 0.0 || k.lastRow[1] != 0.0)
    return problem(k.lastRow[0] != 0.0 ? "K[2][0]" : "K[2][1]",
                   formatValue(k.lastRow[0] != 0.0 ? k.lastRow[0] : k.lastRow[1]) +
                       " must be 0 (a camera matrix's last row is 0 0 1)");
  if (std::abs(k.lastRow[2] - 1.0) > 1e-9)
    return problem("K[2][2]", formatValue(k.lastRow[2]) + " must be 1 (a camera matrix's last row is 0 0 1)");
  return distortion(k.distortion);
}

Check gainField(const GainAt& gain, double cx, double cy, const std::vector<std::pair<std::string, double>>& values,
                int width, int height) {
  const std::string field = values.empty() ? std::string("gain") : values.front().first;
  for (const auto& [name, v] : values)
    if (auto p = finite(name, v)) return p;
  if (auto p = finite("cx", cx)) return p;
  if (auto p = finite("cy", cy)) return p;
  const double w = width, h = height;
  const double half = 0.5 * std::hypot(w, h);
  if (!(half > 0)) return problem(field, "the image has no size to check the gain over");
  // The segment from the frame's point nearest the centre to its farthest corner.
  const double nx = std::clamp(cx, -0.5, w - 0.5), ny = std::clamp(cy, -0.5, h - 0.5);
  double fx = -0.5, fy = -0.5;
  for (double u : {-0.5, w - 0.5})
    for (double v : {-0.5, h - 0.5})
      if (std::hypot(u - cx, v - cy) > std::hypot(fx - cx, fy - cy)) fx = u, fy = v;
  auto at = [&](double t) { return gain(nx + t * (fx - nx), ny + t * (fy - ny)); };
  double worstT = 0, worst = at(0.0);
  auto keep = [&](double t, double g) {
    if (!std::isnan(worst) && (std::isnan(g) || g < worst)) worst = g, worstT = t;  // a NaN is kept: refused below
  };
  keep(1.0, at(1.0));
  // Between the ends: the least of a scan, refined by golden section in its bracket.
  constexpr int kSteps = 64;
  int best = 0;
  double bestG = at(0.0);
  for (int i = 1; i <= kSteps; ++i)
    if (const double g = at(double(i) / kSteps); g < bestG) bestG = g, best = i;
  keep(double(best) / kSteps, bestG);
  if (best > 0 && best < kSteps) {
    const double r = 0.5 * (std::sqrt(5.0) - 1.0);
    double lo = double(best - 1) / kSteps, hi = double(best + 1) / kSteps;
    double a = hi - r * (hi - lo), b = lo + r * (hi - lo), ga = at(a), gb = at(b);
    for (int k = 0; k < 100 && hi - lo > 1e-15; ++k) {
      if (ga < gb) {
        hi = b, b = a, gb = ga, a = hi - r * (hi - lo), ga = at(a);
      } else {
        lo = a, a = b, ga = gb, b = lo + r * (hi - lo), gb = at(b);
      }
    }
    const double t = 0.5 * (lo + hi);
    keep(t, at(t));
  }
  if (!(worst >= kMinGain)) {
    std::string params;
    for (const auto& [name, v] : values) params += (params.empty() ? "" : ", ") + name + " " + formatValue(v);
    const double rho = std::hypot(nx + worstT * (fx - nx) - cx, ny + worstT * (fy - ny) - cy) / half;
    return problem(field, "the gain (" + params + ") falls to " + formatValue(worst) + " at rho = " +
                              formatValue(rho) + " inside the " + std::to_string(width) + "x" +
                              std::to_string(height) + " frame; it must stay >= " + formatValue(kMinGain) +
                              " over the whole frame");
  }
  return std::nullopt;
}

Check noiseModel(double readDn, double shotDn2PerDn, double fullScaleDn) {
  if (auto p = finite("read_dn", readDn)) return p;
  if (auto p = finite("shot_dn2_per_dn", shotDn2PerDn)) return p;
  if (readDn < 0) return problem("read_dn", formatValue(readDn) + " is negative (a noise's standard deviation)");
  const double atFull = readDn * readDn + shotDn2PerDn * fullScaleDn;
  if (atFull < 0)
    return problem("shot_dn2_per_dn", formatValue(shotDn2PerDn) + " makes the variance read_dn^2 + shot * signal (" +
                                          formatValue(atFull) + " DN^2 at full scale, " + formatValue(fullScaleDn) +
                                          " DN) negative: no noise has a negative variance");
  return std::nullopt;
}

Check markerSize(double sizeM) {
  if (!(sizeM >= kMinMarkerM && sizeM <= kMaxMarkerM))
    return problem("size_m", formatValue(sizeM) + " is out of range " + range(kMinMarkerM, kMaxMarkerM) +
                                 " (metres: 1 mm to 10 m, what `blurmatch marker` prints)");
  return std::nullopt;
}

TimestampFindings timestampSeries(const std::vector<std::pair<int64_t, int64_t>>& series) {
  TimestampFindings f;
  f.count = static_cast<int64_t>(series.size());
  for (size_t i = 1; i < series.size(); ++i) {
    const int64_t prev = series[i - 1].second, t = series[i].second;
    if (t < prev) {
      if (f.backwards++ == 0) f.firstBackwardsIndex = series[i].first;
    } else if (t == prev) {
      if (f.repeats++ == 0) f.firstRepeatIndex = series[i].first;
    }
  }
  f.allEqual = series.size() >= 2 && f.repeats == f.count - 1;
  if (!series.empty())
    f.spanS = (static_cast<long double>(series.back().second) - static_cast<long double>(series.front().second)) *
              1e-9L;
  f.spanAbsurd = std::abs(f.spanS) > kMaxSpanS;
  return f;
}

std::string TimestampFindings::describe() const {
  std::string out;
  auto add = [&](const std::string& s) { out += (out.empty() ? "" : "; ") + s; };
  if (allEqual) {
    add("timestamp_ns is the same in all " + std::to_string(count) + " frames: the time between frames is unknown");
  } else {
    if (backwards > 0)
      add("timestamp_ns runs backwards " + std::to_string(backwards) + (backwards == 1 ? " time" : " times") +
          " (first at frame " + std::to_string(*firstBackwardsIndex) + ")");
    if (repeats > 0)
      add("timestamp_ns repeats " + std::to_string(repeats) + (repeats == 1 ? " time" : " times") +
          " (first at frame " + std::to_string(*firstRepeatIndex) + ")");
  }
  if (spanAbsurd)
    add("the timestamps span " + formatValue(spanS) + " s, more than ten years: not one camera's clock");
  return out;
}

std::string escapeForTerminal(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  auto hex = [&](unsigned v, const char* prefix, int digits) {
    char buf[16];
    std::snprintf(buf, sizeof(buf), "%s%0*x", prefix, digits, v);
    out += buf;
  };
  const auto* s = reinterpret_cast<const unsigned char*>(text.data());
  const size_t n = text.size();
  for (size_t i = 0; i < n;) {
    const unsigned c = s[i];
    if (c < 0x80) {
      if (c == '\n') out += "\\n";
      else if (c == '\r') out += "\\r";
      else if ((c < 0x20 && c != '\t') || c == 0x7f) hex(c, "\\x", 2);
      else out += static_cast<char>(c);
      ++i;
      continue;
    }
    // A UTF-8 sequence: its length, and whether it is well formed.
    const size_t len = c >= 0xf0 && c <= 0xf4 ? 4 : c >= 0xe0 && c <= 0xef ? 3 : c >= 0xc2 && c <= 0xdf ? 2 : 0;
    bool ok = len > 0 && i + len <= n;
    for (size_t k = 1; ok && k < len; ++k) ok = (s[i + k] & 0xc0) == 0x80;
    if (ok && len == 3 && ((c == 0xe0 && s[i + 1] < 0xa0) || (c == 0xed && s[i + 1] >= 0xa0))) ok = false;
    if (ok && len == 4 && ((c == 0xf0 && s[i + 1] < 0x90) || (c == 0xf4 && s[i + 1] >= 0x90))) ok = false;
    if (!ok) {
      hex(c, "\\x", 2);  // a lone byte (0x9b is CSI to an 8-bit terminal)
      ++i;
      continue;
    }
    if (len == 2 && c == 0xc2 && s[i + 1] <= 0x9f) {  // C1 controls, U+0080..U+009F
      hex(s[i + 1], "\\u", 4);
    } else {
      out.append(text.substr(i, len));
    }
    i += len;
  }
  return out;
}

}  // namespace blurmatch::validators

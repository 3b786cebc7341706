#include "config/config_text.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>

namespace blurmatch::config_detail {

std::string formatNumber(double value) {
  std::array<char, 400> buf{};
  // Plain digits for everyday magnitudes (10000000, not 1e+07); the exponent form otherwise.
  const double mag = std::abs(value);
  const bool plain = value == 0 || (mag >= 1e-4 && mag < 1e15);
  auto [end, ec] = plain ? std::to_chars(buf.data(), buf.data() + buf.size(), value, std::chars_format::fixed)
                         : std::to_chars(buf.data(), buf.data() + buf.size(), value);
  if (ec != std::errc()) return std::to_string(value);
  return std::string(buf.data(), end);
}

std::string formatRounded(double value) {
  if (!std::isfinite(value)) return formatNumber(value);
  return formatNumber(std::round(value));
}

namespace {
// Optimal string alignment distance (Damerau-Levenshtein without repeated edits), case folded.
size_t editDistance(std::string_view a, std::string_view b) {
  auto lower = [](char c) { return static_cast<char>(std::tolower(static_cast<unsigned char>(c))); };
  const size_t n = a.size(), m = b.size();
  std::vector<std::vector<size_t>> d(n + 1, std::vector<size_t>(m + 1));
  for (size_t i = 0; i <= n; ++i) d[i][0] = i;
  for (size_t j = 0; j <= m; ++j) d[0][j] = j;
  for (size_t i = 1; i <= n; ++i) {
    for (size_t j = 1; j <= m; ++j) {
      size_t cost = lower(a[i - 1]) == lower(b[j - 1]) ? 0 : 1;
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + cost});
      if (i > 1 && j > 1 && lower(a[i - 1]) == lower(b[j - 2]) && lower(a[i - 2]) == lower(b[j - 1]))
        d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
    }
  }
  return d[n][m];
}
}  // namespace

std::optional<std::string> closestMatch(std::string_view word, const std::vector<std::string>& candidates) {
  std::optional<std::string> best;
  size_t bestDistance = 0;
  for (const auto& c : candidates) {
    size_t dist = editDistance(word, c);
    if (!best || dist < bestDistance) {
      best = c;
      bestDistance = dist;
    }
  }
  // A likely typo: at most 2 edits, and fewer than a third of the longer word's letters.
  if (!best) return std::nullopt;
  size_t longer = std::max(word.size(), best->size());
  if (bestDistance == 0) return *best == word ? std::nullopt : best;  // differs in case only
  if (bestDistance > 2 || bestDistance * 3 > longer) return std::nullopt;
  return best;
}

std::string joinNames(const std::vector<std::string>& names) {
  std::string out;
  for (size_t i = 0; i < names.size(); ++i) {
    if (i) out += ", ";
    out += names[i];
  }
  return out;
}

std::string quoteYaml(std::string_view text) {
  std::string out = "\"";
  for (char c : text) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\t': out += "\\t"; break;
      case '\r': out += "\\r"; break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof(buf), "\\x%02x", static_cast<unsigned>(static_cast<unsigned char>(c)));
          out += buf;
        } else {
          out += c;
        }
    }
  }
  out += "\"";
  return out;
}

}  // namespace blurmatch::config_detail

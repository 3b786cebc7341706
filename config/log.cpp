#include "config/log.h"

#include <array>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <mutex>
#include <string>

namespace blurmatch {
namespace {

constexpr std::array<std::string_view, static_cast<size_t>(LogCategory::kCount)> kCategoryNames = {
    "App", "Config", "Session", "Marker", "Acquisition", "Trigger",
    "Estimation", "Fit", "Diagnose", "Render", "Sim"};

constexpr std::array<std::string_view, 6> kLevelNames = {"trace", "debug", "info", "warn", "error", "off"};
constexpr std::array<char, 6> kLevelLetters = {'T', 'D', 'I', 'W', 'E', '-'};

std::array<std::atomic<int>, static_cast<size_t>(LogCategory::kCount)> g_levels;
std::mutex g_write;
const auto g_start = std::chrono::steady_clock::now();

bool parseLevel(std::string_view s, LogLevel* out) {
  for (size_t i = 0; i < kLevelNames.size(); ++i) {
    if (s == kLevelNames[i]) {
      *out = static_cast<LogLevel>(i);
      return true;
    }
  }
  if (s == "warning") {
    *out = LogLevel::kWarn;
    return true;
  }
  return false;
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

void setAll(LogLevel level) {
  for (auto& l : g_levels) l.store(static_cast<int>(level), std::memory_order_relaxed);
}

void applySpec(std::string_view spec);

// Levels start at warn, then BLURMATCH_LOG applies; runs once, on first use.
void ensureInitialised() {
  static const bool initialised = [] {
    setAll(LogLevel::kWarn);
    if (const char* env = std::getenv("BLURMATCH_LOG")) applySpec(env);
    return true;
  }();
  (void)initialised;
}

}  // namespace

std::string_view logCategoryName(LogCategory c) {
  auto i = static_cast<size_t>(c);
  return i < kCategoryNames.size() ? kCategoryNames[i] : "?";
}

void configureLogging(std::string_view spec) {
  ensureInitialised();
  applySpec(spec);
}

namespace {
void applySpec(std::string_view spec) {
  std::string problems;
  while (!spec.empty()) {
    size_t comma = spec.find(',');
    std::string_view item = trim(spec.substr(0, comma));
    spec = comma == std::string_view::npos ? std::string_view() : spec.substr(comma + 1);
    if (item.empty()) continue;
    std::string_view category = "*";
    std::string_view levelName = item;
    if (size_t colon = item.find(':'); colon != std::string_view::npos) {
      category = trim(item.substr(0, colon));
      levelName = trim(item.substr(colon + 1));
    }
    LogLevel level;
    if (!parseLevel(levelName, &level)) {
      problems += " unknown level '" + std::string(levelName) + "';";
      continue;
    }
    if (category == "*") {
      setAll(level);
      continue;
    }
    bool found = false;
    for (size_t i = 0; i < kCategoryNames.size(); ++i) {
      if (kCategoryNames[i] == category) {
        g_levels[i].store(static_cast<int>(level), std::memory_order_relaxed);
        found = true;
      }
    }
    if (!found) problems += " unknown category '" + std::string(category) + "';";
  }
  if (!problems.empty()) {
    logWrite(LogCategory::kConfig, LogLevel::kWarn,
             "BLURMATCH_LOG:" + problems + " categories: App Config Session Marker Acquisition "
             "Trigger Estimation Fit Diagnose Render Sim; levels: trace debug info warn error off");
  }
}
}  // namespace

bool logEnabled(LogCategory category, LogLevel level) {
  ensureInitialised();
  auto i = static_cast<size_t>(category);
  return i < g_levels.size() && static_cast<int>(level) >= g_levels[i].load(std::memory_order_relaxed) &&
         level != LogLevel::kOff;
}

void logWrite(LogCategory category, LogLevel level, std::string_view message) {
  double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - g_start).count();
  std::lock_guard<std::mutex> lock(g_write);
  std::fprintf(stderr, "[%8.3f] %c %.*s: %.*s\n", t, kLevelLetters[static_cast<size_t>(level)],
               static_cast<int>(logCategoryName(category).size()), logCategoryName(category).data(),
               static_cast<int>(message.size()), message.data());
}

}  // namespace blurmatch

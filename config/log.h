// Logging by category, with levels set from the environment.
//
//   BLURMATCH_LOG=info                 every category at info and above
//   BLURMATCH_LOG="warn,Sim:debug"     warnings, but debug for the simulator
//   BLURMATCH_LOG="*:error,Fit:trace"  the same syntax, '*' naming every category
//
// Levels: trace, debug, info, warn, error, off. The default is warn, so that a
// command's own output is not buried; state changes log at info, per-frame
// messages at debug. Messages go to stderr, one line each:
//   [  0.123] W Session: frames.jsonl line 4: status "???" is not known
#pragma once

#include <sstream>
#include <string>
#include <string_view>

namespace blurmatch {

enum class LogLevel { kTrace = 0, kDebug, kInfo, kWarn, kError, kOff };

enum class LogCategory {
  kApp = 0,
  kConfig,
  kSession,
  kMarker,
  kAcquisition,
  kTrigger,
  kEstimation,
  kFit,
  kDiagnose,
  kRender,
  kSim,
  kCount,
};

std::string_view logCategoryName(LogCategory c);

// Re-reads the configuration from a spec string (the BLURMATCH_LOG syntax).
// Unknown categories or levels are reported once at warn and ignored.
void configureLogging(std::string_view spec);

// True when a message of `level` in `category` would be written.
bool logEnabled(LogCategory category, LogLevel level);

void logWrite(LogCategory category, LogLevel level, std::string_view message);

namespace detail {
class LogLine {
 public:
  LogLine(LogCategory c, LogLevel l) : category_(c), level_(l) {}
  ~LogLine() { logWrite(category_, level_, stream_.str()); }
  template <typename T>
  LogLine& operator<<(const T& v) {
    stream_ << v;
    return *this;
  }

 private:
  LogCategory category_;
  LogLevel level_;
  std::ostringstream stream_;
};
}  // namespace detail

}  // namespace blurmatch

// BM_LOG(Sim, Debug) << "frame " << i << " rendered in " << ms << " ms";
#define BM_LOG(category, level)                                                              \
  if (!::blurmatch::logEnabled(::blurmatch::LogCategory::k##category, ::blurmatch::LogLevel::k##level)) \
    ;                                                                                        \
  else                                                                                       \
    ::blurmatch::detail::LogLine(::blurmatch::LogCategory::k##category, ::blurmatch::LogLevel::k##level)

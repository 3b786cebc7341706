#include "estimation/third_party_logging.h"

#include <mutex>
#include <string>

#include <glog/logging.h>

#include "config/log.h"

namespace blurmatch::estimation {
namespace {

class ToProjectLog : public google::LogSink {
 public:
  void send(google::LogSeverity severity, const char* /*fullFilename*/, const char* baseFilename, int line,
            const google::LogMessageTime& /*time*/, const char* message, size_t length) override {
    const LogLevel level = severity >= google::GLOG_FATAL   ? LogLevel::kError
                           : severity >= google::GLOG_ERROR ? LogLevel::kInfo
                                                            : LogLevel::kDebug;
    if (!logEnabled(LogCategory::kFit, level)) return;
    logWrite(LogCategory::kFit, level,
             "Ceres (" + std::string(baseFilename ? baseFilename : "?") + ":" + std::to_string(line) +
                 "): " + std::string(message, length));
  }
};

}  // namespace

void routeThirdPartyLogging() {
  static std::once_flag once;
  std::call_once(once, [] {
    static ToProjectLog sink;
    FLAGS_logtostderr = false;
    FLAGS_alsologtostderr = false;
    FLAGS_stderrthreshold = google::GLOG_FATAL + 1;  // nothing of glog's own on stderr
    FLAGS_logbuflevel = -1;
    if (!google::IsGoogleLoggingInitialized()) google::InitGoogleLogging("blurmatch");
    for (int s = google::GLOG_INFO; s < google::NUM_SEVERITIES; ++s) google::SetLogDestination(s, "");  // no files
    google::AddLogSink(&sink);
  });
}

}  // namespace blurmatch::estimation

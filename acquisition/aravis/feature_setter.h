// Negotiating GenICam feature writes through Aravis: clamp and round to what
// the camera accepts, write, read back, and say what changed. Private to
// acquisition/aravis/.
#pragma once

#include <arv.h>

#include <optional>
#include <string>
#include <vector>

#include "config/status.h"

namespace blurmatch::acquisition::aravis {

// Aravis returns NULL for strings a device does not have.
inline std::string orEmpty(const char* s) { return s ? s : ""; }

class FeatureSetter {
 public:
  explicit FeatureSetter(ArvDevice* device) : device_(device) {}

  // True if the camera has the feature and it is available now.
  bool has(const char* feature);
  // Writes an integer, clamped to the bounds and rounded to the increment;
  // returns the value read back. DeviceError if the write fails.
  Expected<long long> setInteger(const char* feature, long long value);
  Expected<double> setFloat(const char* feature, double value, const char* unit);
  // InvalidArgument listing the entries the camera offers if `value` is not one.
  Status setEnum(const char* feature, const std::string& value);
  Status setBool(const char* feature, bool value);

  std::optional<long long> getInteger(const char* feature);
  std::optional<double> getFloat(const char* feature);
  std::optional<std::string> getEnum(const char* feature);
  std::optional<bool> getBool(const char* feature);

  std::vector<std::string>& adjustments() { return adjustments_; }

 private:
  ArvDevice* device_;
  std::vector<std::string> adjustments_;
};

// Converts a GError to DeviceError "<context>: <message>" and frees it.
Status fromGError(GError* error, const std::string& context);

}  // namespace blurmatch::acquisition::aravis

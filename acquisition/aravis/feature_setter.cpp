#include "acquisition/aravis/feature_setter.h"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace blurmatch::acquisition::aravis {

Status fromGError(GError* error, const std::string& context) {
  std::string message = error && error->message ? error->message : "unknown error";
  if (error) g_error_free(error);
  return deviceError(context + ": " + message);
}

bool FeatureSetter::has(const char* feature) {
  GError* error = nullptr;
  gboolean available = arv_device_is_feature_available(device_, feature, &error);
  if (error) {
    g_error_free(error);
    return false;
  }
  return available;
}

Expected<long long> FeatureSetter::setInteger(const char* feature, long long value) {
  GError* error = nullptr;
  gint64 lo = 0, hi = 0;
  arv_device_get_integer_feature_bounds(device_, feature, &lo, &hi, &error);
  if (error) {
    g_error_free(error);
    error = nullptr;
    lo = value;
    hi = value;
  }
  gint64 inc = arv_device_get_integer_feature_increment(device_, feature, &error);
  if (error) {
    g_error_free(error);
    error = nullptr;
    inc = 1;
  }
  long long want = std::clamp<long long>(value, lo, hi);
  if (inc > 1) want = lo + ((want - lo) / inc) * inc;
  arv_device_set_integer_feature_value(device_, feature, want, &error);
  if (error) return fromGError(error, std::string("cannot set ") + feature + " to " + std::to_string(want));
  long long got = arv_device_get_integer_feature_value(device_, feature, &error);
  if (error) return fromGError(error, std::string("cannot read back ") + feature);
  if (got != value) {
    std::ostringstream s;
    s << feature << ": " << value << " is not possible (range [" << lo << ", " << hi << "], step " << inc
      << "), using " << got;
    adjustments_.push_back(s.str());
  }
  return got;
}

Expected<double> FeatureSetter::setFloat(const char* feature, double value, const char* unit) {
  GError* error = nullptr;
  double lo = value, hi = value;
  arv_device_get_float_feature_bounds(device_, feature, &lo, &hi, &error);
  if (error) {
    g_error_free(error);
    error = nullptr;
    lo = hi = value;
  }
  double want = std::clamp(value, lo, hi);
  arv_device_set_float_feature_value(device_, feature, want, &error);
  if (error) return fromGError(error, std::string("cannot set ") + feature);
  double got = arv_device_get_float_feature_value(device_, feature, &error);
  if (error) return fromGError(error, std::string("cannot read back ") + feature);
  if (std::abs(got - value) > 1e-6 * std::max(1.0, std::abs(value))) {
    std::ostringstream s;
    s << feature << ": " << value << " " << unit;
    if (value < lo) s << " is below the camera's minimum " << lo << " " << unit;
    else if (value > hi) s << " is above the camera's maximum " << hi << " " << unit;
    else s << " was rounded by the camera";
    s << ", using " << got << " " << unit;
    adjustments_.push_back(s.str());
  }
  return got;
}

Status FeatureSetter::setEnum(const char* feature, const std::string& value) {
  GError* error = nullptr;
  guint n = 0;
  const char** entries = arv_device_dup_available_enumeration_feature_values_as_strings(device_, feature, &n, &error);
  if (error) return fromGError(error, std::string("cannot list ") + feature);
  bool found = false;
  std::string offered;
  for (guint i = 0; i < n; ++i) {
    if (value == entries[i]) found = true;
    offered += (i ? ", " : "") + std::string(entries[i]);
  }
  g_free(entries);
  if (!found) return invalidArgument(std::string(feature) + ": \"" + value + "\" is not offered by the camera (" + offered + ")");
  arv_device_set_string_feature_value(device_, feature, value.c_str(), &error);
  if (error) return fromGError(error, std::string("cannot set ") + feature + " to " + value);
  return Status::ok();
}

Status FeatureSetter::setBool(const char* feature, bool value) {
  GError* error = nullptr;
  arv_device_set_boolean_feature_value(device_, feature, value, &error);
  if (error) return fromGError(error, std::string("cannot set ") + feature);
  return Status::ok();
}

std::optional<long long> FeatureSetter::getInteger(const char* feature) {
  if (!has(feature)) return std::nullopt;
  GError* error = nullptr;
  long long v = arv_device_get_integer_feature_value(device_, feature, &error);
  if (error) {
    g_error_free(error);
    return std::nullopt;
  }
  return v;
}

std::optional<double> FeatureSetter::getFloat(const char* feature) {
  if (!has(feature)) return std::nullopt;
  GError* error = nullptr;
  double v = arv_device_get_float_feature_value(device_, feature, &error);
  if (error) {
    g_error_free(error);
    return std::nullopt;
  }
  return v;
}

std::optional<std::string> FeatureSetter::getEnum(const char* feature) {
  if (!has(feature)) return std::nullopt;
  GError* error = nullptr;
  const char* v = arv_device_get_string_feature_value(device_, feature, &error);
  if (error) {
    g_error_free(error);
    return std::nullopt;
  }
  return v ? std::string(v) : std::string();
}

std::optional<bool> FeatureSetter::getBool(const char* feature) {
  if (!has(feature)) return std::nullopt;
  GError* error = nullptr;
  const gboolean v = arv_device_get_boolean_feature_value(device_, feature, &error);
  if (error) {
    g_error_free(error);
    return std::nullopt;
  }
  return v != FALSE;
}

}  // namespace blurmatch::acquisition::aravis

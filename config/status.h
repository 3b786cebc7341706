// Errors as values across module boundaries: Status and Expected<T>.
//
// No exception escapes a module's public API. Vendor errors (GError, errno,
// cv::Exception, YAML::Exception, nlohmann::json::exception) are converted to a
// Status once, at the boundary where they arise, with a message that names the
// file, line or field at fault.
#pragma once

#include <cassert>
#include <string>
#include <string_view>
#include <utility>
#include <variant>

namespace blurmatch {

enum class StatusCode {
  kOk = 0,
  kInvalidArgument,  // bad usage or bad input (a file, a key, a value): exit code 2
  kNotFound,         // a file, camera or device that is not there: exit code 2
  kUnsupported,      // a version or format this build does not read: exit code 2
  kIoError,          // reading or writing failed: exit code 1
  kUnavailable,      // an optional component is absent at run time (no display, no GPIO)
  kDeviceError,      // a camera or trigger failed while working
  kCancelled,        // stopped by the user (Ctrl-C)
  kInternal,         // a bug: a broken invariant
};

std::string_view statusCodeName(StatusCode code);

class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(StatusCode code, std::string message) : code_(code), message_(std::move(message)) {}

  static Status ok() { return {}; }

  bool isOk() const { return code_ == StatusCode::kOk; }
  explicit operator bool() const { return isOk(); }
  StatusCode code() const { return code_; }
  const std::string& message() const { return message_; }

  // Returns a copy whose message is "<context>: <message>".
  Status withContext(std::string_view context) const;

  // "invalid argument: session.json: missing key camera.width"
  std::string toString() const;

  // The process exit code the command line uses for this status:
  // 0 ok, 2 bad usage or bad input, 1 the work failed.
  int exitCode() const;

 private:
  StatusCode code_ = StatusCode::kOk;
  std::string message_;
};

inline Status invalidArgument(std::string msg) { return {StatusCode::kInvalidArgument, std::move(msg)}; }
inline Status notFound(std::string msg) { return {StatusCode::kNotFound, std::move(msg)}; }
inline Status unsupported(std::string msg) { return {StatusCode::kUnsupported, std::move(msg)}; }
inline Status ioError(std::string msg) { return {StatusCode::kIoError, std::move(msg)}; }
inline Status unavailable(std::string msg) { return {StatusCode::kUnavailable, std::move(msg)}; }
inline Status deviceError(std::string msg) { return {StatusCode::kDeviceError, std::move(msg)}; }
inline Status internalError(std::string msg) { return {StatusCode::kInternal, std::move(msg)}; }

// The exception in flight (call it only inside `catch (...)`) as a Status whose
// message starts with `context`: std::bad_alloc is "out of memory", a vendor
// exception (OpenCV, nlohmann, yaml-cpp: all std::exception) its what(). The
// last line of defence where work that is not ours runs: per frame, so that one
// frame's failure is that frame's status and the session goes on.
Status statusFromCurrentException(std::string_view context);

// f() (returning Status or Expected<T>), with any exception it throws turned into
// statusFromCurrentException(context).
template <typename F>
auto statusFromExceptions(std::string_view context, F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (...) {
    return statusFromCurrentException(context);
  }
}

// A value or the Status that says why there is none (std::expected is C++23).
template <typename T>
class [[nodiscard]] Expected {
 public:
  Expected(T value) : v_(std::move(value)) {}  // NOLINT(google-explicit-constructor)
  Expected(Status status) : v_(std::move(status)) {  // NOLINT(google-explicit-constructor)
    assert(!std::get<Status>(v_).isOk() && "Expected<T> built from an ok Status");
  }

  bool hasValue() const { return v_.index() == 0; }
  explicit operator bool() const { return hasValue(); }

  T& value() & { return std::get<T>(v_); }
  const T& value() const& { return std::get<T>(v_); }
  T&& value() && { return std::get<T>(std::move(v_)); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  T* operator->() { return &std::get<T>(v_); }
  const T* operator->() const { return &std::get<T>(v_); }

  // The error; Status::ok() when there is a value.
  Status status() const { return hasValue() ? Status::ok() : std::get<Status>(v_); }

 private:
  std::variant<T, Status> v_;
};

}  // namespace blurmatch

// Returns from the enclosing function if `expr` (a Status) is not ok.
#define BM_RETURN_IF_ERROR(expr)                    \
  do {                                              \
    ::blurmatch::Status bm_status_ = (expr);        \
    if (!bm_status_.isOk()) return bm_status_;      \
  } while (0)

#define BM_CONCAT_INNER(a, b) a##b
#define BM_CONCAT(a, b) BM_CONCAT_INNER(a, b)
// BM_ASSIGN_OR_RETURN(auto x, makeX()); returns the Status if makeX() failed.
#define BM_ASSIGN_OR_RETURN(lhs, expr) BM_ASSIGN_OR_RETURN_IMPL(BM_CONCAT(bm_expected_, __LINE__), lhs, expr)
#define BM_ASSIGN_OR_RETURN_IMPL(tmp, lhs, expr) \
  auto tmp = (expr);                             \
  if (!tmp.hasValue()) return tmp.status();      \
  lhs = std::move(tmp).value()

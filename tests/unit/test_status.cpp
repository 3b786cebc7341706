#include "config/status.h"

#include <gtest/gtest.h>

#include <new>
#include <stdexcept>

#include "config/log.h"

namespace blurmatch {
namespace {

Expected<int> half(int x) {
  if (x % 2) return invalidArgument("odd: " + std::to_string(x));
  return x / 2;
}

Expected<int> quarter(int x) {
  BM_ASSIGN_OR_RETURN(int h, half(x));
  return half(h);
}

TEST(Status, ExitCodesFollowTheCommandLineContract) {
  EXPECT_EQ(Status::ok().exitCode(), 0);
  EXPECT_EQ(invalidArgument("x").exitCode(), 2);
  EXPECT_EQ(notFound("x").exitCode(), 2);
  EXPECT_EQ(unsupported("x").exitCode(), 2);
  EXPECT_EQ(ioError("x").exitCode(), 1);
  EXPECT_EQ(deviceError("x").exitCode(), 1);
}

TEST(Status, ContextIsPrefixed) {
  Status s = invalidArgument("missing key camera.width").withContext("session.json");
  EXPECT_EQ(s.message(), "session.json: missing key camera.width");
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(Status::ok().withContext("x").isOk());
}

TEST(Expected, PropagatesTheFirstError) {
  EXPECT_EQ(*quarter(8), 2);
  Expected<int> e = quarter(6);
  ASSERT_FALSE(e.hasValue());
  EXPECT_EQ(e.status().message(), "odd: 3");
}

TEST(Logging, LevelsPerCategoryFromASpec) {
  configureLogging("error,Sim:debug");
  EXPECT_TRUE(logEnabled(LogCategory::kSim, LogLevel::kDebug));
  EXPECT_FALSE(logEnabled(LogCategory::kSim, LogLevel::kTrace));
  EXPECT_FALSE(logEnabled(LogCategory::kSession, LogLevel::kWarn));
  EXPECT_TRUE(logEnabled(LogCategory::kSession, LogLevel::kError));
  configureLogging("*:off");
  EXPECT_FALSE(logEnabled(LogCategory::kApp, LogLevel::kError));
  configureLogging("warn");
  EXPECT_TRUE(logEnabled(LogCategory::kApp, LogLevel::kWarn));
}

TEST(Status, ExceptionsBecomeAStatusNamingTheirContext) {
  Status oom = statusFromExceptions("frame 7", []() -> Status { throw std::bad_alloc(); });
  EXPECT_EQ(oom.code(), StatusCode::kInternal);
  EXPECT_EQ(oom.message(), "frame 7: out of memory");
  Expected<int> vendor = statusFromExceptions("reading x.png", []() -> Expected<int> { throw std::out_of_range("1e400"); });
  ASSERT_FALSE(vendor);
  EXPECT_EQ(vendor.status().message(), "reading x.png: internal error: 1e400");
  Expected<int> fine = statusFromExceptions("unused", []() -> Expected<int> { return 3; });
  ASSERT_TRUE(fine);
  EXPECT_EQ(*fine, 3);
  Status odd = statusFromExceptions("", []() -> Status { throw 42; });
  EXPECT_EQ(odd.message(), "internal error: an exception of unknown type");
}

}  // namespace
}  // namespace blurmatch

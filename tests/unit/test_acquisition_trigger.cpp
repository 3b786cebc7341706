// Trigger backends and the trigger-to-frame matcher, without hardware.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <thread>

#include <gtest/gtest.h>

#include "acquisition/discovery.h"
#include "acquisition/trigger.h"
#include "acquisition/trigger_matcher.h"
#include "wire/trigger_wire.h"

namespace blurmatch::acquisition {
namespace {

constexpr int64_t kMs = 1000000;

TriggerMatcher::Options opts(int64_t periodNs, int64_t missingAfterNs = 1000 * kMs) {
  TriggerMatcher::Options o;
  o.periodNs = periodNs;
  o.missingAfterNs = missingAfterNs;
  return o;
}

// 40 Hz triggers from t = 1 s on (host CLOCK_REALTIME-like values).
std::vector<TriggerEdge> edges40Hz(int n, int64_t t0 = 1000 * kMs) {
  std::vector<TriggerEdge> e;
  for (int i = 0; i < n; ++i) e.push_back({i, t0 + i * 25 * kMs});
  return e;
}

TEST(TriggerMatcher, MatchesByStartOfExposureEvenWhenFramesArriveAfterLaterTriggers) {
  TriggerMatcher m(opts(25 * kMs));
  m.add(edges40Hz(6));
  // A loaded host: every frame arrives 60 ms (more than two periods) late.
  // The camera's clock is the host's; exposure starts 20 us after the edge.
  for (int i = 0; i < 4; ++i) {
    int64_t exposure = 1000 * kMs + i * 25 * kMs + 20000;
    auto a = m.match(exposure, exposure + 60 * kMs);
    ASSERT_TRUE(a.trigger) << i;
    EXPECT_EQ(a.trigger->index, i);
    EXPECT_TRUE(a.missing.empty()) << i;
    EXPECT_TRUE(a.byCameraClock);
    ASSERT_TRUE(a.exposureStartNs);
    EXPECT_EQ(*a.exposureStartNs, exposure);
  }
  EXPECT_EQ(m.clockModel(), TriggerMatcher::ClockModel::kHost);
  // Trigger 4 got no frame; 5's frame declares it missing.
  int64_t exposure5 = 1000 * kMs + 5 * 25 * kMs + 20000;
  auto b = m.match(exposure5, exposure5 + 300 * kMs);
  ASSERT_TRUE(b.trigger);
  EXPECT_EQ(b.trigger->index, 5);
  ASSERT_EQ(b.missing.size(), 1u);
  EXPECT_EQ(b.missing[0].index, 4);
  EXPECT_EQ(m.pending(), 0u);
}

TEST(TriggerMatcher, DeclaresNothingMissingBeforeALaterFrameOrTheTimeout) {
  TriggerMatcher m(opts(25 * kMs, 500 * kMs));
  m.add(edges40Hz(3));
  EXPECT_TRUE(m.expire(1000 * kMs + 400 * kMs).empty()) << "frames may still be on their way";
  auto gone = m.expire(1000 * kMs + 530 * kMs);
  ASSERT_EQ(gone.size(), 2u);
  EXPECT_EQ(gone[0].index, 0);
  EXPECT_EQ(gone[1].index, 1);
  auto rest = m.takeAll();
  ASSERT_EQ(rest.size(), 1u);
  EXPECT_EQ(rest[0].index, 2);
}

TEST(TriggerMatcher, AFrameNoTriggerExplainsIsUnmatchedAndDeclaresNothing) {
  TriggerMatcher m(opts(25 * kMs));
  m.add(edges40Hz(3));
  // Exposed 20 ms after the last trigger: more than half a period from any.
  auto a = m.match(1000 * kMs + 50 * kMs + 20 * kMs, 1000 * kMs + 200 * kMs);
  EXPECT_FALSE(a.trigger);
  EXPECT_TRUE(a.missing.empty());
  EXPECT_EQ(m.pending(), 3u);
  // Before the first trigger.
  auto b = m.match(990 * kMs, 995 * kMs);
  EXPECT_FALSE(b.trigger);
  EXPECT_EQ(m.pending(), 3u);
}

TEST(TriggerMatcher, CameraClockWithAnOffsetAndDriftIsFollowed) {
  // The camera counts from its power-on, 100 ppm fast; frames arrive 3 to 70 ms
  // after the exposure (a loaded host), trigger 0 .. 1999 (50 s), every 7th lost.
  TriggerMatcher m(opts(25 * kMs));
  const int n = 2000;
  m.add(edges40Hz(n));
  auto cameraTs = [](int64_t hostNs) { return static_cast<int64_t>((hostNs - 1000 * kMs) * 1.0001) + 5000 * kMs; };
  int64_t expectedNext = 0;
  for (int i = 0; i < n; ++i) {
    if (i % 7 == 3) continue;
    const int64_t exposure = 1000 * kMs + i * 25 * kMs + 15000;
    const int64_t arrival = exposure + (3 + (i * 37) % 68) * kMs;
    auto a = m.match(cameraTs(exposure), arrival);
    ASSERT_TRUE(a.trigger) << i;
    ASSERT_EQ(a.trigger->index, i);
    ASSERT_EQ(static_cast<int64_t>(a.missing.size()), i - expectedNext) << i;
    expectedNext = i + 1;
  }
  EXPECT_EQ(m.clockModel(), TriggerMatcher::ClockModel::kOffset);
}

TEST(TriggerMatcher, WithoutACameraTimestampFallsBackToArrival) {
  TriggerMatcher m(opts(33 * kMs, 200 * kMs));
  m.add({{0, 100 * kMs}, {1, 133 * kMs}, {2, 166 * kMs}});
  auto a = m.match(0, 103 * kMs);
  ASSERT_TRUE(a.trigger);
  EXPECT_EQ(a.trigger->index, 0);
  EXPECT_FALSE(a.byCameraClock);
  auto b = m.match(0, 170 * kMs);
  ASSERT_TRUE(b.trigger);
  EXPECT_EQ(b.trigger->index, 2);
  ASSERT_EQ(b.missing.size(), 1u);
  EXPECT_EQ(b.missing[0].index, 1);
  auto c = m.match(0, 90 * kMs);
  EXPECT_FALSE(c.trigger);
}

TEST(TriggerWire, EncodesAndDecodes) {
  unsigned char d[wire::kTriggerWireDatagramSize];
  wire::encodeWireEdge({false, 1, 123456789012LL, 1700000000123456789LL}, d);
  auto e = wire::decodeWireEdge(d, sizeof d);
  ASSERT_TRUE(e);
  EXPECT_FALSE(e->rising);
  EXPECT_EQ(e->line, 1);
  EXPECT_EQ(e->index, 123456789012LL);
  EXPECT_EQ(e->timestampNs, 1700000000123456789LL);
  d[0] = 'X';
  EXPECT_FALSE(wire::decodeWireEdge(d, sizeof d));
  EXPECT_FALSE(wire::decodeWireEdge(d, 10));
}

TEST(GpiodTrigger, WithoutAChipTheErrorNamesIt) {
  auto chips = listGpioChips();
  ASSERT_TRUE(chips.hasValue());
  if (!chips->empty()) GTEST_SKIP() << "this machine has GPIO chips; the no-chip path is not reachable";
  TriggerOptions o;
  o.backend = "gpiod";
  o.chip = "/dev/gpiochip0";
  o.line = 17;
  auto t = createTrigger(o);
  ASSERT_FALSE(t.hasValue());
  EXPECT_EQ(t.status().code(), StatusCode::kNotFound);
  EXPECT_EQ(t.status().message().rfind("no GPIO chip /dev/gpiochip0: ", 0), 0u) << t.status().message();
}

TEST(Trigger, UnknownBackendIsInvalid) {
  TriggerOptions o;
  o.backend = "parallel-port";
  auto t = createTrigger(o);
  ASSERT_FALSE(t.hasValue());
  EXPECT_EQ(t.status().code(), StatusCode::kInvalidArgument);
}

TEST(SimTrigger, RejectsAWidthNotShorterThanThePeriod) {
  TriggerOptions o;
  o.backend = "sim";
  o.simAddress = "127.0.0.1";
  auto t = createTrigger(o);
  ASSERT_TRUE(t.hasValue()) << t.status().message();
  Status s = (*t)->start(100, 10000);  // period 10000 us
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ((*t)->start(0, 10).code(), StatusCode::kInvalidArgument);
}

TEST(SimTrigger, SendsOneDatagramPerEdgeWithTheEdgesItReports) {
  int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  ASSERT_GE(fd, 0);
  sockaddr_in at{};
  at.sin_family = AF_INET;
  at.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&at), sizeof at), 0);
  socklen_t len = sizeof at;
  ASSERT_EQ(::getsockname(fd, reinterpret_cast<sockaddr*>(&at), &len), 0);
  TriggerOptions o;
  o.backend = "sim";
  o.simAddress = "127.0.0.1";
  o.simPort = ntohs(at.sin_port);
  auto t = createTrigger(o);
  ASSERT_TRUE(t.hasValue()) << t.status().message();
  ASSERT_TRUE((*t)->start(200, 500).isOk());
  std::vector<wire::WireEdge> got;
  pollfd p{fd, POLLIN, 0};
  while (got.size() < 10 && ::poll(&p, 1, 2000) > 0) {
    unsigned char d[64];
    ssize_t n = ::recv(fd, d, sizeof d, 0);
    if (auto e = wire::decodeWireEdge(d, n)) got.push_back(*e);
  }
  (*t)->stop();
  ::close(fd);
  ASSERT_EQ(got.size(), 10u);
  auto edges = (*t)->takeEdges();
  ASSERT_GE(edges.size(), 5u);
  for (size_t i = 0; i < 10; ++i) {
    EXPECT_EQ(got[i].rising, i % 2 == 0) << i;  // rising, falling, ...
    EXPECT_EQ(got[i].index, static_cast<int64_t>(i / 2));
  }
  for (size_t i = 0; i < 5; ++i) {
    EXPECT_EQ(edges[i].index, static_cast<int64_t>(i));
    EXPECT_EQ(edges[i].timestampNs, got[2 * i].timestampNs);
    if (i > 0) {
      EXPECT_GT(edges[i].timestampNs, edges[i - 1].timestampNs);
    }
  }
}

}  // namespace
}  // namespace blurmatch::acquisition

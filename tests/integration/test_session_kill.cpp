// A session writer killed (SIGKILL) at any moment leaves a session that reads up
// to its last complete frame: every listed frame's image loads and is exactly
// what was written, and no half frame is listed.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <random>
#include <string>
#include <thread>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "session/session.h"
#include "tests/support/test_support.h"

namespace blurmatch::session {
namespace {

namespace fs = std::filesystem;
using test::TempDir;

constexpr int kWidth = 64;
constexpr int kHeight = 48;

// Frame content is a function of its index, so the parent knows what each
// listed frame must hold.
cv::Mat frameImage(int64_t index, bool sixteenBit) {
  cv::Mat m(kHeight, kWidth, sixteenBit ? CV_16UC1 : CV_8UC1);
  for (int y = 0; y < kHeight; ++y)
    for (int x = 0; x < kWidth; ++x) {
      int64_t v = x * 3 + y * 7 + index * 11;
      if (sixteenBit)
        m.at<uint16_t>(y, x) = static_cast<uint16_t>(v % 4096);
      else
        m.at<uint8_t>(y, x) = static_cast<uint8_t>(v % 256);
    }
  return m;
}

SessionInfo killInfo(bool sixteenBit) {
  SessionInfo info;
  info.source = "test:kill";
  info.camera.width = kWidth;
  info.camera.height = kHeight;
  info.camera.bitDepth = sixteenBit ? 12 : 8;
  info.camera.pixelFormat = sixteenBit ? "Mono12" : "Mono8";
  return info;
}

struct KillCase {
  bool sixteenBit = false;
  int framesBeforeReady = 0;  // frames written before the parent starts its delay
  size_t padBytes = 0;        // extra bytes a line: long lines make a kill mid-write likely
};

// The child: writes frames (and truth) until killed. Tells the parent through
// `readyFd` once the session exists and `framesBeforeReady` frames are written.
[[noreturn]] void writeUntilKilled(const fs::path& dir, const KillCase& c, int readyFd) {
  auto writer = SessionWriter::create(dir, killInfo(c.sixteenBit));
  if (!writer) _exit(3);
  std::string pad(c.padBytes, 'p');
  for (int64_t i = 0; i < 1000000; ++i) {
    if (i == c.framesBeforeReady) {
      char byte = 1;
      if (::write(readyFd, &byte, 1) != 1) _exit(4);
    }
    FrameRecord f;
    f.index = i;
    f.timestampNs = 1700000000000000000LL + i * 1000000LL;
    f.exposureUs = 1000.0 + static_cast<double>(i);
    if (!pad.empty()) f.extra["pad"] = pad;
    // Every 7th frame "never arrived": a line without an image.
    bool missing = i % 7 == 6;
    if (missing) f.status = "missing";
    cv::Mat image = frameImage(i, c.sixteenBit);
    if (!(*writer)->writeFrame(f, missing ? nullptr : &image)) _exit(5);
    TruthRecord t;
    t.index = i;
    t.rPx = static_cast<double>(i % 5);
    t.tvec = {0.0, 0.0, 1.0};
    if (!(*writer)->writeTruth(t)) _exit(6);
  }
  _exit(0);
}

// Checks what a killed writer left. Returns the number of frames listed.
size_t checkKilledSession(const fs::path& dir, const KillCase& c, bool expectIncomplete = true) {
  auto reader = SessionReader::open(dir, {.checkImages = true});
  EXPECT_TRUE(reader) << reader.status().toString();
  if (!reader) return 0;
  // A writer killed before close() leaves its mark: readers can tell the session is not whole.
  EXPECT_EQ(reader->incomplete().has_value(), expectIncomplete);
  const auto& frames = reader->frames();
  EXPECT_GE(frames.size(), static_cast<size_t>(c.framesBeforeReady));
  for (size_t k = 0; k < frames.size(); ++k) {
    const FrameRecord& f = frames[k];
    EXPECT_EQ(f.index, static_cast<int64_t>(k)) << "frames are listed in order, none skipped";
    EXPECT_EQ(f.exposureUs, 1000.0 + static_cast<double>(k));
    if (f.status == "missing") {
      EXPECT_FALSE(f.file);
      continue;
    }
    EXPECT_EQ(f.status, "ok");
    auto image = reader->loadImage(f);
    EXPECT_TRUE(image) << image.status().toString();
    if (!image) continue;
    cv::Mat expected = frameImage(f.index, c.sixteenBit);
    EXPECT_EQ(image->type(), expected.type());
    EXPECT_EQ(cv::countNonZero(*image != expected), 0) << "frame " << f.index << " differs from what was written";
  }
  // Truth is written after its frame: at most the frames listed, in order.
  for (size_t k = 0; k < reader->truth().size(); ++k) EXPECT_EQ(reader->truth()[k].index, static_cast<int64_t>(k));
  EXPECT_LE(reader->truth().size(), frames.size() + 1);
  for (const auto& w : reader->warnings()) std::printf("    warning: %s\n", w.c_str());
  return frames.size();
}

void runKillCase(const KillCase& c, std::chrono::microseconds delay, const fs::path& dir) {
  int pipeFds[2];
  ASSERT_EQ(::pipe(pipeFds), 0);
  std::fflush(stdout);
  pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    ::close(pipeFds[0]);
    writeUntilKilled(dir, c, pipeFds[1]);
  }
  ::close(pipeFds[1]);
  char byte = 0;
  ssize_t n = ::read(pipeFds[0], &byte, 1);
  ::close(pipeFds[0]);
  ASSERT_EQ(n, 1) << "the writer died before it was ready";
  std::this_thread::sleep_for(delay);
  ASSERT_EQ(::kill(pid, SIGKILL), 0);
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the writer stopped by itself with exit code " << WEXITSTATUS(status);
  size_t frames = checkKilledSession(dir, c);
  std::printf("    killed after %lld us (%s, %d frames before the delay, %zu-byte pad): %zu frames listed\n",
              static_cast<long long>(delay.count()), c.sixteenBit ? "16-bit" : "8-bit", c.framesBeforeReady,
              c.padBytes, frames);
}

TEST(SessionKill, KilledWriterLeavesAReadableSession) {
  std::mt19937 rng(20240611);
  std::uniform_int_distribution<int> delayUs(0, 20000);
  TempDir tmp;
  for (int run = 0; run < 10; ++run) {
    KillCase c;
    c.sixteenBit = run % 2 == 1;
    c.framesBeforeReady = run % 4 == 0 ? 0 : 1 + run;
    SCOPED_TRACE("run " + std::to_string(run));
    runKillCase(c, std::chrono::microseconds(delayUs(rng)), tmp / ("run" + std::to_string(run)));
  }
}

TEST(SessionKill, KilledDuringLongLines) {
  // Lines of about 1 MiB take many pages to write: a kill often lands inside
  // write(2) and leaves a cut last line, which the reader drops.
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> delayUs(0, 30000);
  TempDir tmp;
  for (int run = 0; run < 6; ++run) {
    KillCase c;
    c.framesBeforeReady = 2;
    c.padBytes = 1 << 20;
    SCOPED_TRACE("run " + std::to_string(run));
    runKillCase(c, std::chrono::microseconds(delayUs(rng)), tmp / ("long" + std::to_string(run)));
  }
}

TEST(SessionKill, CutLastLineWrittenByHand) {
  TempDir tmp;
  const fs::path dir = tmp / "s";
  {
    auto writer = SessionWriter::create(dir, killInfo(false));
    ASSERT_TRUE(writer) << writer.status().toString();
    for (int64_t i = 0; i < 3; ++i) {
      cv::Mat image = frameImage(i, false);
      FrameRecord f;
      f.index = i;
      f.exposureUs = 1000.0 + static_cast<double>(i);
      ASSERT_TRUE((*writer)->writeFrame(f, &image));
    }
    ASSERT_TRUE((*writer)->close());
  }
  // What a writer killed in the middle of frame 3's line leaves.
  FILE* f = std::fopen((dir / "frames.jsonl").c_str(), "ab");
  ASSERT_NE(f, nullptr);
  std::fputs(R"({"index":3,"file":"frames/000003.png","timestamp_ns":17000)", f);
  std::fclose(f);
  KillCase c;
  c.framesBeforeReady = 3;
  EXPECT_EQ(checkKilledSession(dir, c, /*expectIncomplete=*/false), 3u);  // closed, then a line cut by hand
  auto reader = SessionReader::open(dir);
  ASSERT_TRUE(reader);
  ASSERT_EQ(reader->warnings().size(), 1u);
  EXPECT_NE(reader->warnings()[0].find("frames.jsonl line 4: cut short"), std::string::npos) << reader->warnings()[0];
}

}  // namespace
}  // namespace blurmatch::session

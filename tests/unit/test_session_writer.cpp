// SessionWriter: refusing folders, checking what it is given, and never leaving a
// partial line when a write fails (a file size limit stands in for a full disk).
#include <sys/resource.h>

#include <csignal>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "session/session.h"
#include "tests/support/test_support.h"

namespace blurmatch::session {
namespace {

namespace fs = std::filesystem;
using test::readText;
using test::TempDir;
using test::writeText;

SessionInfo smallInfo() {
  SessionInfo info;
  info.source = "test";
  info.camera.width = 16;
  info.camera.height = 12;
  return info;
}

TEST(SessionWriter, CreatesFolderFramesAndEmptyFramesJsonl) {
  TempDir tmp;
  auto writer = SessionWriter::create(tmp / "a" / "b", smallInfo());
  ASSERT_TRUE(writer) << writer.status().toString();
  EXPECT_TRUE(fs::is_directory(tmp / "a/b/frames"));
  EXPECT_TRUE(fs::exists(tmp / "a/b/session.json"));
  EXPECT_EQ(fs::file_size(tmp / "a/b/frames.jsonl"), 0u);
  EXPECT_FALSE(fs::exists(tmp / "a/b/truth.jsonl"));  // created on first use
  // Readable while the writer is still open.
  EXPECT_TRUE(SessionReader::open(tmp / "a/b"));
}

TEST(SessionWriter, RefusesANonEmptyFolderUnlessOverwrite) {
  TempDir tmp;
  writeText(tmp / "s/notes.txt", "keep me");
  auto refused = SessionWriter::create(tmp / "s", smallInfo());
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.status().code(), StatusCode::kInvalidArgument);
  EXPECT_CONTAINS(refused.status().message(), (tmp / "s").string() + ": exists and is not empty");

  {
    auto first = SessionWriter::create(tmp / "t", smallInfo());
    ASSERT_TRUE(first);
    cv::Mat image(12, 16, CV_8UC1, cv::Scalar(9));
    FrameRecord f;
    ASSERT_TRUE((*first)->writeFrame(f, &image));
  }
  writeText(tmp / "t/notes.txt", "keep me");
  auto again = SessionWriter::create(tmp / "t", smallInfo(), {.overwrite = true});
  ASSERT_TRUE(again) << again.status().toString();
  EXPECT_FALSE(fs::exists(tmp / "t/frames/000000.png"));
  EXPECT_EQ(fs::file_size(tmp / "t/frames.jsonl"), 0u);
  EXPECT_TRUE(fs::exists(tmp / "t/notes.txt"));
}

TEST(SessionWriter, AcceptsAnEmptyExistingFolder) {
  TempDir tmp;
  fs::create_directories(tmp / "s");
  EXPECT_TRUE(SessionWriter::create(tmp / "s", smallInfo()));
}

TEST(SessionWriter, RejectsInvalidInfo) {
  TempDir tmp;
  SessionInfo info = smallInfo();
  info.camera.width = 0;
  auto writer = SessionWriter::create(tmp / "s", info);
  ASSERT_FALSE(writer);
  EXPECT_CONTAINS(writer.status().message(), "camera.width: 0 is out of range [1, 32768]");
  EXPECT_FALSE(fs::exists(tmp / "s"));
}

TEST(SessionWriter, ChecksImagesAndIndices) {
  TempDir tmp;
  auto writer = SessionWriter::create(tmp / "s", smallInfo());
  ASSERT_TRUE(writer);
  cv::Mat wrongSize(12, 15, CV_8UC1, cv::Scalar(1));
  cv::Mat colour(12, 16, CV_8UC3, cv::Scalar(1, 2, 3));
  cv::Mat good(12, 16, CV_8UC1, cv::Scalar(1));
  FrameRecord f;
  f.index = 5;
  EXPECT_CONTAINS((*writer)->writeFrame(f, &wrongSize).message(), "image is 15x12 but session.json says 16x12");
  EXPECT_CONTAINS((*writer)->writeFrame(f, &colour).message(), "8-bit or 16-bit single-channel");
  FrameRecord noFile;
  noFile.index = 5;  // status ok, no image, no file
  EXPECT_CONTAINS((*writer)->writeFrame(noFile, nullptr).message(), "status \"ok\" but no \"file\"");
  ASSERT_TRUE((*writer)->writeFrame(f, &good));
  EXPECT_CONTAINS((*writer)->writeFrame(f, &good).message(), "frame index 5 after 5: indices must increase");
  TruthRecord t;
  t.index = 5;
  ASSERT_TRUE((*writer)->writeTruth(t));
  EXPECT_CONTAINS((*writer)->writeTruth(t).message(), "truth index 5 after 5");
  t.index = 6;
  t.rPx = std::numeric_limits<double>::quiet_NaN();
  EXPECT_CONTAINS((*writer)->writeTruth(t).message(), "r_px");
  EXPECT_EQ((*writer)->framesWritten(), 1);
  ASSERT_TRUE((*writer)->close());
  EXPECT_FALSE((*writer)->writeFrame(FrameRecord{.index = 9, .status = "missing"}, nullptr));

  auto reader = SessionReader::open(tmp / "s", {.checkImages = true});
  ASSERT_TRUE(reader) << reader.status().toString();
  ASSERT_EQ(reader->frames().size(), 1u);
  EXPECT_EQ(reader->frames()[0].index, 5);
  EXPECT_EQ(reader->truth().size(), 1u);
}

TEST(SessionWriter, UpdateInfoCannotChangeTheImageSizeAfterFrames) {
  TempDir tmp;
  auto writer = SessionWriter::create(tmp / "s", smallInfo());
  ASSERT_TRUE(writer);
  cv::Mat good(12, 16, CV_8UC1, cv::Scalar(1));
  ASSERT_TRUE((*writer)->writeFrame(FrameRecord{}, &good));
  SessionInfo bigger = smallInfo();
  bigger.camera.width = 32;
  EXPECT_FALSE((*writer)->updateInfo(bigger));
  SessionInfo renamed = smallInfo();
  renamed.source = "renamed";
  EXPECT_TRUE((*writer)->updateInfo(renamed));
  EXPECT_EQ((*writer)->info().source, "renamed");
}

// RLIMIT_FSIZE makes write(2) stop at a byte offset (EFBIG), as a full disk does
// part way through a line. Restored when the test ends.
class FileSizeLimit {
 public:
  explicit FileSizeLimit(rlim_t bytes) {
    oldHandler_ = std::signal(SIGXFSZ, SIG_IGN);
    ::getrlimit(RLIMIT_FSIZE, &old_);
    rlimit limit = old_;
    limit.rlim_cur = bytes;
    ::setrlimit(RLIMIT_FSIZE, &limit);
  }
  ~FileSizeLimit() {
    ::setrlimit(RLIMIT_FSIZE, &old_);
    std::signal(SIGXFSZ, oldHandler_);
  }

 private:
  rlimit old_{};
  void (*oldHandler_)(int) = nullptr;
};

TEST(SessionWriter, AFailedWriteLeavesNoPartialLine) {
  TempDir tmp;
  auto writer = SessionWriter::create(tmp / "s", smallInfo());
  ASSERT_TRUE(writer);
  for (int i = 0; i < 3; ++i) {
    FrameRecord f;
    f.index = i;
    f.status = "missing";
    ASSERT_TRUE((*writer)->writeFrame(f, nullptr));
  }
  const fs::path framesPath = tmp / "s/frames.jsonl";
  const std::string before = readText(framesPath);
  FrameRecord big;
  big.index = 3;
  big.status = "missing";
  big.extra["note"] = std::string(200, 'x');  // longer than what the limit lets through
  {
    FileSizeLimit limit(before.size() + 40);
    Status s = (*writer)->writeFrame(big, nullptr);
    ASSERT_FALSE(s);
    EXPECT_EQ(s.code(), StatusCode::kIoError);
    EXPECT_CONTAINS(s.message(), framesPath.string() + ": write failed");
    EXPECT_EQ(readText(framesPath), before);  // cut back: no partial line

    // An image that cannot be written is an error naming it, and no line is added.
    cv::Mat image(12, 16, CV_8UC1, cv::Scalar(1));
    FrameRecord withImage;
    withImage.index = 3;
    FileSizeLimit tiny(10);
    Status png = (*writer)->writeFrame(withImage, &image);
    ASSERT_FALSE(png);
    EXPECT_CONTAINS(png.message(), "000003.png");
    EXPECT_EQ(readText(framesPath), before);
  }
  // After the failure the writer goes on where it was.
  big.extra.clear();
  ASSERT_TRUE((*writer)->writeFrame(big, nullptr));
  EXPECT_EQ((*writer)->framesWritten(), 4);
  ASSERT_TRUE((*writer)->close());
  auto reader = SessionReader::open(tmp / "s");
  ASSERT_TRUE(reader) << reader.status().toString();
  ASSERT_EQ(reader->frames().size(), 4u);
  EXPECT_EQ(reader->frames()[3].index, 3);
  EXPECT_TRUE(reader->warnings().empty());
  // No temporary files are left behind in frames/.
  for (const auto& entry : fs::directory_iterator(tmp / "s/frames")) ADD_FAILURE() << "left: " << entry.path();
}

TEST(SessionWriter, SyncEachFrameWritesTheSameSession) {
  TempDir tmp;
  auto writer = SessionWriter::create(tmp / "s", smallInfo(), {.syncEachFrame = true});
  ASSERT_TRUE(writer);
  cv::Mat image(12, 16, CV_8UC1, cv::Scalar(1));
  for (int i = 0; i < 3; ++i) ASSERT_TRUE((*writer)->writeFrame(FrameRecord{.index = i}, &image));
  ASSERT_TRUE((*writer)->close());
  auto reader = SessionReader::open(tmp / "s", {.checkImages = true});
  ASSERT_TRUE(reader) << reader.status().toString();
  EXPECT_EQ(reader->frames().size(), 3u);
}

}  // namespace
}  // namespace blurmatch::session

// config/files.h: atomic writes and 8/16-bit grayscale PNG I/O.
#include "config/files.h"

#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <csignal>
#include <random>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "config/atomic_append.h"
#include "config/output_guard.h"
#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

namespace fs = std::filesystem;
using test::readText;
using test::TempDir;
using test::writeText;

std::vector<std::string> listFolder(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

cv::Mat randomImage(int width, int height, int type, uint32_t seed) {
  std::mt19937 rng(seed);
  cv::Mat m(height, width, type);
  if (type == CV_8UC1) {
    for (auto it = m.begin<uint8_t>(); it != m.end<uint8_t>(); ++it) *it = static_cast<uint8_t>(rng());
  } else {
    for (auto it = m.begin<uint16_t>(); it != m.end<uint16_t>(); ++it) *it = static_cast<uint16_t>(rng());
  }
  return m;
}

bool sameImage(const cv::Mat& a, const cv::Mat& b) {
  return a.type() == b.type() && a.size() == b.size() && cv::countNonZero(a != b) == 0;
}

TEST(Files, PngRoundTripEightBitIsExact) {
  TempDir tmp;
  cv::Mat image = randomImage(37, 23, CV_8UC1, 1);
  for (int level : {0, 1, 9}) {
    fs::path path = tmp / ("a" + std::to_string(level) + ".png");
    ASSERT_TRUE(writePngGray(path, image, {.compressionLevel = level}));
    auto back = readPngGray(path);
    ASSERT_TRUE(back) << back.status().toString();
    EXPECT_EQ(back->type(), CV_8UC1);
    EXPECT_TRUE(sameImage(*back, image)) << "compression level " << level;
  }
}

TEST(Files, PngRoundTripSixteenBitIsExact) {
  TempDir tmp;
  cv::Mat image = randomImage(31, 17, CV_16UC1, 2);
  image.at<uint16_t>(0, 0) = 0;
  image.at<uint16_t>(0, 1) = 65535;
  ASSERT_TRUE(writePngGray(tmp / "b.png", image));
  auto back = readPngGray(tmp / "b.png");
  ASSERT_TRUE(back) << back.status().toString();
  EXPECT_EQ(back->type(), CV_16UC1);
  EXPECT_TRUE(sameImage(*back, image));
}

TEST(Files, PngSixteenBitIsStoredBigEndian) {
  // Stored (level 0) deflate keeps the row bytes of a one-pixel row as they are
  // (the first pixel of a row is the same under every filter): 0xA1B2 must be
  // written A1 then B2, as PNG requires.
  TempDir tmp;
  cv::Mat image(1, 1, CV_16UC1, cv::Scalar(0xA1B2));
  ASSERT_TRUE(writePngGray(tmp / "e.png", image, {.compressionLevel = 0}));
  std::string bytes = readText(tmp / "e.png");
  size_t idat = bytes.find("IDAT");
  ASSERT_NE(idat, std::string::npos);
  std::string data = bytes.substr(idat + 4, 16);
  EXPECT_NE(data.find("\xa1\xb2"), std::string::npos);
  EXPECT_EQ(data.find("\xb2\xa1"), std::string::npos);
}

TEST(Files, ReadPngInfo) {
  TempDir tmp;
  ASSERT_TRUE(writePngGray(tmp / "a.png", cv::Mat(48, 64, CV_8UC1, cv::Scalar(3))));
  ASSERT_TRUE(writePngGray(tmp / "b.png", cv::Mat(5, 7, CV_16UC1, cv::Scalar(3))));
  auto a = readPngInfo(tmp / "a.png");
  ASSERT_TRUE(a) << a.status().toString();
  EXPECT_EQ(a->width, 64);
  EXPECT_EQ(a->height, 48);
  EXPECT_EQ(a->bitDepth, 8);
  EXPECT_EQ(a->channels, 1);
  auto b = readPngInfo(tmp / "b.png");
  ASSERT_TRUE(b) << b.status().toString();
  EXPECT_EQ(b->width, 7);
  EXPECT_EQ(b->height, 5);
  EXPECT_EQ(b->bitDepth, 16);
}

TEST(Files, ReadPngErrorsNameTheFile) {
  TempDir tmp;
  auto missing = readPngInfo(tmp / "none.png");
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_CONTAINS(missing.status().message(), (tmp / "none.png").string());
  writeText(tmp / "text.png", "this is not a PNG file at all, just some text");
  auto notPng = readPngGray(tmp / "text.png");
  ASSERT_FALSE(notPng);
  EXPECT_EQ(notPng.status().code(), StatusCode::kInvalidArgument);
  EXPECT_CONTAINS(notPng.status().message(), (tmp / "text.png").string() + ": not a PNG file");
  // A PNG cut short after its header: the header reads, the pixels do not.
  ASSERT_TRUE(writePngGray(tmp / "cut.png", randomImage(64, 64, CV_8UC1, 3)));
  std::string bytes = readText(tmp / "cut.png");
  writeText(tmp / "cut.png", bytes.substr(0, bytes.size() / 2));
  EXPECT_TRUE(readPngInfo(tmp / "cut.png"));
  auto cut = readPngGray(tmp / "cut.png");
  ASSERT_FALSE(cut);
  EXPECT_CONTAINS(cut.status().message(), (tmp / "cut.png").string() + ": corrupt PNG");
}

TEST(Files, WritePngRejectsOtherTypes) {
  TempDir tmp;
  Status s = writePngGray(tmp / "c.png", cv::Mat(4, 4, CV_8UC3, cv::Scalar(1, 2, 3)));
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_FALSE(writePngGray(tmp / "f.png", cv::Mat(4, 4, CV_32FC1, cv::Scalar(1))));
  EXPECT_FALSE(writePngGray(tmp / "e.png", cv::Mat()));
  EXPECT_TRUE(listFolder(tmp.path()).empty());
}

TEST(Files, PngPhysChunkCarriesTheDpi) {
  TempDir tmp;
  ASSERT_TRUE(writePngGray(tmp / "d.png", cv::Mat(10, 10, CV_8UC1, cv::Scalar(0)), {.dotsPerInch = 300.0}));
  std::string bytes = readText(tmp / "d.png");
  size_t at = bytes.find("pHYs");
  ASSERT_NE(at, std::string::npos);
  auto be32 = [&](size_t off) {
    return (uint32_t(uint8_t(bytes[off])) << 24) | (uint32_t(uint8_t(bytes[off + 1])) << 16) |
           (uint32_t(uint8_t(bytes[off + 2])) << 8) | uint32_t(uint8_t(bytes[off + 3]));
  };
  EXPECT_EQ(be32(at - 4), 9u);             // chunk length
  EXPECT_EQ(be32(at + 4), 11811u);         // 300 dpi = 11811 pixels per metre
  EXPECT_EQ(be32(at + 8), 11811u);
  EXPECT_EQ(uint8_t(bytes[at + 12]), 1u);  // unit: metre

  ASSERT_TRUE(writePngGray(tmp / "n.png", cv::Mat(10, 10, CV_8UC1, cv::Scalar(0))));
  EXPECT_EQ(readText(tmp / "n.png").find("pHYs"), std::string::npos);
}

TEST(Files, AtomicWriteReplacesAndLeavesNoTemporary) {
  TempDir tmp;
  ASSERT_TRUE(writeFileAtomic(tmp / "x.json", "first"));
  ASSERT_TRUE(writeFileAtomic(tmp / "x.json", "second, longer", Durability::kNoSync));
  EXPECT_EQ(readText(tmp / "x.json"), "second, longer");
  EXPECT_EQ(listFolder(tmp.path()), std::vector<std::string>{"x.json"});
  auto read = readFile(tmp / "x.json", 1 << 20);
  ASSERT_TRUE(read);
  EXPECT_EQ(*read, "second, longer");
}

TEST(Files, AtomicWriteIntoAMissingFolderFails) {
  TempDir tmp;
  Status s = writeFileAtomic(tmp / "no/such/x.json", "data");
  EXPECT_EQ(s.code(), StatusCode::kIoError);
  EXPECT_CONTAINS(s.message(), (tmp / "no/such/x.json").string());
  EXPECT_TRUE(listFolder(tmp.path()).empty());
}

TEST(Files, AtomicWriteThatFailsKeepsTheOldFileAndNoTemporary) {
  TempDir tmp;
  ASSERT_TRUE(writeFileAtomic(tmp / "x.json", "old"));
  // A file size limit makes write(2) fail part way, as a full disk does.
  auto oldHandler = std::signal(SIGXFSZ, SIG_IGN);
  rlimit old{};
  ::getrlimit(RLIMIT_FSIZE, &old);
  rlimit limit = old;
  limit.rlim_cur = 100;
  ::setrlimit(RLIMIT_FSIZE, &limit);
  Status s = writeFileAtomic(tmp / "x.json", std::string(1000, 'n'));
  ::setrlimit(RLIMIT_FSIZE, &old);
  std::signal(SIGXFSZ, oldHandler);
  EXPECT_EQ(s.code(), StatusCode::kIoError);
  EXPECT_CONTAINS(s.message(), (tmp / "x.json").string() + ": write failed");
  EXPECT_EQ(readText(tmp / "x.json"), "old");
  EXPECT_EQ(listFolder(tmp.path()), std::vector<std::string>{"x.json"});
}

TEST(Files, ASignalDuringAnAtomicWriteLeavesNoTemporary) {
  TempDir tmp;
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    // The child writes past its file size limit, whose signal (SIGXFSZ) ends it
    // in the middle of the write, as SIGTERM would.
    installTemporaryCleanup();
    rlimit limit{};
    ::getrlimit(RLIMIT_FSIZE, &limit);
    limit.rlim_cur = 4096;
    ::setrlimit(RLIMIT_FSIZE, &limit);
    (void)writeFileAtomic(tmp / "x.json", std::string(1 << 20, 'n'));
    ::_exit(0);  // not reached: the signal ends the child
  }
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the child was not ended by the signal";
  EXPECT_EQ(WTERMSIG(status), SIGXFSZ);
  EXPECT_TRUE(listFolder(tmp.path()).empty());
}

TEST(Files, AtomicWriteReplacesOnlyARegularFile) {
  TempDir tmp;
  writeText(tmp / "target", "keep");
  fs::create_symlink(tmp / "target", tmp / "link");
  Status s = writeFileAtomic(tmp / "link", "new");
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_CONTAINS(s.message(), "a symbolic link");
  EXPECT_TRUE(fs::is_symlink(tmp / "link"));
  EXPECT_EQ(readText(tmp / "target"), "keep");
  fs::create_directories(tmp / "dir");
  EXPECT_CONTAINS(writeFileAtomic(tmp / "dir", "x").message(), "a folder");
  ASSERT_EQ(::mkfifo((tmp / "fifo").c_str(), 0644), 0);
  EXPECT_CONTAINS(writeFileAtomic(tmp / "fifo", "x").message(), "a FIFO");
  EXPECT_EQ(listFolder(tmp.path()), (std::vector<std::string>{"dir", "fifo", "link", "target"}));
  // A character device is written in place, checked to the last byte.
  EXPECT_TRUE(writeFileAtomic("/dev/null", "x"));
  if (fs::exists("/dev/full")) EXPECT_CONTAINS(writeFileAtomic("/dev/full", "x").message(), "write failed");
}

TEST(Files, AnAppendedFileAppearsWholeAtCommitAndNotBefore) {
  TempDir tmp;
  ASSERT_TRUE(writeFileAtomic(tmp / "x.json", "old"));
  auto f = AtomicAppendFile::open(tmp / "x.json");
  ASSERT_TRUE(f) << f.status().message();
  ASSERT_TRUE((*f)->append("{\"frames\": ["));
  for (int i = 0; i < 1000; ++i) ASSERT_TRUE((*f)->append(std::to_string(i) + (i + 1 < 1000 ? "," : "")));
  ASSERT_TRUE((*f)->append("]}"));
  // Until the commit a reader sees the old file, and the pieces are in a temporary beside it.
  EXPECT_EQ(readText(tmp / "x.json"), "old");
  EXPECT_EQ(listFolder(tmp.path()).size(), 2u);
  ASSERT_TRUE((*f)->commit());
  const std::string text = readText(tmp / "x.json");
  EXPECT_EQ(text.substr(0, 14), "{\"frames\": [0,");
  EXPECT_EQ(text.substr(text.size() - 6), ",999]}");
  EXPECT_EQ(listFolder(tmp.path()), std::vector<std::string>{"x.json"});
}

TEST(Files, AnAppendedFileNotCommittedLeavesTheOldOneAndNoTemporary) {
  TempDir tmp;
  ASSERT_TRUE(writeFileAtomic(tmp / "x.json", "old"));
  {
    auto f = AtomicAppendFile::open(tmp / "x.json", Durability::kNoSync);
    ASSERT_TRUE(f);
    ASSERT_TRUE((*f)->append("half of a"));
  }  // dropped: an error return before the end
  EXPECT_EQ(readText(tmp / "x.json"), "old");
  EXPECT_EQ(listFolder(tmp.path()), std::vector<std::string>{"x.json"});
  // A write that fails part way (the file size limit, as a full disk) fails every later call.
  auto oldHandler = std::signal(SIGXFSZ, SIG_IGN);
  rlimit old{};
  ::getrlimit(RLIMIT_FSIZE, &old);
  rlimit limit = old;
  limit.rlim_cur = 100;
  auto f = AtomicAppendFile::open(tmp / "x.json");
  ASSERT_TRUE(f);
  ::setrlimit(RLIMIT_FSIZE, &limit);
  Status s = (*f)->append(std::string(1000, 'n'));
  ::setrlimit(RLIMIT_FSIZE, &old);
  std::signal(SIGXFSZ, oldHandler);
  EXPECT_EQ(s.code(), StatusCode::kIoError);
  EXPECT_CONTAINS(s.message(), (tmp / "x.json").string() + ": write failed");
  EXPECT_EQ((*f)->commit().code(), StatusCode::kIoError);
  EXPECT_EQ(readText(tmp / "x.json"), "old");
  EXPECT_EQ(listFolder(tmp.path()), std::vector<std::string>{"x.json"});
}

TEST(Files, AnAppendedFileChecksItsPathAsAnAtomicWriteDoes) {
  TempDir tmp;
  fs::create_directories(tmp / "dir");
  auto d = AtomicAppendFile::open(tmp / "dir");
  ASSERT_FALSE(d);
  EXPECT_CONTAINS(d.status().message(), "a folder");
  writeText(tmp / "target", "keep");
  fs::create_symlink(tmp / "target", tmp / "link");
  EXPECT_CONTAINS(AtomicAppendFile::open(tmp / "link").status().message(), "a symbolic link");
  EXPECT_EQ(readText(tmp / "target"), "keep");
  auto missing = AtomicAppendFile::open(tmp / "no/such/x.json");
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.status().code(), StatusCode::kIoError);
  // A character device is written in place, checked to the last byte.
  auto null = AtomicAppendFile::open("/dev/null");
  ASSERT_TRUE(null);
  EXPECT_TRUE((*null)->append("x"));
  EXPECT_TRUE((*null)->commit());
  if (fs::exists("/dev/full")) {
    auto full = AtomicAppendFile::open("/dev/full");
    ASSERT_TRUE(full);
    EXPECT_CONTAINS((*full)->append("x").message(), "write failed");
  }
  EXPECT_EQ(listFolder(tmp.path()), (std::vector<std::string>{"dir", "link", "target"}));
}

TEST(Files, ASignalDuringAnAppendedWriteLeavesNoTemporary) {
  TempDir tmp;
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    installTemporaryCleanup();
    rlimit limit{};
    ::getrlimit(RLIMIT_FSIZE, &limit);
    limit.rlim_cur = 4096;
    ::setrlimit(RLIMIT_FSIZE, &limit);
    auto f = AtomicAppendFile::open(tmp / "x.json");
    if (!f) ::_exit(3);
    for (int i = 0; i < 1000; ++i) (void)(*f)->append(std::string(100, 'n'));
    ::_exit(0);  // not reached: the signal ends the child
  }
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the child was not ended by the signal";
  EXPECT_EQ(WTERMSIG(status), SIGXFSZ);
  EXPECT_TRUE(listFolder(tmp.path()).empty());
}

TEST(OutputGuard, OutputsStayOffTheRunsInputs) {
  TempDir tmp;
  fs::create_directories(tmp / "session/frames");
  writeText(tmp / "session/session.json", "{}");
  writeText(tmp / "model.yaml", "x: 1\n");
  // Off: the library writes where it is told.
  EXPECT_TRUE(output_guard::checkWrite(tmp / "session/session.json"));
  output_guard::Run run;
  output_guard::addInput(tmp / "session");
  output_guard::addInput(tmp / "model.yaml");
  EXPECT_CONTAINS(output_guard::claimFile((tmp / "session/x.json").string(), "--json").status().message(),
                  "an input of this run");
  EXPECT_CONTAINS(output_guard::claimFile((tmp / "model.yaml").string(), "--json").status().message(),
                  "outputs never replace their inputs");
  EXPECT_CONTAINS(output_guard::claimFolder((tmp / "session").string(), "--out").status().message(),
                  "an input of this run");
  EXPECT_CONTAINS(output_guard::claimFolder((tmp / "session/sub/..").string(), "--out").status().message(),
                  "an input of this run");
  EXPECT_CONTAINS(output_guard::claimFile("", "--json").status().message(), "an empty path");
  EXPECT_CONTAINS(output_guard::claimFile("/dev/stdout", "--json").status().message(), "give - for standard output");
  // A write goes through the same rule, however the path is spelled.
  EXPECT_FALSE(output_guard::checkWrite(tmp / "session/frames/../session.json"));
  EXPECT_FALSE(writeFileAtomic(tmp / "session/session.json", "[]"));
  EXPECT_EQ(readText(tmp / "session/session.json"), "{}");
  fs::create_symlink(tmp / "session", tmp / "alias");
  EXPECT_FALSE(output_guard::checkWrite(tmp / "alias/frames/000000.png"));
  // Outputs apart from the inputs and from each other are fine; the same path twice is not.
  EXPECT_TRUE(output_guard::claimFile((tmp / "est.json").string(), "--json"));
  EXPECT_CONTAINS(output_guard::claimFile((tmp / "./est.json").string(), "--csv").status().message(),
                  "is also the path of --json");
  EXPECT_TRUE(output_guard::claimFolder((tmp / "out").string(), "--out"));
  EXPECT_FALSE(output_guard::claimFile((tmp / "out/x.json").string(), "--json"));
  EXPECT_TRUE(output_guard::claimFile("-", "--json"));
  EXPECT_CONTAINS(output_guard::claimFile("-", "--csv").status().message(), "both want stdout");
  // A run may read back what it wrote.
  fs::create_directories(tmp / "out/session");
  output_guard::addInput(tmp / "out/session");
  EXPECT_TRUE(output_guard::checkWrite(tmp / "out/session/session.json"));
}

TEST(OutputGuard, NamesFromFilesAreSafeFileNamesOrRefused) {
  for (const char* good : {"cam0", "Basler-acA1300.22", "a_b"})
    EXPECT_TRUE(output_guard::checkFileName(good, "name")) << good;
  for (const std::string bad : {std::string(), std::string(".."), std::string("."), std::string(".hidden"),
                                std::string("a/b"), std::string("/abs"), std::string("a b"), std::string("\x1b[31m"),
                                std::string(65, 'a')})
    EXPECT_FALSE(output_guard::checkFileName(bad, "name")) << bad;
}

TEST(Files, ReadFileMissingIsNotFound) {
  TempDir tmp;
  auto r = readFile(tmp / "nothing.txt", 1 << 20);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.status().code(), StatusCode::kNotFound);
  EXPECT_CONTAINS(r.status().message(), (tmp / "nothing.txt").string());
}

}  // namespace
}  // namespace blurmatch

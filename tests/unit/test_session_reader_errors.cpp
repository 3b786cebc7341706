// Every way SessionReader::open rejects a folder, and that its message names the
// file and the line or field at fault.
#include <string>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "config/files.h"
#include "config/limits.h"
#include "session/session.h"
#include "tests/support/test_support.h"

namespace blurmatch::session {
namespace {

namespace fs = std::filesystem;
using test::TempDir;
using test::writeText;

const char* kInfo = R"({"format": "blurmatch.session/1", "source": "test",
  "camera": {"width": 8, "height": 6, "pixel_format": "Mono8", "bit_depth": 8,
             "fx": 10.0, "fy": 10.0, "cx": 3.5, "cy": 2.5},
  "marker": {"size_m": 0.1, "id": 7}}
)";

std::string okLine(int index) {
  return R"({"index": )" + std::to_string(index) + R"(, "file": "frames/)" +
         std::string(6 - std::to_string(index).size(), '0') + std::to_string(index) + R"(.png", "status": "ok"})" + "\n";
}

class ReaderErrors : public ::testing::Test {
 protected:
  fs::path dir() const { return tmp_.path(); }
  // A valid session of `frames` frames with 8x6 8-bit images.
  void makeSession(int frames, const std::string& info = kInfo) {
    writeText(dir() / "session.json", info);
    fs::create_directories(dir() / "frames");
    std::string lines;
    cv::Mat image(6, 8, CV_8UC1, cv::Scalar(100));
    for (int i = 0; i < frames; ++i) {
      lines += okLine(i);
      ASSERT_TRUE(writePngGray(dir() / frameFileName(i), image));
    }
    writeText(dir() / "frames.jsonl", lines);
  }
  // The error message of opening the folder; fails the test if it opened.
  std::string openError(ReadOptions options = {}, StatusCode* code = nullptr) {
    auto reader = SessionReader::open(dir(), options);
    EXPECT_FALSE(reader) << "opened but should not have";
    if (reader) return "";
    if (code) *code = reader.status().code();
    return reader.status().message();
  }
  std::string path(const std::string& name) const { return (dir() / name).string(); }
  // One bad frames.jsonl line costs its frame, not the session: the folder opens,
  // and the warning that names the line is returned ("" and a failure if none does).
  std::string lineWarning(int line, size_t expectFrames) {
    auto reader = SessionReader::open(dir());
    EXPECT_TRUE(reader) << reader.status().toString();
    if (!reader) return "";
    EXPECT_EQ(reader->frames().size(), expectFrames);
    const std::string prefix = path("frames.jsonl") + " line " + std::to_string(line) + ":";
    for (const auto& w : reader->warnings())
      if (w.rfind(prefix, 0) == 0) return w;
    ADD_FAILURE() << "no warning for " << prefix;
    return "";
  }
  // The status the reader gave frame `index`, or "" if it is not listed.
  std::string statusOf(int64_t index) {
    auto reader = SessionReader::open(dir());
    if (!reader) return "";
    for (const auto& f : reader->frames())
      if (f.index == index) return f.status;
    return "";
  }
  TempDir tmp_;
};

TEST_F(ReaderErrors, ValidSessionOpens) {
  makeSession(3);
  auto reader = SessionReader::open(dir(), {.checkImages = true});
  ASSERT_TRUE(reader) << reader.status().toString();
  EXPECT_EQ(reader->frames().size(), 3u);
}

TEST_F(ReaderErrors, MissingFolder) {
  auto reader = SessionReader::open(dir() / "nope");
  ASSERT_FALSE(reader);
  EXPECT_EQ(reader.status().code(), StatusCode::kNotFound);
  EXPECT_CONTAINS(reader.status().message(), path("nope") + ": no such folder");
}

TEST_F(ReaderErrors, MissingSessionJson) {
  StatusCode code{};
  std::string msg = openError({}, &code);
  EXPECT_EQ(code, StatusCode::kNotFound);
  EXPECT_EQ(msg, path("session.json") + ": missing: not a session folder");
}

TEST_F(ReaderErrors, SessionJsonNotJson) {
  makeSession(0, "{\n  \"format\": \"blurmatch.session/1\",\n  \"camera\": {width: 8}\n}\n");
  std::string msg = openError();
  EXPECT_CONTAINS(msg, path("session.json") + ": not JSON: ");
  EXPECT_CONTAINS(msg, "line 3");
}

TEST_F(ReaderErrors, UnknownFormatVersion) {
  makeSession(0, R"({"format": "blurmatch.session/9", "camera": {"width": 8, "height": 6, "bit_depth": 8}})");
  StatusCode code{};
  std::string msg = openError({}, &code);
  EXPECT_EQ(code, StatusCode::kUnsupported);
  EXPECT_EQ(msg, path("session.json") +
                     ": format \"blurmatch.session/9\" is not known (this build reads blurmatch.session/1)");
}

TEST_F(ReaderErrors, MissingFormat) {
  makeSession(0, R"({"camera": {"width": 8, "height": 6, "bit_depth": 8}})");
  EXPECT_CONTAINS(openError(), path("session.json") + ": format: missing");
}

TEST_F(ReaderErrors, WrongTypeNamesTheField) {
  makeSession(0, R"({"format": "blurmatch.session/1", "camera": {"width": "abc", "height": 6, "bit_depth": 8}})");
  EXPECT_EQ(openError(), path("session.json") + ": camera.width: expected an integer from 1 to 32768, got \"abc\"");
}

TEST_F(ReaderErrors, NegativeHeight) {
  makeSession(0, R"({"format": "blurmatch.session/1", "camera": {"width": 8, "height": -6, "bit_depth": 8}})");
  EXPECT_EQ(openError(), path("session.json") + ": camera.height: -6 is out of range [1, 32768] (docs/input-limits.md)");
}

TEST_F(ReaderErrors, BitDepthOutOfRange) {
  makeSession(0, R"({"format": "blurmatch.session/1", "camera": {"width": 8, "height": 6, "bit_depth": 24}})");
  EXPECT_CONTAINS(openError(), path("session.json") + ": camera.bit_depth: 24 is out of range [1, 16]");
}

TEST_F(ReaderErrors, MissingCamera) {
  makeSession(0, R"({"format": "blurmatch.session/1"})");
  EXPECT_CONTAINS(openError(), path("session.json") + ": camera: missing");
}

TEST_F(ReaderErrors, MarkerIdOutOfRange) {
  makeSession(0, R"({"format": "blurmatch.session/1", "camera": {"width": 8, "height": 6, "bit_depth": 8},
                     "marker": {"id": 300}})");
  EXPECT_CONTAINS(openError(), path("session.json") + ": marker.id: expected an integer from 0 to 255, got 300");
}

TEST_F(ReaderErrors, PartialIntrinsicsNameTheMissingKey) {
  makeSession(0, R"({"format": "blurmatch.session/1",
                     "camera": {"width": 8, "height": 6, "bit_depth": 8, "fx": 10, "fy": 10, "cx": 3.5}})");
  std::string msg = openError();
  EXPECT_CONTAINS(msg, path("session.json") + ": camera: intrinsics are partial: camera.cy missing");
}

TEST_F(ReaderErrors, DistortionWithoutIntrinsics) {
  makeSession(0, R"({"format": "blurmatch.session/1",
                     "camera": {"width": 8, "height": 6, "bit_depth": 8, "distortion": [0.1, 0, 0, 0, 0]}})");
  EXPECT_CONTAINS(openError(), path("session.json") + ": camera.distortion is given without fx, fy, cx, cy");
}

TEST_F(ReaderErrors, DistortionOfWrongLength) {
  makeSession(0, R"({"format": "blurmatch.session/1",
                     "camera": {"width": 8, "height": 6, "bit_depth": 8, "fx": 10, "fy": 10, "cx": 3.5, "cy": 2.5,
                                "distortion": [0.1, 0]}})");
  EXPECT_CONTAINS(openError(), path("session.json") + ": camera.distortion: expected an array of 5 numbers");
}

TEST_F(ReaderErrors, MissingFramesJsonl) {
  makeSession(0);
  fs::remove(dir() / "frames.jsonl");
  StatusCode code{};
  std::string msg = openError({}, &code);
  EXPECT_EQ(code, StatusCode::kNotFound);
  EXPECT_CONTAINS(msg, path("frames.jsonl") + ": missing");
}

TEST_F(ReaderErrors, EmptyFramesJsonlIsAValidSession) {
  makeSession(0);
  auto reader = SessionReader::open(dir(), {.checkImages = true});
  ASSERT_TRUE(reader) << reader.status().toString();
  EXPECT_TRUE(reader->frames().empty());
}

TEST_F(ReaderErrors, FrameLineNotJson) {
  makeSession(20);
  std::string lines;
  for (int i = 0; i < 20; ++i) lines += i == 16 ? std::string("{\"index\": 16, \"status\": ok}\n") : okLine(i);
  writeText(dir() / "frames.jsonl", lines);
  // Not JSON at all: no index to give a status to; the other 19 frames are read.
  EXPECT_CONTAINS(lineWarning(17, 19u), path("frames.jsonl") + " line 17: not JSON: ");
  EXPECT_EQ(statusOf(16), "");
  EXPECT_EQ(statusOf(17), "ok");
}

TEST_F(ReaderErrors, FrameLineNotAnObject) {
  makeSession(1);
  writeText(dir() / "frames.jsonl", okLine(0) + "[1, 2]\n");
  EXPECT_CONTAINS(lineWarning(2, 1u), path("frames.jsonl") + " line 2: expected a JSON object, got [1,2]");
}

TEST_F(ReaderErrors, FrameFieldOfWrongType) {
  makeSession(2);
  writeText(dir() / "frames.jsonl",
            okLine(0) + R"({"index": 1, "file": "frames/000001.png", "exposure_us": "fast", "status": "ok"})" "\n");
  EXPECT_EQ(lineWarning(2, 2u), path("frames.jsonl") +
                                    " line 2: exposure_us: expected a non-negative number (microseconds), got \"fast\"; "
                                    "the frame on this line is not used");
  EXPECT_EQ(statusOf(1), "bad_metadata");
  EXPECT_EQ(statusOf(0), "ok");
}

TEST_F(ReaderErrors, FrameWithoutIndex) {
  makeSession(1);
  writeText(dir() / "frames.jsonl", R"({"file": "frames/000000.png", "status": "ok"})" "\n");
  EXPECT_CONTAINS(lineWarning(1, 0u), path("frames.jsonl") + " line 1: index: missing");
}

TEST_F(ReaderErrors, DuplicateIndex) {
  makeSession(3);
  writeText(dir() / "frames.jsonl", okLine(0) + okLine(1) + okLine(1));
  EXPECT_EQ(openError(), path("frames.jsonl") + " line 3: index 1 is a duplicate (also on line 2)");
}

TEST_F(ReaderErrors, DecreasingIndex) {
  makeSession(3);
  writeText(dir() / "frames.jsonl", okLine(0) + okLine(2) + okLine(1));
  EXPECT_EQ(openError(), path("frames.jsonl") + " line 3: index 1 comes after index 2 (line 2): indices must increase");
}

TEST_F(ReaderErrors, OkFrameWithoutFile) {
  makeSession(1);
  writeText(dir() / "frames.jsonl", okLine(0) + R"({"index": 1, "status": "ok"})" "\n");
  EXPECT_CONTAINS(lineWarning(2, 2u), path("frames.jsonl") + " line 2: status \"ok\" but no \"file\"");
  EXPECT_EQ(statusOf(1), "bad_metadata");
}

TEST_F(ReaderErrors, CutLastLineIsDroppedWithAWarning) {
  makeSession(3);
  writeText(dir() / "frames.jsonl", okLine(0) + okLine(1) + R"({"index": 2, "file": "frames/0000)");
  auto reader = SessionReader::open(dir(), {.checkImages = true});
  ASSERT_TRUE(reader) << reader.status().toString();
  EXPECT_EQ(reader->frames().size(), 2u);
  ASSERT_EQ(reader->warnings().size(), 1u);
  EXPECT_CONTAINS(reader->warnings()[0], path("frames.jsonl") + " line 3: cut short");
}

TEST_F(ReaderErrors, CutLineThatIsNotLastIsReportedAndSkipped) {
  makeSession(3);
  writeText(dir() / "frames.jsonl", okLine(0) + R"({"index": 1, "file": "fr)" "\n" + okLine(2));
  EXPECT_CONTAINS(lineWarning(2, 2u), path("frames.jsonl") + " line 2: not JSON");
}

TEST_F(ReaderErrors, CompleteLastLineWithoutNewlineIsKept) {
  makeSession(2);
  std::string lines = okLine(0) + okLine(1);
  lines.pop_back();
  writeText(dir() / "frames.jsonl", lines);
  auto reader = SessionReader::open(dir());
  ASSERT_TRUE(reader) << reader.status().toString();
  EXPECT_EQ(reader->frames().size(), 2u);
  EXPECT_TRUE(reader->warnings().empty());
}

TEST_F(ReaderErrors, UnknownStatusIsAWarning) {
  makeSession(1);
  writeText(dir() / "frames.jsonl", okLine(0) + R"({"index": 1, "status": "eaten"})" "\n" +
                                        R"({"index": 2, "status": "eaten"})" "\n");
  auto reader = SessionReader::open(dir());
  ASSERT_TRUE(reader) << reader.status().toString();
  ASSERT_EQ(reader->warnings().size(), 1u);
  EXPECT_CONTAINS(reader->warnings()[0], path("frames.jsonl") + " line 2: status \"eaten\" is not one this build knows");
  EXPECT_CONTAINS(reader->warnings()[0], "2 frames have it");
}

TEST_F(ReaderErrors, MissingImageWithCheckImages) {
  makeSession(5);
  fs::remove(dir() / "frames/000003.png");
  ASSERT_TRUE(SessionReader::open(dir()));  // not checked without checkImages
  StatusCode code{};
  std::string msg = openError({.checkImages = true}, &code);
  EXPECT_EQ(code, StatusCode::kNotFound);
  EXPECT_CONTAINS(msg, path("frames/000003.png") + ": no such file");
  EXPECT_CONTAINS(msg, path("frames.jsonl") + " line 4");
}

TEST_F(ReaderErrors, ImageSizeDiffers) {
  makeSession(3);
  ASSERT_TRUE(writePngGray(dir() / "frames/000001.png", cv::Mat(5, 8, CV_8UC1, cv::Scalar(1))));
  std::string msg = openError({.checkImages = true});
  EXPECT_CONTAINS(msg, path("frames/000001.png") + " (" + path("frames.jsonl") + " line 2): image is 8x5 but "
                       "session.json says 8x6");
}

TEST_F(ReaderErrors, BitDepthAbovePngs) {
  makeSession(4, R"({"format": "blurmatch.session/1",
                     "camera": {"width": 8, "height": 6, "pixel_format": "Mono12", "bit_depth": 12}})");
  std::string msg = openError({.checkImages = true});
  EXPECT_CONTAINS(msg, path("frames/000000.png"));
  EXPECT_CONTAINS(msg, "8-bit PNG but session.json says bit_depth 12");
}

TEST_F(ReaderErrors, LoadImageChecksOneFrame) {
  makeSession(4);
  ASSERT_TRUE(writePngGray(dir() / "frames/000003.png", cv::Mat(6, 9, CV_8UC1, cv::Scalar(1))));
  fs::remove(dir() / "frames/000002.png");
  auto reader = SessionReader::open(dir());
  ASSERT_TRUE(reader) << reader.status().toString();
  EXPECT_TRUE(reader->loadImage(reader->frames()[0]));
  auto missing = reader->loadImage(reader->frames()[2]);
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_CONTAINS(missing.status().message(), path("frames/000002.png"));
  EXPECT_CONTAINS(missing.status().message(), "line 3");
  auto wrongSize = reader->loadImage(reader->frames()[3]);
  ASSERT_FALSE(wrongSize);
  EXPECT_CONTAINS(wrongSize.status().message(), "image is 9x6 but session.json says 8x6");
}

TEST_F(ReaderErrors, ColourImage) {
  makeSession(1);
  // A 1x1 RGB PNG would need a colour writer; readPngInfo only looks at the
  // header, so patch the colour type byte of a grayscale file (CRC is not read).
  auto bytes = readFile(dir() / "frames/000000.png", 1 << 24);
  ASSERT_TRUE(bytes);
  std::string data = *bytes;
  data[25] = 2;  // colour type RGB
  writeText(dir() / "frames/000000.png", data);
  EXPECT_CONTAINS(openError({.checkImages = true}), "PNG has 3 channels; session frames must be grayscale");
}

TEST_F(ReaderErrors, TruthLineNotJson) {
  makeSession(2);
  writeText(dir() / "truth.jsonl", "{\"index\": 0, \"r_px\": 1, \"l_px\": 0, \"theta_rad\": 0, \"rvec\": [0,0,0], "
                                   "\"tvec\": [0,0,1]}\n{oops}\n");
  EXPECT_CONTAINS(openError(), path("truth.jsonl") + " line 2: not JSON: ");
}

TEST_F(ReaderErrors, TruthFieldMissing) {
  makeSession(1);
  writeText(dir() / "truth.jsonl", "{\"index\": 0, \"r_px\": 1, \"theta_rad\": 0, \"rvec\": [0,0,0], \"tvec\": [0,0,1]}\n");
  EXPECT_CONTAINS(openError(), path("truth.jsonl") + " line 1: l_px: missing");
}

TEST_F(ReaderErrors, TruthVectorOfWrongLength) {
  makeSession(1);
  writeText(dir() / "truth.jsonl",
            "{\"index\": 0, \"r_px\": 1, \"l_px\": 0, \"theta_rad\": 0, \"rvec\": [0,0], \"tvec\": [0,0,1]}\n");
  EXPECT_CONTAINS(openError(), path("truth.jsonl") + " line 1: rvec: expected an array of 3 numbers, got [0,0]");
}

TEST_F(ReaderErrors, TruthDuplicateIndex) {
  makeSession(2);
  std::string t = "{\"index\": 0, \"r_px\": 1, \"l_px\": 0, \"theta_rad\": 0, \"rvec\": [0,0,0], \"tvec\": [0,0,1]}\n";
  writeText(dir() / "truth.jsonl", t + t);
  EXPECT_EQ(openError(), path("truth.jsonl") + " line 2: index 0 is a duplicate (also on line 1)");
}

TEST_F(ReaderErrors, TruthCutLastLineIsDropped) {
  makeSession(2);
  writeText(dir() / "truth.jsonl",
            "{\"index\": 0, \"r_px\": 1, \"l_px\": 0, \"theta_rad\": 0, \"rvec\": [0,0,0], \"tvec\": [0,0,1]}\n"
            "{\"index\": 1, \"r_px\": 1, \"l_");
  auto reader = SessionReader::open(dir());
  ASSERT_TRUE(reader) << reader.status().toString();
  EXPECT_EQ(reader->truth().size(), 1u);
  ASSERT_EQ(reader->warnings().size(), 1u);
  EXPECT_CONTAINS(reader->warnings()[0], path("truth.jsonl") + " line 2: cut short");
}

TEST_F(ReaderErrors, ValuesBeyondTheBitDepthOfAnEightBitPngAreNamed) {
  // bit_depth 4 in session.json, 8-bit PNGs holding 100: data beyond the declared depth.
  std::string info = kInfo;
  info.replace(info.find("\"bit_depth\": 8"), 14, "\"bit_depth\": 4");
  makeSession(2, info);
  auto reader = SessionReader::open(dir());
  ASSERT_TRUE(reader) << reader.status().toString();
  std::optional<int64_t> beyond;
  auto image = reader->loadImage(reader->frames()[0], &beyond);
  ASSERT_FALSE(image);
  EXPECT_CONTAINS(image.status().message(), path("frames/000000.png") + " (" + path("frames.jsonl") +
                                                " line 1): holds values up to 100, beyond bit_depth 4 (max 15)");
  ASSERT_TRUE(beyond);
  EXPECT_EQ(*beyond, 100);
  EXPECT_EQ(statusForLoadError(image.status()), kBeyondBitDepthStatus);
  EXPECT_EQ(statusForLoadError(notFound("x.png: no such file")), "unreadable");
  // Within the depth: loaded, and nothing said.
  makeSession(1, kInfo);
  auto again = SessionReader::open(dir());
  ASSERT_TRUE(again);
  EXPECT_TRUE(again->loadImage(again->frames()[0], &beyond));
  EXPECT_FALSE(beyond);
}

TEST_F(ReaderErrors, AbsurdIntrinsicsAreLeftOutWithAWarningNamingTheField) {
  std::string info = kInfo;
  info.replace(info.find("\"fx\": 10.0"), 10, "\"fx\": 1e308");
  makeSession(1, info);
  auto reader = SessionReader::open(dir());
  ASSERT_TRUE(reader) << reader.status().toString();
  EXPECT_FALSE(reader->info().camera.intrinsics);
  ASSERT_FALSE(reader->warnings().empty());
  EXPECT_CONTAINS(reader->warnings()[0], path("session.json") + ": camera.fx: 1e+308 is out of range");
}

// Every line-ending convention: LF, CR LF and CR alone (a file from an old Mac
// tool), and a UTF-8 byte order mark at the start. CR-only frames.jsonl used to be
// one "cut" line: all 12 frames dropped with a warning, and `info` said valid.
std::string withEnding(std::string lines, const std::string& ending) {
  for (size_t at = lines.find('\n'); at != std::string::npos; at = lines.find('\n', at + ending.size()))
    lines.replace(at, 1, ending);
  return lines;
}

std::string truthLine(int index) {
  return "{\"index\": " + std::to_string(index) +
         ", \"r_px\": 1, \"l_px\": 0, \"theta_rad\": 0, \"rvec\": [0,0,0], \"tvec\": [0,0,1]}\n";
}

TEST_F(ReaderErrors, EveryLineEndingConventionIsReadWhole) {
  makeSession(12);
  std::string frames, truth;
  for (int i = 0; i < 12; ++i) frames += okLine(i), truth += truthLine(i);
  for (const std::string ending : {"\n", "\r\n", "\r"}) {
    for (const std::string bom : {"", "\xEF\xBB\xBF"}) {
      SCOPED_TRACE("line end " + std::to_string(ending.size()) + (bom.empty() ? "" : ", with a BOM"));
      writeText(dir() / "frames.jsonl", bom + withEnding(frames, ending));
      writeText(dir() / "truth.jsonl", bom + withEnding(truth, ending));
      auto reader = SessionReader::open(dir(), {.checkImages = true});
      ASSERT_TRUE(reader) << reader.status().toString();
      EXPECT_EQ(reader->frames().size(), 12u);
      EXPECT_EQ(reader->truth().size(), 12u);
      EXPECT_TRUE(reader->warnings().empty()) << reader->warnings()[0];
      EXPECT_EQ(reader->badLineCount(), 0);
    }
  }
  // Mixed in one file, and a CR-only file's lines are counted as lines.
  writeText(dir() / "frames.jsonl", okLine(0) + withEnding(okLine(1), "\r") + withEnding(okLine(2), "\r\n") +
                                        withEnding("{\"index\": 3, \"status\": \"ok\"}\n", "\r"));
  EXPECT_CONTAINS(lineWarning(4, 4u), path("frames.jsonl") + " line 4: status \"ok\" but no \"file\"");
}

TEST_F(ReaderErrors, ACrOnlyTruthFileIsStrictLineByLine) {
  makeSession(3);
  writeText(dir() / "truth.jsonl", withEnding(truthLine(0) + truthLine(1) + "{\"index\": 2}\n", "\r"));
  EXPECT_CONTAINS(openError(), path("truth.jsonl") + " line 3: r_px: missing");
}

// A 4 MiB line of 1.4 million `{}` (the quadratic case of the old parser): a bad
// line, named, at once; the frames around it are read.
TEST_F(ReaderErrors, ALineOfMillionsOfEmptyObjectsCostsOnlyItsFrame) {
  makeSession(3);
  std::string objects;
  while (objects.size() + 3 < limits::kJsonLineBytes - 100) objects += "{},";
  objects.pop_back();
  writeText(dir() / "frames.jsonl",
            okLine(0) + R"({"index": 1, "file": "frames/000001.png", "extra": [)" + objects + "]}\n" + okLine(2));
  const std::string warning = lineWarning(2, 2u);
  EXPECT_CONTAINS(warning, "its JSON values would take more than");
  EXPECT_CONTAINS(warning, "the frame on this line is not used");
}

// Bad lines cost their text, not a message each: a file of 200,000 of them keeps
// the first 1000 messages and counts the rest.
TEST_F(ReaderErrors, ManyBadLinesAreCountedNotAllListed) {
  makeSession(1);
  std::string lines = okLine(0);
  for (int i = 0; i < 200'000; ++i) lines += "x\n";
  writeText(dir() / "frames.jsonl", lines);
  auto reader = SessionReader::open(dir());
  ASSERT_TRUE(reader) << reader.status().toString();
  EXPECT_EQ(reader->frames().size(), 1u);
  EXPECT_EQ(reader->badLineCount(), 200'000);
  ASSERT_EQ(reader->warnings().size(), 1001u);
  EXPECT_CONTAINS(reader->warnings()[0], path("frames.jsonl") + " line 2: not JSON");
  EXPECT_EQ(reader->warnings().back(),
            path("frames.jsonl") + ": 199000 more lines whose frames are not used (the first 1000 are listed)");
  // And unknown status words: the first 20 named, the others counted.
  lines.clear();
  for (int i = 0; i < 5000; ++i) lines += "{\"index\": " + std::to_string(i) + ", \"status\": \"w" + std::to_string(i) + "\"}\n";
  writeText(dir() / "frames.jsonl", lines);
  reader = SessionReader::open(dir());
  ASSERT_TRUE(reader) << reader.status().toString();
  EXPECT_EQ(reader->frames().size(), 5000u);
  ASSERT_EQ(reader->warnings().size(), 21u);
  EXPECT_CONTAINS(reader->warnings().back(), ": 4980 more frames with status words this build does not know");
}

// What frames keep beyond their known fields is bounded by the file's size (4
// bytes of memory a byte, and 1 MiB): a line past it costs its frame, and the
// lines after it that keep little are still read.
TEST_F(ReaderErrors, TheUnknownFieldsFramesKeepAreBoundedByTheFilesSize) {
  makeSession(3);
  std::string arrays;
  for (int i = 0; i < 200'000; ++i) arrays += "0,";
  arrays.pop_back();
  // 200,000 numbers kept: 3.2 MB of memory for 400 kB of text.
  writeText(dir() / "frames.jsonl", okLine(0) + R"({"index": 1, "file": "frames/000001.png", "status": "ok", "kept": [)" + arrays +
                                        "]}\n" + okLine(2));
  const std::string warning = lineWarning(2, 2u);
  EXPECT_CONTAINS(warning, "its unknown fields would take more than 2 MiB of memory with those of the lines before it");
  // Within the bound they are kept, and written back as they were.
  writeText(dir() / "frames.jsonl", okLine(0) + R"({"index": 1, "file": "frames/000001.png", "status": "ok", "kept": [[], {"a": "b"}]})" "\n");
  auto reader = SessionReader::open(dir());
  ASSERT_TRUE(reader) << reader.status().toString();
  ASSERT_EQ(reader->frames().size(), 2u);
  EXPECT_EQ(reader->frames()[1].extra["kept"], nlohmann::json::parse(R"([[], {"a": "b"}])"));
}

}  // namespace
}  // namespace blurmatch::session

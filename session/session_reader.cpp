// SessionReader: reads and validates a session folder.
#include "session/session.h"

#include <algorithm>
#include <functional>
#include <map>

#include <opencv2/core.hpp>
#include <string>
#include <system_error>

#include "config/failpoint.h"
#include "config/files.h"
#include "config/output_guard.h"
#include "config/limits.h"
#include "config/strict_parse.h"
#include "config/log.h"
#include "session/session_json_util.h"

namespace blurmatch::session {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// The lines of frames.jsonl that cost their frame: the first kListedBadLines
// are kept with their message (each becomes a warning), the others only counted,
// so that a file of a hundred million bad lines costs no more than its text.
constexpr size_t kListedBadLines = 1000;
// The unknown status words named one by one in the warnings (the others counted).
constexpr size_t kListedStatusWords = 20;

struct BadLines {
  std::vector<Status> listed;  // in line order
  int64_t count = 0;
  void add(Status status) {
    if (listed.size() < kListedBadLines) listed.push_back(std::move(status));
    ++count;
  }
};

// The end of the line that starts at `pos`: the first LF, CR LF or CR (every
// line-ending convention: a JSON value holds a CR only as whitespace, never
// inside a string), or the text's end. Sets `next` to where the next line starts.
size_t lineEnd(std::string_view text, size_t pos, size_t& next) {
  for (size_t i = pos; i < text.size(); ++i) {
    const char c = text[i];
    if (c == '\n') {
      next = i + 1;
      return i;
    }
    if (c == '\r') {
      next = i + 1 < text.size() && text[i + 1] == '\n' ? i + 2 : i + 1;
      return i;
    }
  }
  next = text.size();
  return text.size();
}

// Reads a JSON Lines file line by line, each object handed to `onLine` (line
// number, value) as it is parsed and then dropped, so the file's text is the only
// thing held whole. Lines end in LF, CR LF or CR (a file may use any; a UTF-8
// byte order mark at its start is skipped); blank lines are skipped. A last line
// without its line end that does not parse is a writer killed mid-line: it is
// dropped and a warning is added. Any other line that does not parse (or is not
// an object, or is longer than limits::kJsonLineBytes) goes to `bad` with its
// error "<path> line N: ..." when `bad` is given, and is the error of the whole
// file when it is not. The values of all lines together are bounded by one
// JsonBudget for the file (their records keep unknown fields): a line that would
// go past it is a bad line.
Status readJsonLines(const fs::path& path, std::vector<std::string>& warnings, BadLines* bad,
                     const std::function<Status(int, json&)>& onLine) {
  BM_ASSIGN_OR_RETURN(std::string content, readFile(path, limits::kJsonLinesBytes));
  std::string_view text(content);
  if (text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);
  JsonBudget budget = JsonBudget::forText(text.size());
  size_t pos = 0;
  int number = 0;
  while (pos < text.size()) {
    size_t next = 0;
    const size_t end = lineEnd(text, pos, next);
    const bool terminated = end < text.size();
    std::string_view line = text.substr(pos, end - pos);
    pos = next;
    ++number;
    if (line.find_first_not_of(" \t") == std::string_view::npos) continue;
    std::string where = path.string() + " line " + std::to_string(number);
    Status problem = Status::ok();
    json value;
    if (line.size() > limits::kJsonLineBytes) {
      problem = invalidArgument(where + ": " + std::to_string(line.size()) + " bytes long; a line is at most " +
                                std::to_string(limits::kJsonLineBytes) + " (docs/input-limits.md)");
    } else {
      // The line takes from the file's budget only when it is used.
      JsonBudget lineBudget = budget;
      auto parsed = parseJsonStrict(line, where, &lineBudget);
      if (parsed) budget = lineBudget;
      if (!parsed) {
        if (!terminated && line.find('\0') == std::string_view::npos &&
            parsed.status().message().find(": not JSON: ") != std::string::npos) {
          warnings.push_back(where + ": cut short (no line end and not JSON), dropped: the writer was "
                             "probably stopped in the middle of this line");
          BM_LOG(Session, Info) << warnings.back();
          break;
        }
        // The line was parsed on its own: nlohmann's "line 1" would mislead.
        std::string message = parsed.status().message();
        if (size_t at = message.find("at line 1, column "); at != std::string::npos) message.replace(at, 18, "at column ");
        problem = invalidArgument(message);
      } else if (!parsed->is_object()) {
        problem = invalidArgument(where + ": expected a JSON object, got " + briefJson(*parsed));
      } else {
        value = std::move(*parsed);
      }
    }
    if (!problem) {
      if (!bad) return problem;
      bad->add(problem);
      continue;
    }
    BM_RETURN_IF_ERROR(onLine(number, value));
  }
  return Status::ok();
}

// The status words blurmatch's writers use (the spec lists ok, incomplete,
// missing, timeout and leaves the list open; the recorder adds the others).
constexpr const char* kKnownStatus[] = {"ok",    "incomplete",    "missing", "timeout",
                                        "dropped", "size_mismatch", "error",   kBadMetadataStatus};

bool knownStatus(const std::string& s) {
  for (const char* k : kKnownStatus)
    if (s == k) return true;
  return false;
}

std::string knownStatusList() {
  std::string out;
  for (const char* k : kKnownStatus) out += (out.empty() ? "" : ", ") + std::string(k);
  return out;
}

std::string describeSize(int w, int h) { return std::to_string(w) + "x" + std::to_string(h); }

// Checks a PNG header against session.json. `where` names the file (and line).
Status checkPngAgainstInfo(const PngInfo& png, const CameraInfo& cam, const std::string& where) {
  // A Bayer mosaic is one channel, as a mono frame; RGB8 is three.
  const bool rgb = cam.pixelFormat == "RGB8";
  if (rgb && (png.channels != 3 || png.bitDepth != 8))
    return invalidArgument(where + ": PNG has " + std::to_string(png.channels) + " channels of " +
                           std::to_string(png.bitDepth) + " bits; an RGB8 session's frames are 8-bit RGB");
  if (!rgb && png.channels != 1)
    return invalidArgument(where + ": PNG has " + std::to_string(png.channels) +
                           " channels; session frames must be grayscale" +
                           (isColour(cam) ? " (a Bayer frame is the raw mosaic, one channel)" : ""));
  if (png.width != cam.width || png.height != cam.height)
    return invalidArgument(where + ": image is " + describeSize(png.width, png.height) + " but session.json says " +
                           describeSize(cam.width, cam.height));
  if (cam.bitDepth > png.bitDepth)
    return invalidArgument(where + ": " + std::to_string(png.bitDepth) + "-bit PNG but session.json says bit_depth " +
                           std::to_string(cam.bitDepth));
  return Status::ok();
}

}  // namespace

Expected<SessionReader> SessionReader::open(const fs::path& dir, const ReadOptions& options) {
  std::error_code ec;
  if (!fs::exists(dir, ec)) return notFound(dir.string() + ": no such folder");
  if (!fs::is_directory(dir, ec))
    return invalidArgument(dir.string() + ": not a folder (a session is a folder holding session.json)");

  SessionReader reader;
  reader.dir_ = dir;
  output_guard::addInput(dir);  // no output of this run goes into it

  // session.json
  const fs::path infoPath = dir / "session.json";
  if (!fs::exists(infoPath, ec)) return notFound(infoPath.string() + ": missing: not a session folder");
  BM_ASSIGN_OR_RETURN(std::string infoText, readFile(infoPath, limits::kSessionJsonBytes));
  BM_ASSIGN_OR_RETURN(json infoJson, parseJsonStrict(infoText, infoPath.string()));
  BM_ASSIGN_OR_RETURN(reader.info_, sessionInfoFromJson(infoJson, infoPath.string()));
  if (!options.colour) BM_RETURN_IF_ERROR(refuseColourForEstimation(reader.info_, infoPath.string()));
  // null or false: complete (an outside writer may say so explicitly).
  if (infoJson.is_object() && infoJson.contains(kIncompleteKey) && !infoJson.at(kIncompleteKey).is_null() &&
      infoJson.at(kIncompleteKey) != false) {
    const json& mark = infoJson.at(kIncompleteKey);
    reader.incomplete_ = mark.is_string() ? mark.get<std::string>() : std::string("marked incomplete");
    if (reader.incomplete_->empty()) reader.incomplete_ = "marked incomplete";
    reader.warnings_.push_back(infoPath.string() + ": the session is incomplete: " + *reader.incomplete_ +
                               " (its writer did not finish; frames may be missing)");
    BM_LOG(Session, Info) << reader.warnings_.back();
  }
  reader.info_.extra.erase(kIncompleteKey);
  for (const std::string& refused : reader.info_.refused) {
    reader.warnings_.push_back(refused);
    BM_LOG(Session, Info) << refused;
  }

  // frames.jsonl: required, even for a session without frames.
  const fs::path framesPath = dir / "frames.jsonl";
  if (!fs::exists(framesPath, ec))
    return notFound(framesPath.string() + ": missing (a session without frames still has an empty frames.jsonl)");
  BadLines badLines;
  // One bad line costs its frame, not the session: a line that parses but holds
  // bad values keeps its index (when that much is readable) and gets the status
  // bad_metadata; a line that does not parse at all is only reported.
  std::map<std::string, std::pair<int, int>> unknownStatus;  // word -> (count, first line), the first few words
  int64_t otherStatusFrames = 0;                              // frames with a word beyond those
  // What the frames keep beyond their known fields is bounded by the file's size.
  std::error_code sizeError;
  const auto framesBytes = fs::file_size(framesPath, sizeError);
  JsonBudget kept(static_cast<int64_t>(sizeError ? 0 : framesBytes) * limits::kJsonLinesKeptPerByte +
                  limits::kJsonMemoryFloorBytes);
  BM_RETURN_IF_ERROR(readJsonLines(framesPath, reader.warnings_, &badLines, [&](int number, json& value) -> Status {
    std::string where = framesPath.string() + " line " + std::to_string(number);
    auto parsed = frameFromJson(value, where);
    FrameRecord frame;
    bool bad = false;
    if (parsed) {
      frame = std::move(*parsed);
    } else {
      bad = true;
      const json* index = value.contains("index") ? &value.at("index") : nullptr;
      if (!index || !index->is_number_integer() || index->get<int64_t>() < 0) {
        badLines.add(parsed.status());
        return Status::ok();
      }
      frame.index = index->get<int64_t>();
      frame.status = kBadMetadataStatus;
      frame.extra["message"] = parsed.status().message();
    }
    if (!kept.take(jsonMemoryBytes(frame.extra))) {
      badLines.add(invalidArgument(where + ": its unknown fields would take more than " +
                                   std::to_string((framesBytes * limits::kJsonLinesKeptPerByte +
                                                   limits::kJsonMemoryFloorBytes) >> 20) +
                                   " MiB of memory with those of the lines before it (at most " +
                                   std::to_string(limits::kJsonLinesKeptPerByte) +
                                   " bytes a byte of frames.jsonl, and 1 MiB more: docs/input-limits.md)"));
      return Status::ok();
    }
    if (bad) badLines.add(parsed.status());
    if (!reader.frames_.empty()) {
      const FrameRecord& prev = reader.frames_.back();
      if (frame.index == prev.index)
        return invalidArgument(where + ": index " + std::to_string(frame.index) + " is a duplicate (also on line " +
                               std::to_string(reader.frameLines_.back()) + ")");
      if (frame.index < prev.index)
        return invalidArgument(where + ": index " + std::to_string(frame.index) + " comes after index " +
                               std::to_string(prev.index) + " (line " + std::to_string(reader.frameLines_.back()) +
                               "): indices must increase");
    }
    if (!knownStatus(frame.status)) {
      auto it = unknownStatus.find(frame.status);
      if (it == unknownStatus.end() && unknownStatus.size() >= kListedStatusWords) {
        ++otherStatusFrames;
      } else {
        auto& entry = unknownStatus[frame.status];
        if (entry.first++ == 0) entry.second = number;
      }
    }
    reader.frames_.push_back(std::move(frame));
    reader.frameLines_.push_back(number);
    return Status::ok();
  }));
  for (const Status& bad : badLines.listed) {
    reader.warnings_.push_back(bad.message() + "; the frame on this line is not used");
    BM_LOG(Session, Info) << reader.warnings_.back();
  }
  reader.badLines_ = badLines.count;
  if (badLines.count > static_cast<int64_t>(badLines.listed.size())) {
    reader.warnings_.push_back(framesPath.string() + ": " + std::to_string(badLines.count - badLines.listed.size()) +
                               " more lines whose frames are not used (the first " +
                               std::to_string(badLines.listed.size()) + " are listed)");
    BM_LOG(Session, Info) << reader.warnings_.back();
  }
  for (const auto& [word, entry] : unknownStatus) {
    reader.warnings_.push_back(framesPath.string() + " line " + std::to_string(entry.second) + ": status \"" + word +
                               "\" is not one this build knows (" + knownStatusList() + ")" +
                               (entry.first > 1 ? "; " + std::to_string(entry.first) + " frames have it" : "") +
                               "; such frames are not used");
    BM_LOG(Session, Info) << reader.warnings_.back();
  }
  if (otherStatusFrames > 0) {
    reader.warnings_.push_back(framesPath.string() + ": " + std::to_string(otherStatusFrames) +
                               " more frames with status words this build does not know (the first " +
                               std::to_string(kListedStatusWords) + " words are listed); such frames are not used");
    BM_LOG(Session, Info) << reader.warnings_.back();
  }

  // truth.jsonl: optional.
  const fs::path truthPath = dir / "truth.jsonl";
  if (fs::exists(truthPath, ec)) {
    reader.hasTruth_ = true;
    int previousLine = 0;
    BM_RETURN_IF_ERROR(readJsonLines(truthPath, reader.warnings_, nullptr, [&](int number, json& value) -> Status {
      std::string where = truthPath.string() + " line " + std::to_string(number);
      BM_ASSIGN_OR_RETURN(TruthRecord truth, truthFromJson(value, where));
      if (!reader.truth_.empty()) {
        int64_t prev = reader.truth_.back().index;
        if (truth.index == prev)
          return invalidArgument(where + ": index " + std::to_string(truth.index) + " is a duplicate (also on line " +
                                 std::to_string(previousLine) + ")");
        if (truth.index < prev)
          return invalidArgument(where + ": index " + std::to_string(truth.index) + " comes after index " +
                                 std::to_string(prev) + " (line " + std::to_string(previousLine) +
                                 "): indices must increase");
      }
      previousLine = number;
      reader.truth_.push_back(std::move(truth));
      return Status::ok();
    }));
    int64_t orphans = 0;
    for (const TruthRecord& t : reader.truth_) {
      auto it = std::lower_bound(reader.frames_.begin(), reader.frames_.end(), t.index,
                                 [](const FrameRecord& f, int64_t i) { return f.index < i; });
      if (it == reader.frames_.end() || it->index != t.index) ++orphans;
    }
    if (orphans > 0) {
      reader.warnings_.push_back(truthPath.string() + ": " + std::to_string(orphans) +
                                 " line(s) for frames that frames.jsonl does not list");
      BM_LOG(Session, Info) << reader.warnings_.back();
    }
  }

  if (options.checkImages) {
    // Every frame decoded completely (CRC, size, bit depth and values against session.json).
    for (const FrameRecord& frame : reader.frames_) {
      if (!frame.file) continue;
      BM_RETURN_IF_ERROR(reader.loadImage(frame).status());
    }
  }
  BM_LOG(Session, Debug) << dir.string() << ": " << reader.frames_.size() << " frames, "
                         << (reader.hasTruth_ ? "with" : "without") << " truth";
  return reader;
}

const TruthRecord* SessionReader::truthFor(int64_t index) const {
  auto it = std::lower_bound(truth_.begin(), truth_.end(), index,
                             [](const TruthRecord& t, int64_t i) { return t.index < i; });
  return it != truth_.end() && it->index == index ? &*it : nullptr;
}

// An exception while decoding (an allocation that fails) is this frame's
// status, naming it: the verb goes on with the next frame.
std::string statusForLoadError(const Status& loadError) {
  return loadError.message().find(kBeyondBitDepthText) != std::string::npos ? kBeyondBitDepthStatus : "unreadable";
}

Expected<cv::Mat> SessionReader::loadImage(const FrameRecord& frame, std::optional<int64_t>* beyondDepthMax) const {
  if (beyondDepthMax) beyondDepthMax->reset();
  const std::string context = (dir_ / "frames.jsonl").string() + ": frame " + std::to_string(frame.index) +
                              (frame.file ? " (" + *frame.file + ")" : std::string());
  return statusFromExceptions(context, [&]() -> Expected<cv::Mat> {
    failpoint("session.load_image");
    return loadImageUnguarded(frame, beyondDepthMax);
  });
}

Expected<cv::Mat> SessionReader::loadImageUnguarded(const FrameRecord& frame,
                                                    std::optional<int64_t>* beyondDepthMax) const {
  if (!frame.file)
    return invalidArgument("frame " + std::to_string(frame.index) + " has no image (status \"" + frame.status + "\")");
  std::string listedAt;
  auto it = std::lower_bound(frames_.begin(), frames_.end(), frame.index,
                             [](const FrameRecord& f, int64_t i) { return f.index < i; });
  if (it != frames_.end() && it->index == frame.index && it->file == frame.file)
    listedAt = " (" + (dir_ / "frames.jsonl").string() + " line " +
               std::to_string(frameLines_[static_cast<size_t>(it - frames_.begin())]) + ")";
  auto resolved = resolveInside(dir_, *frame.file,
                                listedAt.empty() ? "frame " + std::to_string(frame.index) : listedAt.substr(2, listedAt.size() - 3));
  if (!resolved) return resolved.status();
  const fs::path& path = *resolved;
  auto png = readPngInfo(path);
  if (!png) return Status(png.status().code(), png.status().message() + listedAt);
  BM_RETURN_IF_ERROR(checkPngAgainstInfo(*png, info_.camera, path.string() + listedAt));
  auto image = info_.camera.pixelFormat == "RGB8" ? readPngBgr(path) : readPngGray(path);
  if (!image) return Status(image.status().code(), image.status().message() + listedAt);
  // A PNG holds bit_depth significant bits (values unscaled), in 8 bits as in 16:
  // anything above is not this camera's data.
  if (info_.camera.bitDepth < (image->depth() == CV_16U ? 16 : 8)) {
    double maxValue = 0;
    cv::minMaxLoc(image->reshape(1), nullptr, &maxValue);
    const int64_t fullScale = (int64_t{1} << info_.camera.bitDepth) - 1;
    if (maxValue > double(fullScale)) {
      if (beyondDepthMax) *beyondDepthMax = static_cast<int64_t>(maxValue);
      return invalidArgument(path.string() + listedAt + ": holds values up to " +
                             std::to_string(static_cast<int64_t>(maxValue)) + kBeyondBitDepthText +
                             std::to_string(info_.camera.bitDepth) + " (max " + std::to_string(fullScale) +
                             ") of session.json");
    }
  }
  return image;
}

}  // namespace blurmatch::session

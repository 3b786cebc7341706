// The session folder of docs/session-format.md (version 1): what one
// capture run records and what every offline command reads.
//
//   <session>/session.json   the whole session (camera, marker, source)
//   <session>/frames.jsonl   one JSON object a line, one line a frame
//   <session>/frames/        one PNG a frame
//   <session>/truth.jsonl    ground truth (simulated sessions only)
//
// Readers validate precisely and tolerate unknown fields (kept in `extra` and
// written back unchanged). Writers never leave a half-written file: session.json
// is written by write-then-rename, and a frame's line is appended and flushed
// only after its image is complete, so a session killed at any moment reads up
// to its last complete frame.
#pragma once

#include <array>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core/mat.hpp>

#include "config/status.h"

namespace blurmatch::session {

inline constexpr const char* kFormat = "blurmatch.session/1";

// session.json's mark of a session whose writer has not finished: present (with
// the reason, a string) from the moment the folder is created until the writer's
// close(); a killed, crashed or failed writer leaves it, and readers say so.
inline constexpr const char* kIncompleteKey = "incomplete";

// The status the reader gives a frame whose frames.jsonl line holds an index but
// bad values (its other fields are not used; the reason is in extra["message"]).
inline constexpr const char* kBadMetadataStatus = "bad_metadata";

// The status a verb gives a frame whose PNG holds values above 2^bit_depth - 1
// (SessionReader::loadImage says so with kBeyondBitDepthText in its message):
// data beyond the declared depth is not this camera's, and no fit of it means anything.
inline constexpr const char* kBeyondBitDepthStatus = "beyond_bit_depth";
inline constexpr const char* kBeyondBitDepthText = ", beyond bit_depth ";
// The status for a frame whose image did not load: kBeyondBitDepthStatus or "unreadable".
std::string statusForLoadError(const Status& loadError);

// Pinhole intrinsics in pixels (pixel centres at integer coordinates) and
// OpenCV's distortion (k1, k2, p1, p2, k3).
struct Intrinsics {
  double fx = 0, fy = 0, cx = 0, cy = 0;
  std::array<double, 5> distortion{};  // all zeros: none known
};

struct CameraInfo {
  int width = 0;
  int height = 0;
  std::string pixelFormat = "Mono8";
  int bitDepth = 8;  // significant bits; values stored unscaled
  std::optional<Intrinsics> intrinsics;  // absent: uncalibrated camera (no pose)
  nlohmann::json extra = nlohmann::json::object();  // fields this version does not know
};

struct MarkerInfo {
  std::optional<double> sizeM;  // side of the black body, metres
  std::optional<int> id;        // expected ID; absent: taken from detection
  nlohmann::json extra = nlohmann::json::object();
};

struct SessionInfo {
  std::string format = kFormat;
  std::string source;  // "aravis:<device id>", "hw_sim:<scene>", ...
  CameraInfo camera;
  std::optional<MarkerInfo> marker;
  nlohmann::json extra = nlohmann::json::object();  // e.g. "stream_stats", "rig"
  // Values session.json gives that no camera or marker can have (config/validators.h:
  // intrinsics, a marker's size), each naming the file and field; the reader
  // leaves them out (the PSF is estimated, the pose is not) and says so in
  // warnings(); `info` counts the session as not valid. Not written back.
  std::vector<std::string> refused;
};

struct FrameRecord {
  int64_t index = 0;
  std::optional<std::string> file;  // relative to the session folder; absent when missing
  std::optional<int64_t> timestampNs;
  std::optional<double> exposureUs;
  std::optional<double> gainDb;
  std::optional<int64_t> triggerIndex;
  std::string status = "ok";  // ok, incomplete, missing, timeout, ...
  nlohmann::json extra = nlohmann::json::object();
};

struct TruthRecord {
  int64_t index = 0;
  double rPx = 0, lPx = 0, thetaRad = 0;
  std::array<double, 3> rvec{}, tvec{};
  nlohmann::json effects = nlohmann::json::object();  // {"name": {params}}; {} for none
  std::optional<double> exposureUs;
  nlohmann::json extra = nlohmann::json::object();
};

// JSON conversion, exactly the keys of the spec; unknown keys go to `extra` and
// come back out of toJson(). A key whose value is null counts as absent. The
// parsers return InvalidArgument naming `where` (e.g. "frames.jsonl line 17")
// and the field: "<where>: camera.width: expected a positive integer, got \"abc\"".
// sessionInfoFromJson returns Unsupported for a format other than kFormat, and
// InvalidArgument for partial intrinsics (fx given, cy not: names the missing key)
// or a non-zero distortion without intrinsics. frameFromJson rejects status "ok"
// without "file".
nlohmann::json toJson(const SessionInfo& info);
nlohmann::json toJson(const FrameRecord& frame);
nlohmann::json toJson(const TruthRecord& truth);
Expected<SessionInfo> sessionInfoFromJson(const nlohmann::json& j, const std::string& where);
Expected<FrameRecord> frameFromJson(const nlohmann::json& j, const std::string& where);
Expected<TruthRecord> truthFromJson(const nlohmann::json& j, const std::string& where);

// blurmatch's name for frame i: "frames/%06d.png".
std::string frameFileName(int64_t index);

struct ReadOptions {
  // Also open every frame's PNG header and check size and bit depth (slower;
  // `blurmatch info` does it). Without it images are checked when loaded.
  bool checkImages = false;
  // Read a colour session (a Bayer mosaic or RGB8: docs/session-format.md,
  // "Colour cameras"). Off by default: the estimating verbs open sessions with
  // the defaults, and a colour session is then Unsupported (kColourRefusal), so
  // that no mosaic is ever estimated as if it were grey. `info` sets it.
  bool colour = false;
};

// What a reader without ReadOptions::colour says of a colour session.
inline constexpr const char* kColourRefusal =
    "colour sessions: `estimate` reads a Bayer mosaic (each channel from its own sites); this verb is monochrome "
    "only in this build";
// True for a Bayer or RGB8 camera.pixel_format.
bool isColour(const CameraInfo& camera);
// Unsupported "<where>: camera.pixel_format \"BayerRG8\": <kColourRefusal>" for a
// colour session, Ok otherwise: for a verb that estimates frames it did not read
// through SessionReader (`run` captures them).
Status refuseColourForEstimation(const SessionInfo& info, const std::string& where);

class SessionReader {
 public:
  // Reads and validates session.json, frames.jsonl (required, may be empty) and
  // truth.jsonl (if present). Errors name the file (its full path) and the line or
  // field:
  //   NotFound        "<dir>: no such folder", "<dir>/session.json: missing: not a
  //                   session folder", "<dir>/frames.jsonl: missing (...)", and with
  //                   checkImages "<dir>/frames/000003.png: no such file (<dir>/frames.jsonl line 4)"
  //   Unsupported     "<dir>/session.json: format \"blurmatch.session/9\" is not known
  //                   (this build reads blurmatch.session/1)"
  //   InvalidArgument "<dir>/frames.jsonl line 17: not JSON: ...", wrong types, a
  //                   duplicate or decreasing index, status "ok" without a file, and
  //                   with checkImages a PNG whose size differs from session.json, whose
  //                   bit depth is below bit_depth, or which is not grayscale
  //   IoError         a file that exists but cannot be read
  // A last line cut short (no newline, not JSON: a writer killed mid-line) is
  // dropped and reported in warnings(), not an error. Neither is one bad line of
  // frames.jsonl: a line with a readable index and bad values becomes a frame with
  // status kBadMetadataStatus, a line that is not a JSON object is skipped, and
  // each is reported in warnings() (session.json and truth.jsonl stay strict).
  // Every path is bounded (docs/input-limits.md): files by size, JSON by nesting,
  // and a frame's file must resolve inside `dir` (no "..", no absolute path, no
  // link out of the folder) and be a regular file.
  static Expected<SessionReader> open(const std::filesystem::path& dir, const ReadOptions& options = {});

  const std::filesystem::path& dir() const { return dir_; }
  const SessionInfo& info() const { return info_; }
  const std::vector<FrameRecord>& frames() const { return frames_; }
  // Ground truth by frame index order as in the file; empty if no truth.jsonl.
  const std::vector<TruthRecord>& truth() const { return truth_; }
  bool hasTruth() const { return hasTruth_; }
  // The reason session.json gives when its writer did not finish (kIncompleteKey), if any.
  const std::optional<std::string>& incomplete() const { return incomplete_; }
  // Truth for frame `index`, or nullptr.
  const TruthRecord* truthFor(int64_t index) const;
  // Non-fatal findings (a cut last line, unknown status words, truth lines for
  // frames not listed), each naming its file and line. Logged at info only: the
  // caller decides whether to show them (`blurmatch info` prints them).
  const std::vector<std::string>& warnings() const { return warnings_; }
  // The lines of frames.jsonl whose frame is not used (not JSON, or bad values):
  // each has a warning, up to the first 1000; one more warning counts the rest.
  int64_t badLineCount() const { return badLines_; }

  // Loads a frame's image (CV_8UC1 or CV_16UC1; an RGB8 session's CV_8UC3, in
  // OpenCV's BGR order) and checks it against session.json: size equal,
  // bit_depth not above the PNG's, grayscale (three channels for RGB8). NotFound
  // naming the file (and its frames.jsonl line) if it is missing; InvalidArgument
  // if the check fails or the frame has no file (status missing). An exception
  // while decoding (out of memory) is an internal error naming the frame.
  // A PNG holding values above 2^bit_depth - 1 (data beyond the declared depth,
  // in an 8-bit PNG as in a 16-bit one) is InvalidArgument too: "<file>: holds
  // values up to 162, beyond bit_depth 4 (max 15)"; `beyondDepthMax`, when given,
  // is then set to the largest value (and reset otherwise).
  Expected<cv::Mat> loadImage(const FrameRecord& frame, std::optional<int64_t>* beyondDepthMax = nullptr) const;

 private:
  Expected<cv::Mat> loadImageUnguarded(const FrameRecord& frame, std::optional<int64_t>* beyondDepthMax) const;
  std::filesystem::path dir_;
  SessionInfo info_;
  std::vector<FrameRecord> frames_;
  std::vector<int> frameLines_;  // frames_[i] is on line frameLines_[i] of frames.jsonl
  std::vector<TruthRecord> truth_;
  bool hasTruth_ = false;
  std::optional<std::string> incomplete_;
  std::vector<std::string> warnings_;
  int64_t badLines_ = 0;
};

struct WriteOptions {
  bool overwrite = false;     // false: an existing non-empty folder is an error
  int pngCompression = 1;     // zlib level for frames
  bool syncEachFrame = false; // fsync every image and line (power-cut safe, slower)
};

class SessionWriter {
 public:
  // Creates `dir` (and frames/) and an empty frames.jsonl, then writes
  // session.json atomically, so the folder is a valid session from then on;
  // session.json carries kIncompleteKey until close().
  // InvalidArgument if `info` would not read back (e.g. width 0) or if `dir`
  // exists and is not empty; with options.overwrite the old session's files
  // (session.json, frames.jsonl, truth.jsonl, frames/) are removed, others kept.
  // IoError naming the path if a folder or file cannot be created.
  static Expected<std::unique_ptr<SessionWriter>> create(const std::filesystem::path& dir, const SessionInfo& info,
                                                         const WriteOptions& options = {});
  ~SessionWriter();
  SessionWriter(const SessionWriter&) = delete;
  SessionWriter& operator=(const SessionWriter&) = delete;

  // Writes the image (if given) to frames/%06d.png completely, then appends the
  // frame's line to frames.jsonl and flushes it. If `image` is null the record is
  // written as it is (a missing frame: no file). Sets record.file if unset.
  // InvalidArgument (nothing written) if the index is not above the previous
  // frame's, the image differs from session.json's size, is 8-bit where bit_depth
  // is above 8, or is not CV_8UC1/CV_16UC1 (CV_8UC3 BGR, and only it, for an
  // RGB8 session), or the record would not read back.
  // IoError naming the file if a write fails (disk full): frames.jsonl is then cut
  // back to its last complete line and the frame's image removed. An exception
  // while writing (out of memory) is an internal error naming the frame, nothing
  // of it listed.
  Status writeFrame(FrameRecord record, const cv::Mat* image);
  // Appends one line to truth.jsonl (created on first use) and flushes it.
  // InvalidArgument if the index is not above the previous truth line's or a
  // value is not finite; IoError as writeFrame.
  Status writeTruth(const TruthRecord& truth);
  // Rewrites session.json atomically (e.g. stream statistics at the end).
  // InvalidArgument if `info` is invalid or changes the camera size or bit depth
  // after frames were written.
  Status updateInfo(const SessionInfo& info);
  const SessionInfo& info() const { return info_; }
  const std::filesystem::path& dir() const { return dir_; }
  int64_t framesWritten() const { return framesWritten_; }
  // The writer finished: flushes, fsyncs and closes frames.jsonl and
  // truth.jsonl, then rewrites session.json without kIncompleteKey. IoError naming
  // the file on failure (the mark then stays). Writes after close() are an error.
  Status close();
  // The writer stops without finishing (the work failed): closes the files as
  // close() does and leaves session.json marked incomplete with `reason`. The
  // destructor of a writer that was not closed does this ("stopped before it finished").
  Status abandon(const std::string& reason);

 private:
  SessionWriter() = default;
  Status writeFrameUnguarded(FrameRecord record, const cv::Mat* image);
  // Writes `line` and a newline with one fwrite, flushes (and fsyncs if
  // syncEachFrame). On failure truncates the file back to `size` (no partial
  // line is left) and returns IoError naming `path`; on success adds to `size`.
  Status appendLine(FILE* f, int64_t& size, const std::string& line, const std::filesystem::path& path);
  // Writes session.json from info_, with kIncompleteKey = incomplete_ if set.
  Status writeInfo();
  Status closeFiles();
  std::filesystem::path dir_;
  SessionInfo info_;
  WriteOptions options_;
  FILE* frames_ = nullptr;
  FILE* truth_ = nullptr;
  int64_t framesSize_ = 0;  // bytes of complete lines in frames.jsonl
  int64_t truthSize_ = 0;
  std::optional<int64_t> lastFrameIndex_;
  std::optional<int64_t> lastTruthIndex_;
  bool closed_ = false;
  std::optional<std::string> incomplete_;
  int64_t framesWritten_ = 0;
};

}  // namespace blurmatch::session

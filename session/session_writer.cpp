// SessionWriter: writes a session folder that is readable at every moment.
//
// Order of writes: frames.jsonl is created empty, then session.json appears
// (atomically), so a folder with session.json is always a valid session. Each
// frame's PNG is complete (temporary + rename) before its line is appended, and
// a line is written with one fwrite on an unbuffered stream: a process killed at
// any moment leaves at most a cut last line, which the reader drops.
#include "session/session.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <system_error>
#include <vector>

#include "config/failpoint.h"
#include "config/files.h"
#include "config/log.h"
#include "config/output_guard.h"
#include "session/session_json_util.h"

namespace blurmatch::session {

namespace fs = std::filesystem;

namespace {

// Validates by the reader's own rules, so that the writer never writes what the
// reader rejects.
Status validateInfo(const SessionInfo& info) {
  return sessionInfoFromJson(toJson(info), "session info").status();
}

std::string infoText(const SessionInfo& info) {
  return toOrderedJson(info).dump(2, ' ', false, nlohmann::ordered_json::error_handler_t::replace) + "\n";
}

Expected<FILE*> openForLines(const fs::path& path) {
  FILE* f = std::fopen(path.c_str(), "wbe");
  if (!f) return ioError(path.string() + ": cannot create: " + std::strerror(errno));
  // Unbuffered: each fwrite goes straight to write(2), so nothing half-written
  // lingers in a buffer after a failed write.
  std::setvbuf(f, nullptr, _IONBF, 0);
  return f;
}

Status closeLines(FILE*& f, const fs::path& path) {
  if (!f) return Status::ok();
  Status result = Status::ok();
  if (std::fflush(f) != 0 || ::fsync(::fileno(f)) != 0)
    result = ioError(path.string() + ": flush failed: " + std::strerror(errno));
  if (std::fclose(f) != 0 && result.isOk()) result = ioError(path.string() + ": close failed: " + std::strerror(errno));
  f = nullptr;
  return result;
}

// True for a name the writer gives a frame (frameFileName: six or more digits, .png),
// or one of its temporaries (the name, ".tmp", the writer's pid and a number).
bool isFrameFileName(const std::string& name) {
  size_t digits = 0;
  while (digits < name.size() && name[digits] >= '0' && name[digits] <= '9') ++digits;
  if (digits < 6) return false;
  const std::string rest = name.substr(digits);
  return rest == ".png" || rest.rfind(".png.tmp", 0) == 0;
}

// --overwrite: removes what a session writer writes (session.json, frames.jsonl,
// truth.jsonl, the frames it names frames/NNNNNN.png) and nothing else. A
// frames/ holding anything else (a file the writer never makes, a folder, a
// link) is refused before anything is removed: it may be someone's data.
Status removeOldSession(const fs::path& dir) {
  std::error_code ec;
  const fs::path frames = dir / "frames";
  std::vector<fs::path> frameFiles;
  if (fs::is_symlink(frames, ec))
    return invalidArgument(frames.string() + ": is a symbolic link; not followed, nothing removed (remove it yourself)");
  if (fs::exists(frames, ec)) {
    if (!fs::is_directory(frames, ec)) return invalidArgument(frames.string() + ": is not a folder; nothing removed");
    for (fs::directory_iterator it(frames, ec), end; !ec && it != end; it.increment(ec)) {
      const std::string name = it->path().filename().string();
      if (!it->is_regular_file(ec) || it->is_symlink(ec) || !isFrameFileName(name))
        return invalidArgument(it->path().string() +
                               ": was not written by a session writer; --overwrite removes only a session's own "
                               "files, so nothing was removed (move it, or choose another folder)");
      frameFiles.push_back(it->path());
    }
    if (ec) return ioError(frames.string() + ": cannot list: " + ec.message());
  }
  for (const char* name : {"session.json", "frames.jsonl", "truth.jsonl"}) {
    const fs::path p = dir / name;
    if (fs::is_symlink(p, ec) || (fs::exists(p, ec) && !fs::is_regular_file(p, ec)))
      return invalidArgument(p.string() + ": is not a regular file; nothing removed");
  }
  for (const char* name : {"session.json", "frames.jsonl", "truth.jsonl"}) {
    BM_RETURN_IF_ERROR(output_guard::checkWrite(dir / name));
    fs::remove(dir / name, ec);
    if (ec) return ioError((dir / name).string() + ": cannot remove: " + ec.message());
  }
  for (const fs::path& f : frameFiles) {
    fs::remove(f, ec);
    if (ec) return ioError(f.string() + ": cannot remove: " + ec.message());
  }
  return Status::ok();
}

}  // namespace

Expected<std::unique_ptr<SessionWriter>> SessionWriter::create(const fs::path& dir, const SessionInfo& info,
                                                               const WriteOptions& options) {
  BM_RETURN_IF_ERROR(validateInfo(info));
  if (dir.empty()) return invalidArgument("the session folder: an empty path (name a folder)");
  BM_RETURN_IF_ERROR(output_guard::checkWrite(dir / "frames" / "x"));
  std::error_code ec;
  if (fs::exists(dir, ec)) {
    if (!fs::is_directory(dir, ec)) return invalidArgument(dir.string() + ": exists and is not a folder");
    bool empty = fs::is_empty(dir, ec);
    if (ec) return ioError(dir.string() + ": cannot list: " + ec.message());
    if (!empty) {
      if (!options.overwrite)
        return invalidArgument(dir.string() + ": exists and is not empty; choose a new folder (or overwrite)");
      BM_RETURN_IF_ERROR(removeOldSession(dir));
    }
  }
  if (fs::is_symlink(dir / "frames", ec))
    return invalidArgument((dir / "frames").string() + ": is a symbolic link; a session's frames/ is a folder of its own");
  fs::create_directories(dir / "frames", ec);
  if (ec) return ioError((dir / "frames").string() + ": cannot create: " + ec.message());

  std::unique_ptr<SessionWriter> writer(new SessionWriter());
  writer->dir_ = dir;
  writer->info_ = info;
  writer->options_ = options;
  BM_ASSIGN_OR_RETURN(writer->frames_, openForLines(dir / "frames.jsonl"));
  writer->incomplete_ = "being written; if this stays, the writer was stopped before it finished";
  BM_RETURN_IF_ERROR(writer->writeInfo());
  BM_LOG(Session, Info) << dir.string() << ": session created (" << info.camera.width << "x" << info.camera.height
                        << ", " << info.camera.bitDepth << "-bit)";
  return writer;
}

SessionWriter::~SessionWriter() {
  if (closed_) return;
  Status s = abandon("the writer stopped before it finished");
  if (!s) {
    BM_LOG(Session, Error) << s.message();
  }
}

Status SessionWriter::writeInfo() {
  SessionInfo marked = info_;
  marked.extra.erase(kIncompleteKey);
  if (incomplete_) marked.extra[kIncompleteKey] = *incomplete_;
  return writeFileAtomic(dir_ / "session.json", infoText(marked), Durability::kSync);
}

Status SessionWriter::appendLine(FILE* f, int64_t& size, const std::string& line, const fs::path& path) {
  std::string text = line;
  text += '\n';
  errno = 0;
  bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size() && std::fflush(f) == 0;
  if (ok && options_.syncEachFrame && ::fsync(::fileno(f)) != 0) ok = false;
  if (ok) {
    size += static_cast<int64_t>(text.size());
    return Status::ok();
  }
  int err = errno;
  std::clearerr(f);
  std::string undo;
  if (::ftruncate(::fileno(f), static_cast<off_t>(size)) != 0 || ::fseeko(f, static_cast<off_t>(size), SEEK_SET) != 0)
    undo = "; and it could not be cut back to its last complete line: " + std::string(std::strerror(errno));
  return ioError(path.string() + ": write failed: " + (err ? std::strerror(err) : "short write") + undo);
}

// An exception while writing (the PNG's memory) is this frame's write error,
// as a full disk is: the session keeps what was written before it.
Status SessionWriter::writeFrame(FrameRecord record, const cv::Mat* image) {
  const int64_t index = record.index;
  return statusFromExceptions((dir_ / "frames").string() + ": writing frame " + std::to_string(index), [&] {
    failpoint("session.write_frame");
    return writeFrameUnguarded(std::move(record), image);
  });
}

Status SessionWriter::writeFrameUnguarded(FrameRecord record, const cv::Mat* image) {
  const fs::path framesPath = dir_ / "frames.jsonl";
  if (closed_ || !frames_) return internalError(framesPath.string() + ": writeFrame after close()");
  if (lastFrameIndex_ && record.index <= *lastFrameIndex_)
    return invalidArgument("frame index " + std::to_string(record.index) + " after " +
                           std::to_string(*lastFrameIndex_) + ": indices must increase");
  const CameraInfo& cam = info_.camera;
  if (image) {
    // RGB8 is stored in three channels (the image in OpenCV's BGR order), every
    // other format in one: a Bayer frame is the raw mosaic, never demosaiced.
    const bool rgb = cam.pixelFormat == "RGB8";
    if (rgb && image->type() != CV_8UC3)
      return invalidArgument("frame " + std::to_string(record.index) +
                             ": an RGB8 session's image must be 8-bit, three channels (BGR)");
    if (!rgb && image->type() != CV_8UC1 && image->type() != CV_16UC1)
      return invalidArgument("frame " + std::to_string(record.index) +
                             ": image must be 8-bit or 16-bit single-channel");
    if (image->cols != cam.width || image->rows != cam.height)
      return invalidArgument("frame " + std::to_string(record.index) + ": image is " + std::to_string(image->cols) +
                             "x" + std::to_string(image->rows) + " but session.json says " +
                             std::to_string(cam.width) + "x" + std::to_string(cam.height));
    if (image->type() == CV_8UC1 && cam.bitDepth > 8)
      return invalidArgument("frame " + std::to_string(record.index) +
                             ": image is 8-bit but session.json says bit_depth " + std::to_string(cam.bitDepth));
    if (!record.file) record.file = frameFileName(record.index);
  }
  BM_RETURN_IF_ERROR(frameFromJson(toJson(record), "frame " + std::to_string(record.index)).status());

  fs::path imagePath;
  if (image) {
    imagePath = dir_ / *record.file;
    PngWriteOptions png;
    png.compressionLevel = options_.pngCompression;
    png.durability = options_.syncEachFrame ? Durability::kSync : Durability::kNoSync;
    BM_RETURN_IF_ERROR(image->channels() == 3 ? writePngBgr(imagePath, *image, png)
                                              : writePngGray(imagePath, *image, png));
  }
  Status s = appendLine(frames_, framesSize_, dumpLine(toOrderedJson(record)), framesPath);
  if (!s) {
    if (image) ::unlink(imagePath.c_str());  // not listed: remove rather than leave an orphan
    return s;
  }
  lastFrameIndex_ = record.index;
  ++framesWritten_;
  BM_LOG(Session, Debug) << "frame " << record.index << " written (" << record.status << ")";
  return Status::ok();
}

Status SessionWriter::writeTruth(const TruthRecord& truth) {
  const fs::path truthPath = dir_ / "truth.jsonl";
  if (closed_) return internalError(truthPath.string() + ": writeTruth after close()");
  if (lastTruthIndex_ && truth.index <= *lastTruthIndex_)
    return invalidArgument("truth index " + std::to_string(truth.index) + " after " +
                           std::to_string(*lastTruthIndex_) + ": indices must increase");
  BM_RETURN_IF_ERROR(truthFromJson(toJson(truth), "truth for frame " + std::to_string(truth.index)).status());
  if (!truth_) {
    BM_ASSIGN_OR_RETURN(truth_, openForLines(truthPath));
  }
  BM_RETURN_IF_ERROR(appendLine(truth_, truthSize_, dumpLine(toOrderedJson(truth)), truthPath));
  lastTruthIndex_ = truth.index;
  return Status::ok();
}

Status SessionWriter::updateInfo(const SessionInfo& info) {
  BM_RETURN_IF_ERROR(validateInfo(info));
  const CameraInfo& a = info_.camera;
  const CameraInfo& b = info.camera;
  if (framesWritten_ > 0 && (a.width != b.width || a.height != b.height || a.bitDepth != b.bitDepth))
    return invalidArgument("updateInfo: camera size and bit_depth cannot change after frames were written");
  const SessionInfo previous = info_;
  info_ = info;
  info_.extra.erase(kIncompleteKey);
  Status s = writeInfo();
  if (!s) info_ = previous;
  return s;
}

Status SessionWriter::closeFiles() {
  closed_ = true;
  Status a = closeLines(frames_, dir_ / "frames.jsonl");
  Status b = closeLines(truth_, dir_ / "truth.jsonl");
  return a.isOk() ? b : a;
}

Status SessionWriter::close() {
  if (closed_) return Status::ok();
  BM_RETURN_IF_ERROR(closeFiles());
  incomplete_.reset();
  BM_RETURN_IF_ERROR(writeInfo());
  BM_LOG(Session, Info) << dir_.string() << ": session closed, " << framesWritten_ << " frames";
  return Status::ok();
}

Status SessionWriter::abandon(const std::string& reason) {
  if (closed_) return Status::ok();
  Status files = closeFiles();
  incomplete_ = reason.empty() ? std::string("the writer stopped before it finished") : reason;
  Status info = writeInfo();
  BM_LOG(Session, Info) << dir_.string() << ": session left incomplete (" << *incomplete_ << "), " << framesWritten_
                        << " frames";
  return files.isOk() ? info : files;
}

}  // namespace blurmatch::session

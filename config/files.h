// Files that are never left half-written, and 8/16-bit grayscale PNG I/O.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

#include <opencv2/core/mat.hpp>

#include "config/status.h"

namespace blurmatch {

enum class Durability {
  kSync,     // fsync before the rename: survives a power cut (session.json, reports)
  kNoSync,   // rename only: survives the process being killed (frames at camera rate)
};

// Writes `contents` to `path` by writing a temporary file beside it and renaming
// it over `path`: a reader sees the old file or the new one, never a part.
// Returns an I/O error naming the path on failure (the temporary is removed).
// Only a regular file is replaced: an existing folder, block device, FIFO,
// socket or symbolic link at `path` is InvalidArgument, nothing written; a
// character device (/dev/null, /dev/full) is written in place, to the last byte; and with the output guard
// on (config/output_guard.h) a path on or inside an input of the run is refused.
Status writeFileAtomic(const std::filesystem::path& path, std::string_view contents,
                       Durability durability = Durability::kSync);

// What writeFileAtomic checks before it writes, for a file written another way
// (a log appended line by line): the output guard's rule, and that `path` is
// absent or a regular file (not a folder, device, FIFO or symbolic link).
Status checkWritable(const std::filesystem::path& path);

// Writes `contents` to standard output and checks that every byte went out:
// a closed stdout or a full disk (`> /dev/full`) is an IoError, never a silent
// loss. Flushes std::cout first, so text printed before stays in order.
Status writeStdout(std::string_view contents);

// Removes the temporaries of writes in progress when SIGINT, SIGTERM, SIGHUP,
// SIGQUIT or SIGXFSZ (a file beyond the size limit) ends the process (then
// ends it as the signal would have). The
// command line installs it; a verb that turns a signal into a stop request
// (capture, run) finishes its writes instead. `onlySignal`: that one alone. A
// signal the process was started with ignored stays ignored.
void installTemporaryCleanup(int onlySignal = 0);

// Reads a whole regular file of at most `maxBytes` (config/limits.h names the
// limit of each kind of file). NotFound if it is missing; InvalidArgument naming
// the path if it is not a regular file (a FIFO, a device such as /dev/zero, a
// folder: never opened in a way that blocks) or is larger than `maxBytes`; IoError
// if it cannot be read.
Expected<std::string> readFile(const std::filesystem::path& path, size_t maxBytes);

// Resolves `relative`, a path that a file inside `root` names (a frame's `file`
// in frames.jsonl), beneath `root`: it must be relative, free of NUL bytes and of
// `..`, and (symlinks followed) stay inside `root`. InvalidArgument "<what>: ..."
// otherwise. The file need not exist (the caller's open says NotFound).
Expected<std::filesystem::path> resolveInside(const std::filesystem::path& root, std::string_view relative,
                                              const std::string& what);

struct PngInfo {
  int width = 0;
  int height = 0;
  int bitDepth = 0;  // as stored in the file: 1, 2, 4, 8 or 16
  int channels = 0;  // 1 gray, 2 gray+alpha, 3 RGB, 4 RGBA
};

// Reads only the PNG header. InvalidArgument if the file is not a regular file or
// not a PNG, or if its header's size is 0 or beyond limits::kMaxImageSide /
// kMaxImagePixels (checked before anything is decoded).
Expected<PngInfo> readPngInfo(const std::filesystem::path& path);

// Reads a grayscale PNG as CV_8UC1 (bit depth <= 8) or CV_16UC1 (16), decoding
// it completely: a cut or corrupt file (bad CRC, short data) is InvalidArgument
// naming the file. Colour images are an error (sessions hold grayscale frames
// only), as is a header beyond the limits of readPngInfo.
Expected<cv::Mat> readPngGray(const std::filesystem::path& path);
// The same for an 8-bit RGB PNG (an RGB8 camera's frame), as CV_8UC3 in OpenCV's
// BGR order; any other kind of PNG is InvalidArgument naming the file.
Expected<cv::Mat> readPngBgr(const std::filesystem::path& path);

struct PngWriteOptions {
  int compressionLevel = 1;  // zlib 0..9; 1 is fast and still about halves a frame
  double dotsPerInch = 0.0;  // > 0: written as the pHYs chunk, so printers get the scale
  Durability durability = Durability::kSync;
};

// Writes a CV_8UC1 or CV_16UC1 image (16-bit written big-endian, as PNG requires)
// to `path` atomically (temporary file + rename). Any other type is InvalidArgument.
Status writePngGray(const std::filesystem::path& path, const cv::Mat& image,
                    const PngWriteOptions& options = {});
// The same for a CV_8UC3 BGR image (OpenCV's order), written as RGB: pictures
// for people (live views, reports), never session frames.
Status writePngBgr(const std::filesystem::path& path, const cv::Mat& image, const PngWriteOptions& options = {});

}  // namespace blurmatch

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
Status writeFileAtomic(const std::filesystem::path& path, std::string_view contents,
                       Durability durability = Durability::kSync);

// Reads a whole file. NotFound if it is missing, IoError if it cannot be read.
Expected<std::string> readFile(const std::filesystem::path& path);

struct PngInfo {
  int width = 0;
  int height = 0;
  int bitDepth = 0;  // as stored in the file: 1, 2, 4, 8 or 16
  int channels = 0;  // 1 gray, 2 gray+alpha, 3 RGB, 4 RGBA
};

// Reads only the PNG header. InvalidArgument if the file is not a PNG.
Expected<PngInfo> readPngInfo(const std::filesystem::path& path);

// Reads a grayscale PNG as CV_8UC1 (bit depth <= 8) or CV_16UC1 (16). Colour
// images are an error naming the file (sessions hold grayscale frames only).
Expected<cv::Mat> readPngGray(const std::filesystem::path& path);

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

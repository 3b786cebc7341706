// The limits on what blurmatch reads: every file, every image, every parsed
// document is bounded before it is read or expanded, so a hostile or broken input
// costs a clear error, not the machine's memory or a hang. One place, documented
// for users in docs/input-limits.md (a test checks the two agree).
#pragma once

#include <cstddef>
#include <cstdint>

namespace blurmatch::limits {

inline constexpr size_t kMiB = size_t(1) << 20;

// Whole files, by kind (bytes). A file that is larger is refused before it is read.
inline constexpr size_t kSessionJsonBytes = 4 * kMiB;     // session.json
inline constexpr size_t kJsonLinesBytes = 256 * kMiB;     // frames.jsonl, truth.jsonl (about a million frames)
inline constexpr size_t kJsonLineBytes = 4 * kMiB;         // one line of frames.jsonl or truth.jsonl
inline constexpr size_t kYamlBytes = 16 * kMiB;           // config, scene, calibration, camera model files
inline constexpr size_t kReportJsonBytes = 64 * kMiB;     // a diagnosis JSON read by composite --model
inline constexpr size_t kObjBytes = 64 * kMiB;            // an OBJ model
inline constexpr size_t kPngBytes = 512 * kMiB;           // one frame's PNG file

// Parsed documents.
inline constexpr int kMaxNesting = 64;                    // arrays/objects (JSON), sequences/maps (YAML)
// The memory a parsed JSON document may take (nlohmann's DOM, counted as it is
// built): this many bytes for each byte of the file, and kJsonMemoryFloorBytes
// more. The files blurmatch writes take 4 to 12 (a compact truth line the most);
// `[{},{},...]` would take 27 and `["","",...]` 21: refused.
inline constexpr int64_t kJsonMemoryPerByte = 16;
inline constexpr int64_t kJsonMemoryFloorBytes = int64_t(1) << 20;
// What the frames of frames.jsonl keep beyond their known fields (unknown keys, a
// bad line's message), counted the same way: this many bytes a byte of the file,
// and kJsonMemoryFloorBytes more. A line that would go past it costs its frame.
inline constexpr int64_t kJsonLinesKeptPerByte = 4;
inline constexpr int64_t kMaxYamlNodes = 1'000'000;       // nodes of a YAML file with its aliases expanded
inline constexpr int64_t kMaxYamlAliasNodes = 100'000;    // of those, the nodes that aliases (*name) bring in

// An OBJ drawn by composite: every sample of every pixel meets every triangle.
inline constexpr int kMaxObjTriangles = 1024;

// Images: a frame (read or rendered) has at most this many pixels and sides of
// at most kMaxImageSide: 64 Mpx holds every industrial GigE sensor blurmatch
// targets and keeps a 16-bit frame with its float working copies under 1 GB.
inline constexpr int kMaxImageSide = 32768;
inline constexpr int64_t kMaxImagePixels = int64_t(64) << 20;

// The memory a render (hw_sim scene or replay) may plan for (bytes).
inline constexpr int64_t kRenderMemoryBytes = int64_t(1) << 30;

}  // namespace blurmatch::limits

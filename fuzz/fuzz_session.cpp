// The session reader: session.json, frames.jsonl and truth.jsonl. The first byte
// picks the file the rest becomes; the others are a valid 8x6 session's, so the
// input reaches the parsers of each file and the checks between them.
#include <opencv2/core.hpp>

#include "config/files.h"
#include "fuzz/fuzz_support.h"
#include "session/session.h"

namespace {

constexpr const char* kInfo =
    R"({"format": "blurmatch.session/1", "camera": {"width": 8, "height": 6, "bit_depth": 8, "fx": 10.0, "fy": 10.0,)"
    R"( "cx": 3.5, "cy": 2.5}, "marker": {"size_m": 0.1, "id": 7}})";
constexpr const char* kFrames =
    "{\"index\": 0, \"file\": \"frames/000000.png\", \"exposure_us\": 8000, \"status\": \"ok\"}\n";
constexpr const char* kTruth = "{\"index\": 0, \"r_px\": 1, \"l_px\": 0, \"theta_rad\": 0, \"rvec\": [3.1, 0, 0], "
                               "\"tvec\": [0, 0, 0.5], \"effects\": {}}\n";

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace blurmatch;
  const auto& dir = fuzz::scratch();
  static const bool imageWritten = [&] {
    return writePngGray(dir / "frames/000000.png", cv::Mat(6, 8, CV_8UC1, cv::Scalar(90))).isOk();
  }();
  (void)imageWritten;
  if (size < 1) return 0;
  const int which = data[0] % 3;
  const std::string_view rest = fuzz::asText(data + 1, size - 1);
  fuzz::writeBytes(dir / "session.json", which == 0 ? rest : std::string_view(kInfo));
  fuzz::writeBytes(dir / "frames.jsonl", which == 1 ? rest : std::string_view(kFrames));
  fuzz::writeBytes(dir / "truth.jsonl", which == 2 ? rest : std::string_view(kTruth));
  auto reader = session::SessionReader::open(dir);
  if (reader) {
    for (const auto& f : reader->frames())
      if (f.file) (void)reader->loadImage(f);
    (void)reader->truthFor(0);
  }
  return 0;
}

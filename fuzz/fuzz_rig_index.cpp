// The rig index (rig.json, session/rig_index.h): readRigIndex on the input, and
// where it reads, checkRigIndex against a camera session that is there ("cam0",
// three frames answering triggers 0..2), so that the input reaches the checks
// between the index and the sessions it names.
#include <opencv2/core.hpp>

#include "config/files.h"
#include "fuzz/fuzz_support.h"
#include "session/rig_index.h"
#include "session/session.h"

namespace {

constexpr const char* kInfo =
    R"({"format": "blurmatch.session/1", "camera": {"width": 8, "height": 6, "bit_depth": 8}})";
constexpr const char* kFrames =
    "{\"index\": 0, \"file\": \"frames/000000.png\", \"trigger_index\": 0, \"timestamp_ns\": 5, \"status\": \"ok\"}\n"
    "{\"index\": 1, \"trigger_index\": 1, \"status\": \"missing\"}\n"
    "{\"index\": 2, \"file\": \"frames/000000.png\", \"trigger_index\": 2, \"status\": \"ok\"}\n";

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace blurmatch;
  const auto rig = fuzz::scratch() / "rig";
  static const bool sessionWritten = [&] {
    std::filesystem::create_directories(rig / "cam0" / "frames");
    fuzz::writeBytes(rig / "cam0" / "session.json", kInfo);
    fuzz::writeBytes(rig / "cam0" / "frames.jsonl", kFrames);
    return writePngGray(rig / "cam0" / "frames/000000.png", cv::Mat(6, 8, CV_8UC1, cv::Scalar(90))).isOk();
  }();
  (void)sessionWritten;
  fuzz::writeBytes(rig / session::kRigIndexFile, fuzz::asText(data, size));
  auto index = session::readRigIndex(rig);
  if (index) (void)session::checkRigIndex(rig, *index);
  return 0;
}

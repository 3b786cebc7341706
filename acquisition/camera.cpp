#include "acquisition/camera.h"

#include "config/config.h"

namespace blurmatch::acquisition {

// Defined in acquisition/aravis/aravis_camera.cpp.
Expected<std::unique_ptr<CameraBackend>> openAravisCamera(const std::string& deviceId);

const char* bufferStatusWord(BufferStatus s) {
  switch (s) {
    case BufferStatus::kOk: return "ok";
    case BufferStatus::kIncomplete: return "incomplete";
    case BufferStatus::kTimeout: return "timeout";
    case BufferStatus::kSizeMismatch: return "size_mismatch";
    case BufferStatus::kError: return "error";
  }
  return "error";
}

int monoBitDepth(const std::string& f) {
  if (f == "Mono8") return 8;
  if (f == "Mono10") return 10;
  if (f == "Mono12") return 12;
  if (f == "Mono16") return 16;
  return 0;
}

int recordedBitDepth(const std::string& f) {
  const auto known = pixelFormatFromName(f);
  return known ? pixelFormatBitDepth(*known) : 0;
}

Expected<std::unique_ptr<CameraBackend>> openCamera(const std::string& backend, const std::string& deviceId) {
  if (backend == "aravis") return openAravisCamera(deviceId);
  return invalidArgument("camera backend \"" + backend + "\" is not known (this build has: aravis)");
}

}  // namespace blurmatch::acquisition

// GPIO chip discovery through libgpiod (v1 API). The trigger backend will live
// beside it; gpiod.h stays inside acquisition/gpio/.
#include <gpiod.h>

#include <cerrno>
#include <cstring>
#include <filesystem>

#include "acquisition/discovery.h"
#include "config/log.h"

namespace blurmatch::acquisition {

std::string gpiodVersion() { return gpiod_version_string(); }

Expected<std::vector<GpioChipInfo>> listGpioChips() {
  std::vector<GpioChipInfo> chips;
  std::error_code ec;
  if (!std::filesystem::exists("/dev", ec)) return chips;
  for (const auto& entry : std::filesystem::directory_iterator("/dev", ec)) {
    std::string name = entry.path().filename().string();
    if (name.rfind("gpiochip", 0) != 0) continue;
    gpiod_chip* chip = gpiod_chip_open(entry.path().c_str());
    if (!chip) {
      BM_LOG(Trigger, Warn) << entry.path().string() << ": cannot open: " << std::strerror(errno);
      continue;
    }
    GpioChipInfo info;
    info.path = entry.path().string();
    info.name = gpiod_chip_name(chip);
    info.label = gpiod_chip_label(chip);
    info.lineCount = static_cast<int>(gpiod_chip_num_lines(chip));
    gpiod_chip_close(chip);
    chips.push_back(std::move(info));
  }
  if (ec) return ioError("/dev: cannot list: " + ec.message());
  return chips;
}

}  // namespace blurmatch::acquisition

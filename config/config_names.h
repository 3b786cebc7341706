// The YAML names of the configuration's enums (internal to config/).
#pragma once

#include <span>

#include "config/config.h"
#include "config/config_reader.h"

namespace blurmatch::config_detail {

std::span<const EnumName<PixelFormat>> pixelFormatNames();
std::span<const EnumName<TriggerActivation>> triggerActivationNames();
std::span<const EnumName<TriggerBackend>> triggerBackendNames();
std::span<const EnumName<PsfFamily>> psfFamilyNames();
std::span<const EnumName<MotionModel>> motionModelNames();

}  // namespace blurmatch::config_detail

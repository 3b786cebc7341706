#include "config/config_names.h"

#include "config/effect_vocabulary.h"

namespace blurmatch {
namespace config_detail {
namespace {
constexpr EnumName<PixelFormat> kPixelFormats[] = {{PixelFormat::kMono8, "Mono8"},
                                                   {PixelFormat::kMono10, "Mono10"},
                                                   {PixelFormat::kMono12, "Mono12"},
                                                   {PixelFormat::kMono16, "Mono16"}};
constexpr EnumName<TriggerActivation> kActivations[] = {{TriggerActivation::kRisingEdge, "RisingEdge"},
                                                        {TriggerActivation::kFallingEdge, "FallingEdge"}};
constexpr EnumName<TriggerBackend> kBackends[] = {
    {TriggerBackend::kGpiod, "gpiod"}, {TriggerBackend::kSim, "sim"}, {TriggerBackend::kNone, "none"}};
constexpr EnumName<PsfFamily> kPsfFamilies[] = {{PsfFamily::kExact, "exact"}, {PsfFamily::kPaper, "paper"}};
constexpr EnumName<MotionModel> kMotionModels[] = {{MotionModel::kFrame, "frame"},
                                                   {MotionModel::kExposure, "exposure"}};

template <typename E>
std::string_view nameIn(std::span<const EnumName<E>> names, E value) {
  for (const auto& n : names)
    if (n.value == value) return n.name;
  return "?";
}
}  // namespace

std::span<const EnumName<PixelFormat>> pixelFormatNames() { return kPixelFormats; }
std::span<const EnumName<TriggerActivation>> triggerActivationNames() { return kActivations; }
std::span<const EnumName<TriggerBackend>> triggerBackendNames() { return kBackends; }
std::span<const EnumName<PsfFamily>> psfFamilyNames() { return kPsfFamilies; }
std::span<const EnumName<MotionModel>> motionModelNames() { return kMotionModels; }

}  // namespace config_detail

using config_detail::nameIn;

std::string_view pixelFormatName(PixelFormat f) { return nameIn(config_detail::pixelFormatNames(), f); }
std::string_view triggerActivationName(TriggerActivation a) {
  return nameIn(config_detail::triggerActivationNames(), a);
}
std::string_view triggerBackendName(TriggerBackend b) { return nameIn(config_detail::triggerBackendNames(), b); }
std::string_view psfFamilyName(PsfFamily f) { return nameIn(config_detail::psfFamilyNames(), f); }
std::string_view motionModelName(MotionModel m) { return nameIn(config_detail::motionModelNames(), m); }

int pixelFormatBitDepth(PixelFormat f) {
  switch (f) {
    case PixelFormat::kMono8: return 8;
    case PixelFormat::kMono10: return 10;
    case PixelFormat::kMono12: return 12;
    case PixelFormat::kMono16: return 16;
  }
  return 8;
}

std::vector<std::string> knownEffectNames() {
  std::vector<std::string> out;
  for (const auto& e : vocab::Vocabulary::instance().effects())
    if (!e.base) out.push_back(e.name);
  return out;
}

std::vector<std::string> baseEffectNames() { return vocab::Vocabulary::instance().baseNames(); }

int ConfigOrigin::lineOf(const std::string& keyPath) const {
  auto it = lines.find(keyPath);
  return it == lines.end() ? 0 : it->second;
}

}  // namespace blurmatch

#include "config/config_names.h"

#include "config/effect_vocabulary.h"

namespace blurmatch {
namespace config_detail {
namespace {
constexpr EnumName<PixelFormat> kPixelFormats[] = {
    {PixelFormat::kMono8, "Mono8"},           {PixelFormat::kMono10, "Mono10"},
    {PixelFormat::kMono12, "Mono12"},         {PixelFormat::kMono16, "Mono16"},
    {PixelFormat::kBayerRG8, "BayerRG8"},     {PixelFormat::kBayerGR8, "BayerGR8"},
    {PixelFormat::kBayerGB8, "BayerGB8"},     {PixelFormat::kBayerBG8, "BayerBG8"},
    {PixelFormat::kBayerRG10, "BayerRG10"},   {PixelFormat::kBayerGR10, "BayerGR10"},
    {PixelFormat::kBayerGB10, "BayerGB10"},   {PixelFormat::kBayerBG10, "BayerBG10"},
    {PixelFormat::kBayerRG12, "BayerRG12"},   {PixelFormat::kBayerGR12, "BayerGR12"},
    {PixelFormat::kBayerGB12, "BayerGB12"},   {PixelFormat::kBayerBG12, "BayerBG12"},
    {PixelFormat::kBayerRG16, "BayerRG16"},   {PixelFormat::kBayerGR16, "BayerGR16"},
    {PixelFormat::kBayerGB16, "BayerGB16"},   {PixelFormat::kBayerBG16, "BayerBG16"},
    {PixelFormat::kRGB8, "RGB8"}};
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
    case PixelFormat::kMono8:
    case PixelFormat::kBayerRG8:
    case PixelFormat::kBayerGR8:
    case PixelFormat::kBayerGB8:
    case PixelFormat::kBayerBG8:
    case PixelFormat::kRGB8: return 8;
    case PixelFormat::kMono10:
    case PixelFormat::kBayerRG10:
    case PixelFormat::kBayerGR10:
    case PixelFormat::kBayerGB10:
    case PixelFormat::kBayerBG10: return 10;
    case PixelFormat::kMono12:
    case PixelFormat::kBayerRG12:
    case PixelFormat::kBayerGR12:
    case PixelFormat::kBayerGB12:
    case PixelFormat::kBayerBG12: return 12;
    case PixelFormat::kMono16:
    case PixelFormat::kBayerRG16:
    case PixelFormat::kBayerGR16:
    case PixelFormat::kBayerGB16:
    case PixelFormat::kBayerBG16: return 16;
  }
  return 8;
}

std::optional<PixelFormat> pixelFormatFromName(std::string_view name) {
  for (const auto& n : config_detail::pixelFormatNames())
    if (n.name == name) return n.value;
  return std::nullopt;
}

BayerPattern pixelFormatBayerPattern(PixelFormat f) {
  switch (f) {
    case PixelFormat::kBayerRG8:
    case PixelFormat::kBayerRG10:
    case PixelFormat::kBayerRG12:
    case PixelFormat::kBayerRG16: return BayerPattern::kRG;
    case PixelFormat::kBayerGR8:
    case PixelFormat::kBayerGR10:
    case PixelFormat::kBayerGR12:
    case PixelFormat::kBayerGR16: return BayerPattern::kGR;
    case PixelFormat::kBayerGB8:
    case PixelFormat::kBayerGB10:
    case PixelFormat::kBayerGB12:
    case PixelFormat::kBayerGB16: return BayerPattern::kGB;
    case PixelFormat::kBayerBG8:
    case PixelFormat::kBayerBG10:
    case PixelFormat::kBayerBG12:
    case PixelFormat::kBayerBG16: return BayerPattern::kBG;
    default: return BayerPattern::kNone;
  }
}

std::string_view bayerPatternName(BayerPattern p) {
  switch (p) {
    case BayerPattern::kRG: return "RG";
    case BayerPattern::kGR: return "GR";
    case BayerPattern::kGB: return "GB";
    case BayerPattern::kBG: return "BG";
    case BayerPattern::kNone: return "";
  }
  return "";
}

bool pixelFormatIsColour(PixelFormat f) {
  return f == PixelFormat::kRGB8 || pixelFormatBayerPattern(f) != BayerPattern::kNone;
}

int pixelFormatChannels(PixelFormat f) { return f == PixelFormat::kRGB8 ? 3 : 1; }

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

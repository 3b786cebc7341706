// `blurmatch marker`: prints the marker of docs/marker.md as PNG or SVG.
#include <cmath>
#include <iostream>
#include <sstream>

#include "apps/verb.h"
#include "config/status.h"
#include "marker/marker_spec.h"
#include "marker/printer.h"

namespace blurmatch::app {
namespace {

std::string number(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

class MarkerVerb : public Verb {
 public:
  std::string name() const override { return "marker"; }
  std::string summary() const override { return "Print a marker as PNG (at a DPI) or SVG (in mm)"; }
  int order() const override { return 10; }

  void configure(CLI::App& cmd) override {
    cmd.description(
        "Draws the blurmatch marker (docs/marker.md): a black square of side S with a white\n"
        "disk and white ID dots, on a white quiet zone 1.5 S wide. Nothing else is printed on that\n"
        "square; an SVG carries a caption below it. Print at 100 % scale and measure the black square.\n"
        "A PNG is 8-bit gray at --dpi (written in its pHYs chunk), round(1.5 S / 25.4 * dpi) px wide.\n"
        "Example: blurmatch marker --id 93 --size-mm 100 --out marker93.svg");
    cmd.add_option("--id", id_, "Marker ID, 0..255")->required();
    cmd.add_option("--size-mm", sizeMm_, "Side S of the black square in millimetres, 1..10000")->capture_default_str();
    cmd.add_option("--dpi", dpi_, "PNG resolution in dots per inch, 50..4800")->capture_default_str();
    cmd.add_option("--out", out_, "Output file: NAME.png or NAME.svg")->required();
    cmd.add_flag("--no-caption", noCaption_, "SVG: leave out the caption below the marker");
  }

  int run() override {
    // Check the options here so that the messages name the flags.
    if (id_ < 0 || id_ > marker::kMaxId)
      return reportError(name(), invalidArgument("--id " + std::to_string(id_) + " is out of range [0, 255]"));
    // A printed marker: from 1 mm to 10 m (beyond, no printer and no camera of a lab rig).
    if (!(sizeMm_ >= 1.0 && sizeMm_ <= 10000.0))
      return reportError(name(), invalidArgument("--size-mm " + number(sizeMm_) +
                                                 " is out of range [1, 10000] (a printed marker's side in mm)"));
    std::string ext = out_.extension().string();
    for (auto& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    if (ext != ".png" && ext != ".svg")
      return reportError(name(), invalidArgument("--out " + out_.string() + ": the extension must be .png or .svg"));
    if (ext == ".png") {
      if (!(dpi_ >= marker::kMinDpi && dpi_ <= marker::kMaxDpi))
        return reportError(name(), invalidArgument("--dpi " + number(dpi_) + " is out of range [50, 4800]"));
      const long long side = marker::imageSidePx(sizeMm_, dpi_);
      if (side > marker::kMaxImageSidePx)
        return reportError(name(), invalidArgument("--size-mm " + number(sizeMm_) + " at --dpi " + number(dpi_) +
                                                   " makes a " + std::to_string(side) + " px image, over the " +
                                                   std::to_string(marker::kMaxImageSidePx) +
                                                   " px limit; lower --dpi or write an SVG"));
    }
    if (Status s = claimOutputFile(out_.string(), "--out"); !s) return reportError(name(), s);
    marker::PrintOptions options;
    options.id = id_;
    options.sizeMm = sizeMm_;
    options.dpi = dpi_;
    options.svgCaption = !noCaption_;
    if (Status s = marker::printMarker(options, out_); !s) return reportError(name(), s);
    std::cout << "wrote " << out_.string() << ": marker id " << id_ << ", black square " << number(sizeMm_)
              << " mm";
    if (ext == ".png") {
      const long long side = marker::imageSidePx(sizeMm_, dpi_);
      std::cout << ", " << side << " x " << side << " px at " << number(dpi_) << " dpi";
    }
    std::cout << "\n";
    return kExitOk;
  }

 private:
  int id_ = -1;
  double sizeMm_ = 100;
  double dpi_ = 600;
  std::filesystem::path out_;
  bool noCaption_ = false;
};

BLURMATCH_REGISTER_VERB(MarkerVerb)

}  // namespace
}  // namespace blurmatch::app

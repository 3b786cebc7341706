#include "marker/printer.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "config/files.h"
#include "config/log.h"
#include "marker/marker_spec.h"

namespace blurmatch::marker {
namespace {

constexpr int kSupersample = 8;  // 8 x 8 samples in a pixel that an edge crosses

// A length in mm for the SVG: 4 decimals (0.1 um), trailing zeros dropped.
std::string mm(double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.4f", v);
  std::string s(buf);
  if (s.find('.') != std::string::npos) {
    while (s.back() == '0') s.pop_back();
    if (s.back() == '.') s.pop_back();
  }
  if (s == "-0") s = "0";
  return s;
}

std::string lowerExtension(const std::filesystem::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext;
}

// Distance from (x, y) to the nearest boundary between white and black of marker `slots`,
// in marker units. A pixel whose centre is farther than its half diagonal is uniform.
double distanceToNearestEdge(const std::array<bool, kSlotCount>& slots, const std::array<Point2, kSlotCount>& centres,
                             double x, double y, double reach) {
  const double qx = std::abs(x) - kBodyHalfSide, qy = std::abs(y) - kBodyHalfSide;
  const double outside = std::hypot(std::max(qx, 0.0), std::max(qy, 0.0));
  const double inside = std::min(std::max(qx, qy), 0.0);
  double d = std::abs(outside + inside);
  if (outside > reach) return d;  // in the quiet zone, away from the body: nothing else is near
  const double rho = std::hypot(x, y);
  d = std::min(d, std::abs(rho - kDiskRadius));
  if (std::abs(rho - kSlotCircleRadius) <= kDotRadius + reach) {
    for (int k = 0; k < kSlotCount; ++k) {
      if (!slots[static_cast<size_t>(k)]) continue;
      const Point2& c = centres[static_cast<size_t>(k)];
      d = std::min(d, std::abs(std::hypot(x - c.x, y - c.y) - kDotRadius));
    }
  }
  return d;
}

}  // namespace

long long imageSidePx(double sizeMm, double dpi) {
  return std::llround(1.5 * sizeMm / 25.4 * dpi);
}

Status checkPrintOptions(const PrintOptions& o, bool forPng) {
  if (o.id < 0 || o.id > kMaxId)
    return invalidArgument("marker id " + std::to_string(o.id) + " is out of range [0, " + std::to_string(kMaxId) + "]");
  if (!(o.sizeMm > 0) || !std::isfinite(o.sizeMm))
    return invalidArgument("marker size " + mm(o.sizeMm) + " mm must be a positive number of millimetres");
  if (!forPng) return Status::ok();
  if (!(o.dpi >= kMinDpi && o.dpi <= kMaxDpi))
    return invalidArgument("resolution " + mm(o.dpi) + " dpi is out of range [" + mm(kMinDpi) + ", " + mm(kMaxDpi) +
                           "]");
  const long long side = imageSidePx(o.sizeMm, o.dpi);
  if (side > kMaxImageSidePx)
    return invalidArgument("a " + mm(o.sizeMm) + " mm marker at " + mm(o.dpi) + " dpi is " + std::to_string(side) +
                           " px wide, over the limit of " + std::to_string(kMaxImageSidePx) +
                           " px; lower the dpi or print the SVG");
  if (side < 1) return invalidArgument("a " + mm(o.sizeMm) + " mm marker at " + mm(o.dpi) + " dpi is under one pixel");
  return Status::ok();
}

Expected<cv::Mat> renderMarkerPng(const PrintOptions& o) {
  BM_RETURN_IF_ERROR(checkPrintOptions(o, /*forPng=*/true));
  const int n = static_cast<int>(imageSidePx(o.sizeMm, o.dpi));
  const double unitsPerPx = 25.4 / (o.dpi * o.sizeMm);  // marker units (of s) per pixel
  const double dotPx = 2 * kDotRadius / unitsPerPx;
  if (dotPx < 3) {
    BM_LOG(Marker, Warn) << "the ID dots are only " << dotPx << " px wide at " << o.dpi
                         << " dpi; the printed marker may not decode";
  }
  const auto slots = slotsForId(o.id);
  std::array<Point2, kSlotCount> centres;
  for (int k = 0; k < kSlotCount; ++k) centres[static_cast<size_t>(k)] = slotCentre(k);
  const double halfDiagonal = unitsPerPx * std::sqrt(0.5);
  const double half = n / 2.0;

  cv::Mat image(n, n, CV_8UC1);
  int supersampled = 0;
  for (int r = 0; r < n; ++r) {
    auto* row = image.ptr<uint8_t>(r);
    const double yTop = (half - r) * unitsPerPx;  // marker y points up, image rows down
    for (int c = 0; c < n; ++c) {
      const double xLeft = (c - half) * unitsPerPx;
      const double x = xLeft + 0.5 * unitsPerPx, y = yTop - 0.5 * unitsPerPx;
      if (distanceToNearestEdge(slots, centres, x, y, halfDiagonal) > halfDiagonal) {
        row[c] = paintAt(o.id, x, y) == Paint::kWhite ? 255 : 0;
        continue;
      }
      ++supersampled;
      int white = 0;
      for (int sy = 0; sy < kSupersample; ++sy) {
        const double ys = yTop - (sy + 0.5) / kSupersample * unitsPerPx;
        for (int sx = 0; sx < kSupersample; ++sx) {
          const double xs = xLeft + (sx + 0.5) / kSupersample * unitsPerPx;
          if (paintAt(o.id, xs, ys) == Paint::kWhite) ++white;
        }
      }
      row[c] = static_cast<uint8_t>(std::lround(255.0 * white / (kSupersample * kSupersample)));
    }
  }
  BM_LOG(Marker, Debug) << "marker " << o.id << ": " << n << " x " << n << " px, " << supersampled
                        << " edge pixels supersampled";
  return image;
}

Expected<std::string> renderMarkerSvg(const PrintOptions& o) {
  BM_RETURN_IF_ERROR(checkPrintOptions(o, /*forPng=*/false));
  const double s = o.sizeMm;
  const double side = 2 * kQuietHalfSide * s;  // the white square, 1.5 s
  const double centre = side / 2;
  const double fontMm = std::clamp(0.04 * s, 2.0, 12.0);
  const double height = o.svgCaption ? side + 2.5 * fontMm : side;
  const std::string caption = "blurmatch marker id " + std::to_string(o.id) + ", s = " + mm(s) + " mm";
  const std::string white = "#ffffff", black = "#000000";

  std::ostringstream svg;
  svg << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      << "<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\" width=\"" << mm(side) << "mm\" height=\""
      << mm(height) << "mm\" viewBox=\"0 0 " << mm(side) << " " << mm(height) << "\">\n"
      << "  <title>" << caption << "</title>\n"
      << "  <!-- The blurmatch marker, version 1 (docs/marker.md), units mm. Print at 100 %:\n"
      << "       the black square must measure " << mm(s) << " mm. -->\n"
      << "  <rect id=\"quiet-zone\" x=\"0\" y=\"0\" width=\"" << mm(side) << "\" height=\"" << mm(side)
      << "\" fill=\"" << white << "\"/>\n"
      << "  <rect id=\"body\" x=\"" << mm(centre - kBodyHalfSide * s) << "\" y=\"" << mm(centre - kBodyHalfSide * s)
      << "\" width=\"" << mm(2 * kBodyHalfSide * s) << "\" height=\"" << mm(2 * kBodyHalfSide * s) << "\" fill=\""
      << black << "\"/>\n"
      << "  <circle id=\"disk\" cx=\"" << mm(centre) << "\" cy=\"" << mm(centre) << "\" r=\"" << mm(kDiskRadius * s)
      << "\" fill=\"" << white << "\"/>\n";
  const auto slots = slotsForId(o.id);
  for (int k = 0; k < kSlotCount; ++k) {
    if (!slots[static_cast<size_t>(k)]) continue;
    const Point2 c = slotCentre(k);
    // SVG y points down, the marker's y up.
    svg << "  <circle class=\"dot\" data-slot=\"" << k << "\" cx=\"" << mm(centre + c.x * s) << "\" cy=\""
        << mm(centre - c.y * s) << "\" r=\"" << mm(kDotRadius * s) << "\" fill=\"" << white << "\"/>\n";
  }
  if (o.svgCaption) {
    svg << "  <text x=\"" << mm(centre) << "\" y=\"" << mm(side + 1.6 * fontMm) << "\" font-family=\"sans-serif\""
        << " font-size=\"" << mm(fontMm) << "\" text-anchor=\"middle\" fill=\"" << black << "\">" << caption
        << "</text>\n";
  }
  svg << "</svg>\n";
  return svg.str();
}

Status printMarker(const PrintOptions& options, const std::filesystem::path& out) {
  const std::string ext = lowerExtension(out);
  if (ext == ".png") {
    BM_ASSIGN_OR_RETURN(cv::Mat image, renderMarkerPng(options));
    PngWriteOptions png;
    png.compressionLevel = 9;
    png.dotsPerInch = options.dpi;
    png.durability = Durability::kNoSync;  // still atomic: a reader never sees half a marker
    BM_RETURN_IF_ERROR(writePngGray(out, image, png));
    BM_LOG(Marker, Info) << "wrote " << out.string() << " (" << image.cols << " x " << image.rows << " px at "
                         << options.dpi << " dpi)";
    return Status::ok();
  }
  if (ext == ".svg") {
    BM_ASSIGN_OR_RETURN(std::string svg, renderMarkerSvg(options));
    BM_RETURN_IF_ERROR(writeFileAtomic(out, svg));
    BM_LOG(Marker, Info) << "wrote " << out.string();
    return Status::ok();
  }
  return invalidArgument(out.string() + ": the extension must be .png or .svg");
}

}  // namespace blurmatch::marker

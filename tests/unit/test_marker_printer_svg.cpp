// The printed SVG: millimetres, the shapes of the spec, one dot circle per white slot.
#include "marker/printer.h"

#include <bit>
#include <cmath>
#include <map>
#include <regex>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "marker/marker_spec.h"

namespace blurmatch::marker {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

// The attributes of every <tag ...> element, in order.
std::vector<std::map<std::string, std::string>> elements(const std::string& svg, const std::string& tag) {
  std::vector<std::map<std::string, std::string>> out;
  const std::regex element("<" + tag + "\\b([^>]*)/?>");
  const std::regex attribute("([a-zA-Z_:-]+)=\"([^\"]*)\"");
  for (auto it = std::sregex_iterator(svg.begin(), svg.end(), element); it != std::sregex_iterator(); ++it) {
    std::map<std::string, std::string> attrs;
    const std::string body = (*it)[1];
    for (auto a = std::sregex_iterator(body.begin(), body.end(), attribute); a != std::sregex_iterator(); ++a)
      attrs[(*a)[1]] = (*a)[2];
    out.push_back(attrs);
  }
  return out;
}

double num(const std::map<std::string, std::string>& attrs, const std::string& key) {
  auto it = attrs.find(key);
  return it == attrs.end() ? std::nan("") : std::stod(it->second);
}

std::string svgFor(int id, double sizeMm, bool caption = true) {
  PrintOptions o;
  o.id = id;
  o.sizeMm = sizeMm;
  o.svgCaption = caption;
  auto svg = renderMarkerSvg(o);
  EXPECT_TRUE(svg) << svg.status().toString();
  return svg ? *svg : std::string();
}

TEST(MarkerPrinterSvg, SizesAreInMillimetres) {
  const std::string svg = svgFor(93, 100);
  auto root = elements(svg, "svg");
  ASSERT_EQ(root.size(), 1u);
  EXPECT_EQ(root[0]["width"], "150mm");
  EXPECT_THAT(root[0]["height"], ::testing::EndsWith("mm"));
  EXPECT_GT(num(root[0], "height"), 150.0) << "the caption sits below the 1.5 s square";
  EXPECT_EQ(root[0]["viewBox"], "0 0 150 " + root[0]["height"].substr(0, root[0]["height"].size() - 2));
  EXPECT_THAT(svg, HasSubstr(">blurmatch marker id 93, s = 100 mm</text>"));

  auto rects = elements(svg, "rect");
  ASSERT_EQ(rects.size(), 2u);
  // The quiet zone: white, exactly 1.5 s, drawn explicitly.
  EXPECT_EQ(rects[0]["fill"], "#ffffff");
  EXPECT_EQ(num(rects[0], "x"), 0);
  EXPECT_EQ(num(rects[0], "y"), 0);
  EXPECT_EQ(num(rects[0], "width"), 150);
  EXPECT_EQ(num(rects[0], "height"), 150);
  // The body: black, s wide, centred.
  EXPECT_EQ(rects[1]["fill"], "#000000");
  EXPECT_EQ(num(rects[1], "x"), 25);
  EXPECT_EQ(num(rects[1], "y"), 25);
  EXPECT_EQ(num(rects[1], "width"), 100);
  EXPECT_EQ(num(rects[1], "height"), 100);
}

TEST(MarkerPrinterSvg, WithoutCaptionTheCanvasIsTheSquare) {
  const std::string svg = svgFor(5, 40, /*caption=*/false);
  auto root = elements(svg, "svg");
  ASSERT_EQ(root.size(), 1u);
  EXPECT_EQ(root[0]["width"], "60mm");
  EXPECT_EQ(root[0]["height"], "60mm");
  EXPECT_EQ(root[0]["viewBox"], "0 0 60 60");
  EXPECT_THAT(svg, Not(HasSubstr("<text")));
}

TEST(MarkerPrinterSvg, DotsForEveryIdAreAtTheSlots) {
  const double s = 100, centre = 75;
  for (int id = 0; id <= kMaxId; ++id) {
    SCOPED_TRACE("id " + std::to_string(id));
    const std::string svg = svgFor(id, s);
    auto circles = elements(svg, "circle");
    ASSERT_FALSE(circles.empty());
    // The disk.
    EXPECT_EQ(circles[0]["fill"], "#ffffff");
    EXPECT_NEAR(num(circles[0], "r"), kDiskRadius * s, 1e-4);
    EXPECT_NEAR(num(circles[0], "cx"), centre, 1e-4);
    EXPECT_NEAR(num(circles[0], "cy"), centre, 1e-4);
    // The dots: slot 0 and one per set bit, each at its slot (SVG y points down).
    std::vector<std::map<std::string, std::string>> dots;
    for (const auto& c : circles)
      if (std::abs(num(c, "r") - kDotRadius * s) < 1e-4) dots.push_back(c);
    ASSERT_EQ(static_cast<int>(dots.size()), 1 + std::popcount(static_cast<unsigned>(id)));
    ASSERT_EQ(circles.size(), dots.size() + 1);
    const auto slots = slotsForId(id);
    std::array<bool, kSlotCount> seen{};
    for (const auto& d : dots) {
      EXPECT_EQ(d.at("fill"), "#ffffff");
      const double x = (num(d, "cx") - centre) / s;
      const double y = (centre - num(d, "cy")) / s;
      int found = -1;
      for (int k = 0; k < kSlotCount; ++k) {
        const Point2 p = slotCentre(k);
        if (std::hypot(p.x - x, p.y - y) < 1e-5) found = k;
      }
      ASSERT_GE(found, 0) << "a dot at (" << x << ", " << y << ") s is at no slot";
      seen[static_cast<size_t>(found)] = true;
    }
    EXPECT_EQ(seen, slots);
    auto decoded = decodeSlots(seen);
    ASSERT_TRUE(decoded);
    EXPECT_EQ(decoded->id, id);
  }
}

TEST(MarkerPrinterSvg, SlotZeroIsUpperRightOfTheCentre) {
  const std::string svg = svgFor(0, 100);
  auto circles = elements(svg, "circle");
  ASSERT_EQ(circles.size(), 2u);  // the disk and slot 0
  EXPECT_GT(num(circles[1], "cx"), 75);
  EXPECT_LT(num(circles[1], "cy"), 75) << "above the centre on the printed page";
}

}  // namespace
}  // namespace blurmatch::marker

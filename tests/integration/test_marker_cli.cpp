// `blurmatch marker`: the command a user runs to print a marker.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "config/files.h"
#include "marker/marker_spec.h"
#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

using ::testing::HasSubstr;
using test::runBlurmatch;

TEST(MarkerCli, PrintsPngAtTheGivenDpi) {
  test::TempDir dir;
  const auto out = dir / "marker93.png";
  auto r = runBlurmatch({"marker", "--id", "93", "--size-mm", "40", "--dpi", "300", "--out", out.string()});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("709 x 709 px at 300 dpi"));  // round(1.5 * 40 / 25.4 * 300) = round(708.66)
  auto info = readPngInfo(out);
  ASSERT_TRUE(info) << info.status().toString();
  EXPECT_EQ(info->width, 709);
  EXPECT_EQ(info->height, 709);
  EXPECT_EQ(info->bitDepth, 8);
  EXPECT_EQ(info->channels, 1);
  // pHYs: 300 dpi = 11811 px per metre.
  const std::string bytes = test::readText(out);
  const size_t phys = bytes.find("pHYs");
  ASSERT_NE(phys, std::string::npos);
  auto be32 = [&](size_t at) {
    return (static_cast<uint32_t>(static_cast<uint8_t>(bytes[at])) << 24) |
           (static_cast<uint32_t>(static_cast<uint8_t>(bytes[at + 1])) << 16) |
           (static_cast<uint32_t>(static_cast<uint8_t>(bytes[at + 2])) << 8) |
           static_cast<uint32_t>(static_cast<uint8_t>(bytes[at + 3]));
  };
  EXPECT_EQ(be32(phys + 4), 11811u);
  EXPECT_EQ(be32(phys + 8), 11811u);
  EXPECT_EQ(bytes[phys + 12], 1) << "unit: metre";
}

TEST(MarkerCli, PrintsSvgInMillimetresWithDefaults) {
  test::TempDir dir;
  const auto out = dir / "m.svg";
  auto r = runBlurmatch({"marker", "--id", "5", "--out", out.string()});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const std::string svg = test::readText(out);
  EXPECT_THAT(svg, HasSubstr("width=\"150mm\""));  // default --size-mm 100
  EXPECT_THAT(svg, HasSubstr("blurmatch marker id 5, s = 100 mm"));
}

TEST(MarkerCli, BadIdIsAUsageErrorNamingTheFlag) {
  test::TempDir dir;
  for (const char* id : {"256", "-1"}) {
    auto r = runBlurmatch({"marker", "--id", id, "--out", (dir / "m.png").string()});
    EXPECT_EQ(r.exitCode, 2) << id;
    EXPECT_THAT(r.err, HasSubstr("--id")) << id;
    EXPECT_THAT(r.err, HasSubstr("[0, 255]")) << id;
  }
  auto missing = runBlurmatch({"marker", "--out", (dir / "m.png").string()});
  EXPECT_EQ(missing.exitCode, 2);
  EXPECT_THAT(missing.err, HasSubstr("--id"));
  auto notNumber = runBlurmatch({"marker", "--id", "seven", "--out", (dir / "m.png").string()});
  EXPECT_EQ(notNumber.exitCode, 2);
  EXPECT_FALSE(std::filesystem::exists(dir / "m.png"));
}

TEST(MarkerCli, BadExtensionSizeAndDpiAreUsageErrors) {
  test::TempDir dir;
  auto ext = runBlurmatch({"marker", "--id", "1", "--out", (dir / "m.jpg").string()});
  EXPECT_EQ(ext.exitCode, 2);
  EXPECT_THAT(ext.err, HasSubstr(".png or .svg"));
  auto size = runBlurmatch({"marker", "--id", "1", "--size-mm", "0", "--out", (dir / "m.svg").string()});
  EXPECT_EQ(size.exitCode, 2);
  EXPECT_THAT(size.err, HasSubstr("--size-mm"));
  auto dpi = runBlurmatch({"marker", "--id", "1", "--dpi", "20", "--out", (dir / "m.png").string()});
  EXPECT_EQ(dpi.exitCode, 2);
  EXPECT_THAT(dpi.err, HasSubstr("--dpi 20 is out of range [50, 4800]"));
  auto huge = runBlurmatch({"marker", "--id", "1", "--size-mm", "1000", "--dpi", "1200", "--out",
                            (dir / "m.png").string()});
  EXPECT_EQ(huge.exitCode, 2);
  EXPECT_THAT(huge.err, HasSubstr("70866 px image, over the 20000 px limit"));
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

TEST(MarkerCli, UnwritableOutputIsAFailure) {
  auto r = runBlurmatch({"marker", "--id", "1", "--out", "/nonexistent-folder/m.svg"});
  EXPECT_EQ(r.exitCode, 1) << r.err;
  EXPECT_THAT(r.err, HasSubstr("/nonexistent-folder/m.svg"));
}

}  // namespace
}  // namespace blurmatch

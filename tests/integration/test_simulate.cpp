// `blurmatch simulate` end to end: the default scene, a bad scene (exit 2,
// nothing written), and a replay that reproduces the frames.
#include <gtest/gtest.h>

#include <filesystem>

#include <opencv2/core.hpp>

#include "config/files.h"
#include "session/session.h"
#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

namespace fs = std::filesystem;
using test::runBlurmatch;

TEST(Simulate, DefaultSceneWritesASessionWithTruth) {
  test::TempDir dir;
  const auto out = dir / "s";
  auto r = runBlurmatch({"simulate", "--out", out.string(), "--jobs", "2"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  auto session = session::SessionReader::open(out, {.checkImages = true});
  ASSERT_TRUE(session.hasValue()) << session.status().toString();
  EXPECT_EQ(session->info().source, "hw_sim:default");
  EXPECT_EQ(session->frames().size(), 12u);
  ASSERT_TRUE(session->hasTruth());
  EXPECT_EQ(session->truth().size(), 12u);
  EXPECT_EQ(session->truth()[7].rPx, 2.0);
  EXPECT_TRUE(session->truth()[7].effects.is_object());
  // Existing folder without --overwrite: refused.
  auto again = runBlurmatch({"simulate", "--out", out.string()});
  EXPECT_EQ(again.exitCode, 2) << again.err;
}

TEST(Simulate, BadSceneExitsTwoAndWritesNothing) {
  test::TempDir dir;
  test::writeText(dir / "bad.yaml", "camera: {width: 320, height: 240, fx: 400}\nmarker: {size_m: 0.1}\n"
                                    "frames:\n  - {r_px: -2, rvec: [3.1416, 0, 0], tvec: [0, 0, 0.6]}\n");
  auto r = runBlurmatch({"simulate", "--scene", (dir / "bad.yaml").string(), "--out", (dir / "out").string()});
  EXPECT_EQ(r.exitCode, 2);
  EXPECT_NE(r.err.find("frames[0].r_px"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("line 4"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "out"));
}

TEST(Simulate, ReplayReproducesTheFrames) {
  test::TempDir dir;
  test::writeText(dir / "scene.yaml", R"(name: small
camera: {width: 200, height: 160, fx: 260, distortion: [-0.05, 0, 0, 0, 0]}
marker: {size_m: 0.1, id: 42}
effects: {lens_distortion: {coeffs: [0.03, 0, 0, 0, 0]}, sensor_crosstalk: {fraction: 0.05}}
frames:
  - {r_px: 1.5, l_px: 1.0, theta_rad: 0.5, rvec: [3.0, 0.1, 0], tvec: [0, 0, 0.5], exposure_us: 5000}
  - {r_px: 0.5, l_px: 2.0, theta_rad: 2.0, rvec: [3.1, 0, 0.4], tvec: [0.01, 0, 0.55], exposure_us: 7000,
     effects: {response_curve: {gamma: 2.2}}}
)");
  const auto a = dir / "a", b = dir / "b";
  ASSERT_EQ(runBlurmatch({"simulate", "--scene", (dir / "scene.yaml").string(), "--out", a.string(), "--no-noise"}).exitCode, 0);
  auto r = runBlurmatch({"simulate", "--replay", (a / "truth.jsonl").string(), "--out", b.string(), "--no-noise"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  auto sa = session::SessionReader::open(a), sb = session::SessionReader::open(b);
  ASSERT_TRUE(sa.hasValue() && sb.hasValue());
  // The hidden lens_distortion is not in session.json, but in truth.
  EXPECT_DOUBLE_EQ(sa->info().camera.intrinsics->distortion[0], -0.05);
  EXPECT_TRUE(sa->truth()[0].effects.contains("lens_distortion"));
  for (size_t i = 0; i < 2; ++i) {
    auto ia = sa->loadImage(sa->frames()[i]), ib = sb->loadImage(sb->frames()[i]);
    ASSERT_TRUE(ia.hasValue() && ib.hasValue());
    EXPECT_EQ(cv::norm(*ia, *ib, cv::NORM_INF), 0.0) << "frame " << i;
    EXPECT_EQ(sb->frames()[i].exposureUs, sa->frames()[i].exposureUs);
  }
}

}  // namespace
}  // namespace blurmatch

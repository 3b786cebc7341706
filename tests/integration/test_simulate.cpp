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


// A scene of minutes of CPU a frame (64 samples a pixel, r = l = 15 px) is
// refused before anything is written, with the estimate and the keys that drive it.
TEST(Simulate, CostlySceneIsRefusedBeforeAnythingIsWritten) {
  test::TempDir dir;
  test::writeText(dir / "heavy.yaml", R"(name: heavy
camera: {width: 640, height: 480, fx: 800.0}
marker: {size_m: 0.10, id: 7}
render: {samples_per_px: 64}
frames:
  - {r_px: 15, l_px: 15, theta_rad: 0.3, rvec: [3.1416, 0, 0], tvec: [0, 0, 0.6]}
)");
  auto r = runBlurmatch({"simulate", "--scene", (dir / "heavy.yaml").string(), "--out", (dir / "out").string()});
  EXPECT_EQ(r.exitCode, 2) << r.err;
  EXPECT_NE(r.err.find("frames[0] would take about"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("s of CPU"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("render.samples_per_px 64"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--force"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "out"));
  auto help = runBlurmatch({"simulate", "--help"});
  EXPECT_NE(help.out.find("--force"), std::string::npos) << help.out;
  // The simulated cameras render the same frames: refused the same way (they used to serve for minutes a frame).
  auto cam = runBlurmatch({"sim-camera", "--scene", (dir / "heavy.yaml").string(), "--address", "127.0.0.1"});
  EXPECT_EQ(cam.exitCode, 2) << cam.err;
  EXPECT_NE(cam.err.find("render.samples_per_px 64"), std::string::npos) << cam.err;
  auto run = runBlurmatch({"run", "--sim", (dir / "heavy.yaml").string(), "--headless", "--out", (dir / "run").string()});
  EXPECT_EQ(run.exitCode, 2) << run.err;
  EXPECT_NE(run.err.find("--force"), std::string::npos) << run.err;
  EXPECT_FALSE(fs::exists(dir / "run" / "session"));
}

size_t occurrences(const std::string& text, const std::string& what) {
  size_t n = 0;
  for (size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

// A reference exposure of 1e-10 us at 1 s (a paper mean of 6e19 e-, beyond
// LLONG_MAX) used to hang in the Poisson draw; overexposure beyond a double gave
// a black frame. Both give saturated
// frames and one warning naming the cause.
TEST(Simulate, AbsurdOverexposureGivesSaturatedFramesAndOneWarning) {
  for (const std::string illumination : {"{reference_exposure_us: 1e-10}",
                                         "{paper_electrons: 1e8, reference_exposure_us: 1e-300}"}) {
    test::TempDir dir;
    test::writeText(dir / "bright.yaml", "name: bright\ncamera: {width: 96, height: 80, fx: 120.0}\n"
                                         "marker: {size_m: 0.10, id: 7}\nillumination: " + illumination + "\n"
                                         "frames:\n"
                                         "  - {r_px: 1, rvec: [3.1416, 0, 0], tvec: [0, 0, 0.6], exposure_us: 1000000}\n"
                                         "  - {r_px: 2, rvec: [3.1416, 0, 0], tvec: [0, 0, 0.6], exposure_us: 2000000}\n");
    const auto out = dir / "out";
    auto r = runBlurmatch({"simulate", "--scene", (dir / "bright.yaml").string(), "--out", out.string()});
    ASSERT_EQ(r.exitCode, 0) << r.err;
    EXPECT_EQ(occurrences(r.err, "beyond the full well"), 1u) << r.err;
    EXPECT_NE(r.err.find("illumination.reference_exposure_us"), std::string::npos) << r.err;
    auto session = session::SessionReader::open(out);
    ASSERT_TRUE(session.hasValue());
    for (const auto& rec : session->frames()) {
      auto img = session->loadImage(rec);
      ASSERT_TRUE(img.hasValue());
      double lo, hi;
      cv::minMaxLoc(*img, &lo, &hi);
      EXPECT_GE(lo, 254) << illumination << " frame " << rec.index << ": not saturated";
    }
  }
}

// simulate --model: a negative or absurdly small shot-noise coefficient is
// refused naming the field (1e-300 used to hang: a gain of 1e300 e-/DN).
TEST(Simulate, CameraModelShotNoiseMustBeUsable) {
  test::TempDir dir;
  for (const std::string shot : {"-0.5", "1e-300"}) {
    test::writeText(dir / "camera.yaml",
                    "format: blurmatch.camera_model/1\n"
                    "camera: {width: 640, height: 480, bit_depth: 8, fx: 800, fy: 800, cx: 319.5, cy: 239.5, "
                    "distortion: [0, 0, 0, 0, 0]}\n"
                    "model: [defocus, motion, pixel_aperture, photometry]\neffects: {}\n"
                    "noise: {read_dn: 0.9, shot_dn2_per_dn: " + shot + "}\n");
    auto r = runBlurmatch({"simulate", "--model", (dir / "camera.yaml").string(), "--out", (dir / "out").string()});
    EXPECT_EQ(r.exitCode, 2) << shot << ": " << r.err;
    EXPECT_NE(r.err.find("noise.shot_dn2_per_dn"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(shot), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(dir / "out"));
  }
}

}  // namespace
}  // namespace blurmatch

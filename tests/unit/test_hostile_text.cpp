// Text readers against every line-ending convention and a byte order mark (an
// OBJ, a calibration, a scene), and simulate --replay's matching of truth lines
// to frames in time linear in the session.
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "acquisition/calibration.h"
#include "hw_sim/scene.h"
#include "hw_sim/simulate.h"
#include "render/objects.h"
#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

namespace fs = std::filesystem;
using test::TempDir;
using test::writeText;

std::string withEnding(std::string lines, const std::string& ending) {
  for (size_t at = lines.find('\n'); at != std::string::npos; at = lines.find('\n', at + ending.size()))
    lines.replace(at, 1, ending);
  return lines;
}

constexpr const char* kQuad = "# a unit square\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n";

TEST(HostileText, AnObjReadsTheSameWithEveryLineEndAndAByteOrderMark) {
  for (const std::string ending : {"\n", "\r\n", "\r"}) {
    for (const std::string bom : {"", "\xEF\xBB\xBF"}) {
      SCOPED_TRACE("line end " + std::to_string(ending.size()) + (bom.empty() ? "" : ", with a BOM"));
      auto o = render::parseObj(bom + withEnding(kQuad, ending), "q.obj");
      ASSERT_TRUE(o) << o.status().toString();
      ASSERT_EQ(o->primitives.size(), 2u);
      EXPECT_EQ(o->primitives[0].origin, cv::Vec3d(0, 0, 0));
      EXPECT_EQ(o->primitives[1].edgeT, cv::Vec3d(0, 1, 0));
    }
  }
  // A BOM before the first vertex: the vertex counts (it was lost, and line 4 blamed).
  auto first = render::parseObj("\xEF\xBB\xBFv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "b.obj");
  ASSERT_TRUE(first) << first.status().toString();
  EXPECT_EQ(first->primitives.size(), 1u);
  // CR-only lines are counted as lines: the bad face is on line 4.
  auto bad = render::parseObj(withEnding("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", "\r"), "c.obj");
  ASSERT_FALSE(bad);
  EXPECT_CONTAINS(bad.status().message(), "c.obj line 4: face index \"9\"");
  // A huge token is quoted short.
  auto huge = render::parseObj("v 0 0 0\nf 1 1 " + std::string(1 << 20, '7') + "\n", "h.obj");
  ASSERT_FALSE(huge);
  EXPECT_LT(huge.status().message().size(), 300u);
}

TEST(HostileText, AnOpenCvCalibrationReadsWithEveryLineEndAndAByteOrderMark) {
  const std::string cal =
      "%YAML:1.0\n---\nimage_width: 1024\nimage_height: 768\n"
      "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
      "   data: [ 1100., 0., 511.5, 0., 1101., 383.5, 0., 0., 1. ]\n"
      "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n"
      "   data: [ -0.1, 0.01, 0.001, -0.002, 0.0003 ]\n";
  TempDir dir;
  for (const std::string ending : {"\n", "\r\n", "\r"}) {
    for (const std::string bom : {"", "\xEF\xBB\xBF"}) {
      SCOPED_TRACE("line end " + std::to_string(ending.size()) + (bom.empty() ? "" : ", with a BOM"));
      writeText(dir / "cal.yaml", bom + withEnding(cal, ending));
      auto k = acquisition::loadIntrinsics(dir / "cal.yaml", 1024, 768);
      ASSERT_TRUE(k) << k.status().toString();
      EXPECT_DOUBLE_EQ(k->fy, 1101.0);
      EXPECT_DOUBLE_EQ(k->distortion[4], 0.0003);
    }
  }
}

TEST(HostileText, ASceneReadsTheSameWithCrLineEnds) {
  const std::string scene =
      "name: cr\ncamera: {width: 64, height: 48, fx: 80, fy: 80, bit_depth: 8}\nmarker: {size_m: 0.1, id: 7}\n"
      "frames:\n  - {r_px: 1.0, l_px: 0.5, rvec: [3.1416, 0, 0], tvec: [0, 0, 0.6]}\n"
      "  - {r_px: 2.0, l_px: 1.5, rvec: [3.1416, 0, 0], tvec: [0, 0, 0.6]}\n";
  auto lf = hwsim::parseScene(scene, "lf.yaml");
  ASSERT_TRUE(lf) << lf.status().toString();
  auto cr = hwsim::parseScene("\xEF\xBB\xBF" + withEnding(scene, "\r"), "cr.yaml");
  ASSERT_TRUE(cr) << cr.status().toString();
  ASSERT_EQ(cr->frames.size(), 2u);
  EXPECT_EQ(cr->frames[1].lPx, 1.5);
  EXPECT_EQ(cr->camera.width, lf->camera.width);
}

// simulate --replay looks up each truth line's frame: 300,000 of each were 4.5e10
// steps of a walk over frames.jsonl (many minutes) before the first check. Each
// frame here takes its exposure and timestamp from its own frames.jsonl line, and
// the last one (not in frames.jsonl) from its truth line.
TEST(HostileText, AReplayMatchesHundredsOfThousandsOfFramesByIndexInOnePass) {
  TempDir dir;
  writeText(dir / "session.json",
            R"({"format": "blurmatch.session/1", "source": "hw_sim:big",
                "camera": {"width": 64, "height": 48, "bit_depth": 8, "fx": 80.0, "fy": 80.0, "cx": 31.5, "cy": 23.5},
                "marker": {"size_m": 0.1, "id": 7}})");
  constexpr int kFrames = 300'000;
  std::string frames, truth;
  frames.reserve(size_t(kFrames) * 90);
  truth.reserve(size_t(kFrames) * 110);
  for (int i = 0; i < kFrames; ++i) {
    const std::string n = std::to_string(i);
    if (i + 1 < kFrames)
      frames += "{\"index\":" + n + ",\"status\":\"missing\",\"exposure_us\":" + std::to_string(1000 + i) +
                ",\"timestamp_ns\":" + n + "}\n";
    truth += "{\"index\":" + n + ",\"r_px\":1,\"l_px\":0.5,\"theta_rad\":0,\"rvec\":[3.1416,0,0],\"tvec\":[0,0,0.6]," +
             (i + 1 < kFrames ? "" : "\"exposure_us\":5,") + "\"effects\":{}}\n";
  }
  writeText(dir / "frames.jsonl", frames);
  writeText(dir / "truth.jsonl", truth);
  auto scene = hwsim::sceneFromSession(dir.path());
  ASSERT_TRUE(scene) << scene.status().toString();
  ASSERT_EQ(scene->frames.size(), size_t(kFrames));
  EXPECT_EQ(scene->frames[0].exposureUs, 1000.0);
  EXPECT_EQ(scene->frames[123'456].exposureUs, 1000.0 + 123'456);
  EXPECT_EQ(scene->frames[123'456].timestampNs, 123'456);
  EXPECT_EQ(scene->frames.back().exposureUs, 5.0);
}

}  // namespace
}  // namespace blurmatch

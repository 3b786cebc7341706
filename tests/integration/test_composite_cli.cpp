// `blurmatch composite`: one PNG per frame with the session frame's name and
// size plus contact.png; the CPU path without a display (said once); frames
// that cannot be composited copied through; clear errors for bad objects.
#include <cstdlib>
#include <filesystem>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "config/files.h"
#include "session/session.h"
#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

namespace fs = std::filesystem;
using test::runBlurmatch;

class CompositeCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new test::TempDir("blurmatch-composite");
    const auto r = runBlurmatch({"simulate", "--out", (dir_->path() / "sess").string(), "--jobs", "2"});
    ASSERT_EQ(r.exitCode, 0) << r.err;
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static fs::path session() { return dir_->path() / "sess"; }
  static test::TempDir* dir_;
};
test::TempDir* CompositeCli::dir_ = nullptr;

TEST_F(CompositeCli, WritesEveryFrameAndAContactSheet) {
  const fs::path out = dir_->path() / "twin";
  const auto r = runBlurmatch({"composite", session().string(), "--object", "twin", "--out", out.string(), "--cpu"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_NE(r.out.find("composited"), std::string::npos) << r.out;
  auto reader = session::SessionReader::open(session());
  ASSERT_TRUE(reader.hasValue());
  int changed = 0;
  for (const auto& f : reader->frames()) {
    const fs::path p = out / session::frameFileName(f.index);
    auto written = readPngGray(p);
    ASSERT_TRUE(written.hasValue()) << p;
    auto original = reader->loadImage(f);
    ASSERT_TRUE(original.hasValue());
    EXPECT_EQ(written->size(), original->size());
    EXPECT_EQ(written->type(), original->type());
    if (cv::norm(*written, *original, cv::NORM_INF) > 50) ++changed;
  }
  EXPECT_GE(changed, static_cast<int>(reader->frames().size()) - 2);  // a frame or two may not estimate
  EXPECT_TRUE(fs::exists(out / "contact.png"));
}

TEST_F(CompositeCli, WithoutADisplayUsesTheCpuPathAndSaysSoOnce) {
  const char* old = std::getenv("DISPLAY");
  const std::string saved = old ? old : "";
  unsetenv("DISPLAY");
  const fs::path out = dir_->path() / "nodisplay";
  const auto r = runBlurmatch({"composite", session().string(), "--object", "cube", "--blur", "none", "--out", out.string()});
  if (!saved.empty()) setenv("DISPLAY", saved.c_str(), 1);
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const size_t first = r.err.find("using the CPU path");
  ASSERT_NE(first, std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("using the CPU path", first + 1), std::string::npos);
  EXPECT_NE(r.out.find("CPU"), std::string::npos);
}

TEST_F(CompositeCli, TakesAnEstimateFileAndCopiesFramesItCannotUse) {
  const fs::path est = dir_->path() / "est.json";
  // One frame estimated ok, the other marked not ok.
  test::writeText(est,
                  "{\"psf_family\": \"paper\", \"frames\": [{\"index\": 0, \"status\": \"ok\", \"marker_id\": 7,"
                  " \"psf\": {\"r_px\": 1.0, \"l_px\": 0.5, \"theta_rad\": 0.2},"
                  " \"pose\": {\"rvec\": [3.1416, 0, 0], \"tvec\": [0, 0, 0.6]},"
                  " \"corners_px\": [[253.0, 173.0], [386.0, 173.0], [386.0, 306.0], [253.0, 306.0]]},"
                  " {\"index\": 1, \"status\": \"no_marker\", \"message\": \"none found\"}]}");
  const fs::path out = dir_->path() / "fromfile";
  const auto r = runBlurmatch({"composite", session().string(), "--object", "twin:-1.6,0", "--estimate", est.string(),
                               "--out", out.string(), "--cpu", "--noise", "none"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_NE(r.err.find("frame 1: estimate no_marker"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("frame 2: estimate no_estimate"), std::string::npos) << r.err;
  EXPECT_NE(r.out.find("psf paper"), std::string::npos) << r.out;
  auto reader = session::SessionReader::open(session());
  ASSERT_TRUE(reader.hasValue());
  auto copied = readPngGray(out / "frames/000001.png");
  auto original = reader->loadImage(reader->frames()[1]);
  ASSERT_TRUE(copied.hasValue() && original.hasValue());
  EXPECT_EQ(cv::norm(*copied, *original, cv::NORM_INF), 0.0);
  auto drawn = readPngGray(out / "frames/000000.png");
  auto first = reader->loadImage(reader->frames()[0]);
  ASSERT_TRUE(drawn.hasValue() && first.hasValue());
  EXPECT_GT(cv::norm(*drawn, *first, cv::NORM_INF), 50.0);
  // --psf contradicting the file's family is bad usage.
  const auto clash = runBlurmatch({"composite", session().string(), "--object", "twin", "--estimate", est.string(),
                                   "--psf", "exact", "--out", out.string(), "--cpu"});
  EXPECT_EQ(clash.exitCode, 2);
  EXPECT_NE(clash.err.find("paper"), std::string::npos) << clash.err;
}

TEST_F(CompositeCli, BadObjectsAreUsageErrorsNamingTheProblem) {
  const fs::path out = dir_->path() / "bad";
  auto r = runBlurmatch({"composite", session().string(), "--object", "sphere", "--out", out.string(), "--cpu"});
  EXPECT_EQ(r.exitCode, 2);
  EXPECT_NE(r.err.find("sphere"), std::string::npos) << r.err;
  const fs::path obj = dir_->path() / "broken.obj";
  test::writeText(obj, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n");
  r = runBlurmatch({"composite", session().string(), "--object", obj.string(), "--out", out.string(), "--cpu"});
  EXPECT_EQ(r.exitCode, 2);
  EXPECT_NE(r.err.find("broken.obj line 4"), std::string::npos) << r.err;
}

TEST_F(CompositeCli, DrawsAnObjMesh) {
  const fs::path obj = dir_->path() / "pyramid.obj";
  test::writeText(obj,
                  "v 1.1 -0.4 0\nv 1.9 -0.4 0\nv 1.9 0.4 0\nv 1.1 0.4 0\nv 1.5 0 0.8\n"
                  "f 1 2 5\nf 2 3 5\nf 3 4 5\nf 4 1 5\nf 4 3 2 1\n");
  const fs::path out = dir_->path() / "mesh";
  const auto r = runBlurmatch({"composite", session().string(), "--object", obj.string(), "--out", out.string(), "--cpu"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_NE(r.out.find("pyramid.obj"), std::string::npos) << r.out;
  auto drawn = readPngGray(out / "frames/000000.png");
  ASSERT_TRUE(drawn.hasValue());
}

TEST_F(CompositeCli, AModelFileMatchesItsResponseCurveAndVignettingEachSwitchable) {
  // What `blurmatch diagnose --json` writes about a camera with a response curve and vignetting.
  const fs::path model = dir_->path() / "diagnosis.json";
  test::writeText(model, R"({"model": ["defocus", "motion", "pixel_aperture", "photometry", "response_curve",
    "vignetting"], "params": {"response_curve": {"gamma": 1.8, "gamma_sigma": 0.01},
    "vignetting": {"k1": -0.2, "k1_sigma": 0.01, "k2": 0.0, "k2_sigma": 0.01}}})");
  const fs::path plain = dir_->path() / "m-plain", both = dir_->path() / "m-both", resp = dir_->path() / "m-resp";
  const std::vector<std::string> base = {"composite", session().string(), "--object", "twin", "--cpu", "--noise", "none"};
  auto with = [&](std::vector<std::string> extra, const fs::path& out) {
    std::vector<std::string> args = base;
    args.insert(args.end(), extra.begin(), extra.end());
    args.insert(args.end(), {"--out", out.string()});
    return runBlurmatch(args);
  };
  const auto r0 = with({}, plain);
  const auto r1 = with({"--model", model.string()}, both);
  const auto r2 = with({"--model", model.string(), "--vignetting", "none"}, resp);
  ASSERT_EQ(r0.exitCode, 0) << r0.err;
  ASSERT_EQ(r1.exitCode, 0) << r1.err;
  ASSERT_EQ(r2.exitCode, 0) << r2.err;
  EXPECT_NE(r1.out.find("response_curve gamma 1.8"), std::string::npos) << r1.out;
  EXPECT_NE(r1.out.find("vignetting k1 -0.2"), std::string::npos) << r1.out;
  EXPECT_NE(r2.out.find("response_curve gamma 1.8"), std::string::npos) << r2.out;
  EXPECT_EQ(r2.out.find("vignetting k1"), std::string::npos) << r2.out;
  // The three differ where the object is.
  auto reader = session::SessionReader::open(session());
  ASSERT_TRUE(reader.hasValue());
  const auto name = session::frameFileName(reader->frames().front().index);
  auto a = readPngGray(plain / name), b = readPngGray(both / name), c = readPngGray(resp / name);
  ASSERT_TRUE(a.hasValue() && b.hasValue() && c.hasValue());
  EXPECT_GT(cv::norm(*a, *b, cv::NORM_L1), 1000.0);
  EXPECT_GT(cv::norm(*b, *c, cv::NORM_L1), 100.0);

  test::writeText(dir_->path() / "bad.json", "{\"frames\": []}");
  const auto bad = with({"--model", (dir_->path() / "bad.json").string()}, dir_->path() / "m-bad");
  EXPECT_EQ(bad.exitCode, 2);
  EXPECT_NE(bad.err.find("bad.json: not `blurmatch diagnose --json` output"), std::string::npos) << bad.err;
}


// 1,024 frame-filling triangles at 16 x 16 samples: minutes a frame on the CPU
// path. Each frame is refused before it is drawn, copied through with the
// estimate as its reason; --force is the way past it.
TEST_F(CompositeCli, CpuPathRefusesAFrameBeyondItsCostBound) {
  const fs::path obj = dir_->path() / "filling.obj";
  std::string text;
  for (int k = 0; k < 1024; ++k) {
    const std::string z = std::to_string(0.0005 * k);
    text += "v -4 -4 " + z + "\nv 12 -4 " + z + "\nv -4 12 " + z + "\n";
  }
  for (int k = 0; k < 1024; ++k)
    text += "f " + std::to_string(3 * k + 1) + " " + std::to_string(3 * k + 2) + " " + std::to_string(3 * k + 3) + "\n";
  test::writeText(obj, text);
  const fs::path out = dir_->path() / "filling";
  const auto r = runBlurmatch({"composite", session().string(), "--object", obj.string(), "--out", out.string(),
                               "--cpu", "--samples", "16"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_NE(r.err.find("s of CPU"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--force"), std::string::npos) << r.err;
  auto index = test::readText(out / "composite.json");
  const auto j = nlohmann::json::parse(index);
  EXPECT_EQ(j["composited"], 0);
  EXPECT_GT(j["copied"].get<int>(), 0);
  EXPECT_TRUE(fs::exists(out / "contact.png"));
  auto help = runBlurmatch({"composite", "--help"});
  EXPECT_NE(help.out.find("--force"), std::string::npos);
}

// A valid 4 x 32768 frame: contact.png is a small sheet (its thumbnail 1 x 320),
// not a 320 x 2.6 million one that PNG cannot hold.
TEST_F(CompositeCli, ContactSheetOfAnExtremeAspectIsWritten) {
  session::SessionInfo info;
  info.source = "test:tall";
  info.camera.width = 4;
  info.camera.height = 32768;
  info.camera.bitDepth = 8;
  info.camera.pixelFormat = "Mono8";
  session::Intrinsics in;
  in.fx = in.fy = 1000, in.cx = 1.5, in.cy = 16383.5;  // fx at least 0.005 of the longer side (validators)
  info.camera.intrinsics = in;
  session::MarkerInfo m;
  m.sizeM = 0.1;
  info.marker = m;
  const fs::path sess = dir_->path() / "tall";
  {
    auto writer = session::SessionWriter::create(sess, info);
    ASSERT_TRUE(writer) << writer.status().toString();
    cv::Mat image(32768, 4, CV_8UC1, cv::Scalar(128));
    session::FrameRecord f;
    f.index = 0;
    f.timestampNs = 1700000000000000000LL;
    f.exposureUs = 8000;
    f.status = "ok";
    ASSERT_TRUE((*writer)->writeFrame(f, &image));
    ASSERT_TRUE((*writer)->close());
  }
  const fs::path out = dir_->path() / "tall-out";
  const auto r = runBlurmatch({"composite", sess.string(), "--object", "twin", "--out", out.string(), "--cpu"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  auto sheet = readPngGray(out / "contact.png");
  ASSERT_TRUE(sheet.hasValue()) << sheet.status().message();
  EXPECT_LE(sheet->rows, 320 + 8);
  EXPECT_LE(sheet->cols, 16);
}

}  // namespace
}  // namespace blurmatch

// The realism check on a colour camera: hw_sim renders a BayerRG8 frame of
// the marker (frame A, with noise) and, as the "real twin", the same marker
// moved by the twin's offset in its own plane (frame B, without noise), through
// a lens with axial and lateral chromatic aberration, a coloured light and the
// camera's white balance. blurmatch estimates frame A on its raw mosaic
// (estimation/colour: green's r, l, theta and pose, R's and B's r and lateral
// magnification), composites the virtual twin into the mosaic, each channel
// with its own PSF and magnification and the marker's levels of that channel,
// and again with green's PSF for every channel; both are compared with B per
// channel, on that channel's sites of the twin's quiet zone. Goal: RMS per
// channel <= 1.5 sigma (the frame's noise on that channel's paper plateau);
// with one PSF for all channels, R's and B's RMS at least twice as large
// (green's is the same both ways).
#include <cmath>
#include <cstdlib>
#include <iostream>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "config/files.h"
#include "estimation/colour/bayer_estimate.h"
#include "hw_sim/scene.h"
#include "hw_sim/simulate.h"
#include "render/compositor.h"
#include "render/frame_levels.h"
#include "render/gl_compositor.h"
#include "render/gl_probe.h"
#include "render/live_window.h"
#include "session/session.h"
#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

namespace fs = std::filesystem;

constexpr double kDx = 1.6;
constexpr double kSizeM = 0.1;
constexpr double kF = 1250, kCx = 511.5, kCy = 383.5;

std::string sceneYaml(const cv::Vec3d& rvec, const cv::Vec3d& tvecA, const cv::Vec3d& tvecB) {
  std::ostringstream s;
  s.precision(12);
  auto frame = [&](const cv::Vec3d& t) {
    s << "  - {r_px: 1.0, l_px: 1.5, theta_rad: 0.4, rvec: [" << rvec[0] << ", " << rvec[1] << ", " << rvec[2]
      << "], tvec: [" << t[0] << ", " << t[1] << ", " << t[2] << "], exposure_us: 8000, defocus_sign: 1}\n";
  };
  // colour.yaml's camera, with a stronger chromatic aberration: R 2.5 px of
  // defocus where G has 1 and B 0.2; R magnified and B shrunk by 0.3 %.
  s << "name: colour_realism\nseed: 11\n"
       "camera: {width: 1024, height: 768, fx: 1250.0, fy: 1250.0, cx: 511.5, cy: 383.5,\n"
       "         distortion: [0, 0, 0, 0, 0], pixel_format: BayerRG8}\n"
       "marker: {size_m: 0.10, id: 7, ink_albedo: 0.05, paper_albedo: 0.85, background_albedo: 0.30}\n"
       "illumination: {paper_electrons: 6000, reference_exposure_us: 8000, colour: [1.15, 1.0, 0.7]}\n"
       "noise: {enabled: true, full_well_e: 10000, read_noise_e: 5.0}\n"
       "effects:\n"
       "  chromatic_aberration: {axial_px: [1.5, -1.2], lateral: [0.003, -0.003]}\n"
       "  white_balance: {gains: [0.87, 1.43]}\n"
       "frames:\n";
  frame(tvecA);
  frame(tvecB);
  return s.str();
}

struct Channels {
  std::array<double, 3> rms{}, rmsGreenPsf{}, sigma{};
  std::optional<std::array<double, 3>> rmsGl;
};

TEST(CompositeColour, TwinInABayerMosaicMatchesTheRealTwinPerChannel) {
  const cv::Vec3d rvec(3.1, 0.15, 0.05);
  const cv::Vec3d tvecA(-0.02, 0.01, 0.62);
  cv::Matx33d R;
  cv::Rodrigues(rvec, R);
  const cv::Vec3d tvecB = tvecA + R * cv::Vec3d(kDx * kSizeM, 0, 0);
  auto scene = hwsim::parseScene(sceneYaml(rvec, tvecA, tvecB), "colour realism scene");
  ASSERT_TRUE(scene.hasValue()) << scene.status().message();
  auto a = hwsim::renderFrameImage(*scene, scene->frames[0], true);
  auto b = hwsim::renderFrameImage(*scene, scene->frames[1], false);
  ASSERT_TRUE(a.hasValue() && b.hasValue());
  ASSERT_EQ(a->type(), CV_8UC1);

  estimation::EstimatorOptions opt;
  opt.expectedId = 7;
  opt.intervals = false;
  const estimation::CameraModel cam{kF, kF, kCx, kCy, {}};
  estimation::colour::ColourOptions colour;
  colour.pattern = BayerPattern::kRG;
  const auto e = estimation::colour::estimateBayerFrame(*a, &cam, kSizeM, opt, colour);
  ASSERT_EQ(e.green.status, "ok") << e.green.message;
  ASSERT_TRUE(e.green.pose.has_value());
  ASSERT_TRUE(e.colour.has_value());
  ASSERT_EQ(e.colour->red.status, "ok") << e.colour->red.message;
  ASSERT_EQ(e.colour->blue.status, "ok") << e.colour->blue.message;

  render::BayerRequest req;
  req.camera = render::RenderCamera{1024, 768, kF, kF, kCx, kCy, {}};
  req.pose = {e.green.pose->rvec, e.green.pose->tvec, kSizeM};
  req.pattern = BayerPattern::kRG;
  const estimation::colour::ChannelEstimate* rb[3] = {&e.colour->red, nullptr, &e.colour->blue};
  for (int c = 0; c < 3; ++c) {
    auto& ch = req.channels[static_cast<size_t>(c)];
    ch.blur = {render::PsfKind::kExact, e.green.psf.rPx, e.green.psf.lPx, e.green.psf.thetaRad};
    if (rb[c]) {
      ch.blur.rPx = rb[c]->rPx;
      ch.lateral = std::isfinite(rb[c]->lateral) ? rb[c]->lateral : 0.0;
    }
    auto levels = render::measureMarkerLevels(*a, e.green.corners, ch.blur.rPx + ch.blur.lPx,
                                              render::bayerSites(BayerPattern::kRG, c));
    ASSERT_TRUE(levels.hasValue()) << levels.status().message();
    ch.levels = *levels;
  }
  render::BayerRequest greenPsf = req;
  for (auto& ch : greenPsf.channels) {
    ch.blur = req.channels[1].blur;
    ch.lateral = 0;
  }
  const render::VirtualObject twin = render::makeTwin(kDx, 0, 7);
  const render::CompositeOptions options;  // blur, 4 x 4 samples, no noise: the model's error alone
  auto c1 = render::compositeBayerFrame(*a, 255, twin, req, options, nullptr);
  auto c0 = render::compositeBayerFrame(*a, 255, twin, greenPsf, options, nullptr);
  ASSERT_TRUE(c1.hasValue()) << c1.status().message();
  ASSERT_TRUE(c0.hasValue()) << c0.status().message();
  std::optional<cv::Mat> cGl;
  if (render::probeOpenGl()) {
    auto gl = render::GlCompositor::create();
    ASSERT_TRUE(gl.hasValue()) << gl.status().message();
    auto g = render::compositeBayerFrame(*a, 255, twin, req, options, gl->get());
    ASSERT_TRUE(g.hasValue()) << g.status().message();
    EXPECT_TRUE(g->usedGl);
    cGl = g->image;
    EXPECT_LE(cv::norm(*cGl, c1->image, cv::NORM_INF), 1.0);  // the two paths agree to 1 DN
  } else {
    std::cout << "[colour realism] no OpenGL 3.3 core here: the GL path is not compared\n";
  }

  // The twin's quiet zone, through the true pose (green's image).
  std::vector<cv::Point3d> q;
  for (auto [x, y] : {std::pair{-0.75, 0.75}, {0.75, 0.75}, {0.75, -0.75}, {-0.75, -0.75}})
    q.emplace_back((kDx + x) * kSizeM, y * kSizeM, 0);
  std::vector<cv::Point2d> px;
  cv::projectPoints(q, rvec, tvecA, cv::Matx33d(kF, 0, kCx, 0, kF, kCy, 0, 0, 1), cv::noArray(), px);
  std::vector<cv::Point> poly;
  for (const auto& p : px) poly.emplace_back(static_cast<int>(std::lround(p.x)), static_cast<int>(std::lround(p.y)));
  cv::Mat zone = cv::Mat::zeros(768, 1024, CV_8UC1);
  cv::fillConvexPoly(zone, poly, cv::Scalar(255));
  auto rms = [&](const cv::Mat& img, int c) {
    const render::SiteMask sites = render::bayerSites(BayerPattern::kRG, c);
    double sum = 0;
    int n = 0;
    for (int y = 0; y < img.rows; ++y)
      for (int x = 0; x < img.cols; ++x) {
        if (!zone.at<uint8_t>(y, x) || !render::onSite(sites, x, y)) continue;
        const double d = double(img.at<uint8_t>(y, x)) - double(b->at<uint8_t>(y, x));
        sum += d * d;
        ++n;
      }
    return std::sqrt(sum / std::max(1, n));
  };
  Channels o;
  const char* names[3] = {"R", "G", "B"};
  std::ostringstream report;
  report << "[colour realism] green r " << e.green.psf.rPx << " l " << e.green.psf.lPx << " theta "
         << e.green.psf.thetaRad << " (truth r 1, l 1.5, theta 0.4); R r " << e.colour->red.rPx << " lateral "
         << e.colour->red.lateral << " (truth 2.5, 0.003); B r " << e.colour->blue.rPx << " lateral "
         << e.colour->blue.lateral << " (truth 0.2, -0.003)\n";
  for (int c = 0; c < 3; ++c) {
    o.rms[c] = rms(c1->image, c);
    o.rmsGreenPsf[c] = rms(c0->image, c);
    o.sigma[c] = req.channels[static_cast<size_t>(c)].levels.paperSigma;
    report << "[colour realism] " << names[c] << ": paper " << req.channels[c].levels.levels.paperLevel << " ink "
           << req.channels[c].levels.levels.inkLevel << " DN, sigma " << o.sigma[c] << " DN; RMS vs real twin: own PSF "
           << o.rms[c] << " DN (" << o.rms[c] / o.sigma[c] << " sigma), green's PSF " << o.rmsGreenPsf[c] << " DN ("
           << o.rmsGreenPsf[c] / o.sigma[c] << " sigma)";
    if (cGl) report << ", GL path " << rms(*cGl, c) << " DN";
    report << "\n";
  }
  std::cout << report.str();
  for (int c = 0; c < 3; ++c) {
    ASSERT_GT(o.sigma[c], 0.5) << names[c];
    EXPECT_LE(o.rms[c], 1.5 * o.sigma[c]) << names[c];
    if (cGl) EXPECT_LE(rms(*cGl, c), 1.5 * o.sigma[c]) << names[c] << " (GL)";
  }
  // One PSF for all channels: R and B at least twice as far from the real twin.
  EXPECT_GE(o.rmsGreenPsf[0], 2.0 * o.rms[0]);
  EXPECT_GE(o.rmsGreenPsf[2], 2.0 * o.rms[2]);
  EXPECT_NEAR(o.rmsGreenPsf[1], o.rms[1], 1e-9);  // green is drawn the same both ways

  // With the frame's noise matched: each channel's sites get noise between
  // that channel's ink and paper sigmas (the difference from the noise-free
  // composite, over the zone's sites of the channel).
  render::CompositeOptions noisy;
  noisy.matchNoise = true;
  noisy.noiseSeed = 3;
  auto cn = render::compositeBayerFrame(*a, 255, twin, req, noisy, nullptr);
  ASSERT_TRUE(cn.hasValue()) << cn.status().message();
  for (int c = 0; c < 3; ++c) {
    const render::SiteMask sites = render::bayerSites(BayerPattern::kRG, c);
    double sum = 0;
    int n = 0;
    for (int y = 0; y < 768; ++y)
      for (int x = 0; x < 1024; ++x) {
        if (!zone.at<uint8_t>(y, x) || !render::onSite(sites, x, y)) continue;
        const double d = double(cn->image.at<uint8_t>(y, x)) - double(c1->image.at<uint8_t>(y, x));
        sum += d * d;
        ++n;
      }
    const double added = std::sqrt(sum / std::max(1, n));
    const auto& lv = req.channels[static_cast<size_t>(c)].levels;
    std::cout << "[colour realism] " << names[c] << ": noise added " << added << " DN (ink sigma " << lv.inkSigma
              << ", paper sigma " << lv.paperSigma << ")\n";
    EXPECT_GE(added, 0.8 * std::min(lv.inkSigma, lv.paperSigma)) << names[c];
    EXPECT_LE(added, 1.2 * std::max(lv.inkSigma, lv.paperSigma)) << names[c];
  }

  if (const char* dir = std::getenv("BLURMATCH_REALISM_OUT")) {
    // Demosaiced as every display of a frame is: the real twin | own PSF | green's PSF.
    const cv::Rect box = cv::boundingRect(poly) & cv::Rect(0, 0, 1024, 768);
    std::vector<cv::Mat> tiles;
    for (const cv::Mat* m : {&*b, &c1->image, &c0->image}) {
      auto bgr = render::displayBgr(*m, "BayerRG8", 255);
      ASSERT_TRUE(bgr.hasValue());
      tiles.push_back((*bgr)(box).clone());
    }
    cv::Mat row;
    cv::hconcat(tiles, row);
    cv::Mat big;
    cv::resize(row, big, cv::Size(), 2, 2, cv::INTER_NEAREST);
    ASSERT_TRUE(writePngBgr(std::filesystem::path(dir) / "colour_twin.png", big).isOk());
  }
}

// The textured grid cube on both paths, into a Bayer mosaic and a monochrome
// frame: the GL path (its texture lookup the GLSL twin of sampleTexture)
// agrees with the CPU path to 1 DN.
TEST(CompositeColour, TexturedCubeAgreesOnBothPaths) {
  if (!render::probeOpenGl()) GTEST_SKIP() << "no OpenGL 3.3 core here (run under xvfb-run -a)";
  auto cube = render::loadObj(test::sourceDir() / "examples" / "objects" / "grid_cube.obj");
  ASSERT_TRUE(cube.hasValue()) << cube.status().message();
  auto gl = render::GlCompositor::create();
  ASSERT_TRUE(gl.hasValue()) << gl.status().message();
  render::BayerRequest req;
  req.camera = render::RenderCamera{640, 480, 800, 800, 319.5, 239.5, {}};
  req.pose = {{3.0, -0.2, 0.1}, {-0.07, 0.02, 0.58}, kSizeM};
  req.pattern = BayerPattern::kRG;
  const double m[3] = {0.002, 0, -0.002}, r[3] = {2.2, 1.0, 0.4};
  for (int c = 0; c < 3; ++c) {
    auto& ch = req.channels[static_cast<size_t>(c)];
    ch.blur = {render::PsfKind::kExact, r[c], 1.5, 0.4};
    ch.lateral = m[c];
    ch.levels.levels = {8.0 + c, 130.0 + 20 * c};
  }
  const cv::Mat mosaic(480, 640, CV_8UC1, cv::Scalar(60));
  const render::CompositeOptions options;
  auto cpu = render::compositeBayerFrame(mosaic, 255, *cube, req, options, nullptr);
  auto onGl = render::compositeBayerFrame(mosaic, 255, *cube, req, options, gl->get());
  ASSERT_TRUE(cpu.hasValue()) << cpu.status().message();
  ASSERT_TRUE(onGl.hasValue()) << onGl.status().message();
  EXPECT_TRUE(onGl->usedGl);
  EXPECT_GT(cv::norm(cpu->image, mosaic, cv::NORM_INF), 50);  // the cube is there
  EXPECT_LE(cv::norm(cpu->image, onGl->image, cv::NORM_INF), 1.0);
  // Monochrome: the albedo's luminance times the texture's.
  render::CompositeRequest mono{req.camera, req.pose, req.channels[1].blur, req.channels[1].levels};
  auto cpuMono = render::compositeFrame(mosaic, 255, *cube, mono, options, nullptr);
  auto glMono = render::compositeFrame(mosaic, 255, *cube, mono, options, gl->get());
  ASSERT_TRUE(cpuMono.hasValue() && glMono.hasValue());
  EXPECT_TRUE(glMono->usedGl);
  EXPECT_LE(cv::norm(cpuMono->image, glMono->image, cv::NORM_INF), 1.0);
}

// `blurmatch composite` on a Bayer session as a user runs it: a small colour
// scene simulated, the shipped grid cube (OBJ, MTL, texture) composited: every
// frame composited into the raw mosaic (the session's size and type), a
// demosaiced preview and contact sheet; the twin drawn from an estimate file
// gives the same frames as the twin estimated here; --colour-psf green changes
// only the R and B sites.
TEST(CompositeColourCli, GridCubeIntoASimulatedBayerSession) {
  test::TempDir dir;
  test::writeText(dir / "scene.yaml",
                  "name: colour_small\nseed: 5\n"
                  "camera: {width: 640, height: 480, fx: 800.0, fy: 800.0, cx: 319.5, cy: 239.5,\n"
                  "         distortion: [0, 0, 0, 0, 0], pixel_format: BayerRG8}\n"
                  "marker: {size_m: 0.10, id: 7, ink_albedo: 0.05, paper_albedo: 0.85, background_albedo: 0.30}\n"
                  "illumination: {paper_electrons: 6000, reference_exposure_us: 8000, colour: [1.15, 1.0, 0.7]}\n"
                  "noise: {enabled: true, full_well_e: 10000, read_noise_e: 5.0}\n"
                  "effects:\n"
                  "  chromatic_aberration: {axial_px: [1.2, -0.8], lateral: [0.002, -0.002]}\n"
                  "  white_balance: {gains: [0.87, 1.43]}\n"
                  "frames:\n"
                  "  - {r_px: 1.0, l_px: 1.0, theta_rad: 0.3, rvec: [3.0, 0.1, 0.1], tvec: [-0.06, 0.0, 0.55], "
                  "exposure_us: 8000, defocus_sign: 1}\n"
                  "  - {r_px: 0.5, l_px: 2.0, theta_rad: 1.0, rvec: [3.1, -0.1, 0.0], tvec: [-0.05, 0.02, 0.6], "
                  "exposure_us: 8000, defocus_sign: 1}\n");
  const fs::path s = dir / "s";
  auto sim = test::runBlurmatch({"simulate", "--scene", (dir / "scene.yaml").string(), "--out", s.string(), "--jobs", "2"});
  ASSERT_EQ(sim.exitCode, 0) << sim.err;
  const std::string cube = (test::sourceDir() / "examples" / "objects" / "grid_cube.obj").string();
  auto r = test::runBlurmatch({"composite", s.string(), "--object", cube, "--out", (dir / "cube").string(), "--cpu"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_NE(r.out.find("Bayer RG"), std::string::npos) << r.out;
  const auto index = nlohmann::json::parse(test::readText(dir / "cube" / "composite.json"));
  EXPECT_EQ(index["composited"], 2) << index.dump();
  for (int i = 0; i < 2; ++i) {
    auto original = readPngGray(s / session::frameFileName(i));
    auto drawn = readPngGray(dir / "cube" / session::frameFileName(i));
    ASSERT_TRUE(original.hasValue() && drawn.hasValue());
    EXPECT_EQ(drawn->type(), original->type());
    EXPECT_EQ(drawn->size(), original->size());
    EXPECT_GT(cv::norm(*drawn, *original, cv::NORM_INF), 50);
    auto preview = readPngBgr(dir / "cube" / index["frames"][i]["preview"].get<std::string>());
    ASSERT_TRUE(preview.hasValue()) << preview.status().message();
    EXPECT_EQ(preview->size(), original->size());
  }
  auto sheet = readPngInfo(dir / "cube" / "contact.png");
  ASSERT_TRUE(sheet.hasValue());
  EXPECT_EQ(sheet->channels, 3);

  // The twin, estimated here and read from `estimate --json`: the same frames.
  auto est = test::runBlurmatch({"estimate", s.string(), "--json", (dir / "e.json").string()});
  ASSERT_EQ(est.exitCode, 0) << est.err;
  auto here = test::runBlurmatch({"composite", s.string(), "--object", "twin", "--out", (dir / "t1").string(), "--cpu"});
  auto file = test::runBlurmatch({"composite", s.string(), "--object", "twin", "--estimate", (dir / "e.json").string(),
                                  "--out", (dir / "t2").string(), "--cpu"});
  auto green = test::runBlurmatch({"composite", s.string(), "--object", "twin", "--colour-psf", "green", "--out",
                                   (dir / "t3").string(), "--cpu"});
  ASSERT_EQ(here.exitCode, 0) << here.err;
  ASSERT_EQ(file.exitCode, 0) << file.err;
  ASSERT_EQ(green.exitCode, 0) << green.err;
  auto a = readPngGray(dir / "t1" / session::frameFileName(0));
  auto b = readPngGray(dir / "t2" / session::frameFileName(0));
  auto g = readPngGray(dir / "t3" / session::frameFileName(0));
  ASSERT_TRUE(a.hasValue() && b.hasValue() && g.hasValue());
  EXPECT_EQ(cv::norm(*a, *b, cv::NORM_INF), 0);
  int rbChanged = 0, gChanged = 0;
  for (int y = 0; y < a->rows; ++y)
    for (int x = 0; x < a->cols; ++x) {
      if (a->at<uint8_t>(y, x) == g->at<uint8_t>(y, x)) continue;
      ((x + y) % 2 == 1 ? gChanged : rbChanged)++;
    }
  EXPECT_GT(rbChanged, 100);
  EXPECT_EQ(gChanged, 0);
}

}  // namespace
}  // namespace blurmatch

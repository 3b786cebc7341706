// The realism check: hw_sim renders the marker (frame A, with
// noise) and, as the "real twin", the same marker moved by the twin's offset in
// its own plane (frame B, without noise): physically the same as a second
// printed marker there. blurmatch estimates frame A, composites the virtual
// twin over it with the estimated blur and without, and both are compared with
// B over the twin's quiet zone. Goal: RMS with blur <= 1.5 sigma (the frame's
// noise on the paper plateau), without blur >= twice that.
#include <cmath>
#include <cstdlib>
#include <optional>
#include <iostream>
#include <sstream>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "config/files.h"
#include "estimation/estimator.h"
#include "estimation/model/applied_model.h"
#include "hw_sim/scene.h"
#include "hw_sim/simulate.h"
#include "render/compositor.h"
#include "render/frame_levels.h"
#include "render/gl_compositor.h"
#include "render/gl_probe.h"

namespace blurmatch {
namespace {

constexpr double kDx = 1.6;
constexpr double kSizeM = 0.1;

struct Psf {
  double r, l, theta;
};

// `effects`: a scene-wide effects line ("" for none), e.g. "effects: {response_curve: {gamma: 2.2}}\n".
std::string sceneYaml(const cv::Vec3d& rvec, const cv::Vec3d& tvecA, const cv::Vec3d& tvecB, const Psf& p,
                      const std::string& effects, const std::array<double, 5>& distortion) {
  std::ostringstream s;
  s.precision(12);
  auto frame = [&](const cv::Vec3d& t) {
    s << "  - {r_px: " << p.r << ", l_px: " << p.l << ", theta_rad: " << p.theta << ", rvec: [" << rvec[0] << ", "
      << rvec[1] << ", " << rvec[2] << "], tvec: [" << t[0] << ", " << t[1] << ", " << t[2]
      << "], exposure_us: 8000}\n";
  };
  s << "name: realism\nseed: 7\n"
       "camera: {width: 1024, height: 768, fx: 900.0, fy: 900.0, cx: 511.5, cy: 383.5, distortion: ["
    << distortion[0] << ", " << distortion[1] << ", " << distortion[2] << ", " << distortion[3] << ", " << distortion[4]
    << "], bit_depth: 8}\n"
       "marker: {size_m: 0.10, id: 7, ink_albedo: 0.05, paper_albedo: 0.85, background_albedo: 0.30}\n"
       "illumination: {paper_electrons: 6000, reference_exposure_us: 8000}\n"
       "noise: {enabled: true, full_well_e: 10000, read_noise_e: 5.0}\n"
    << effects << "frames:\n";
  frame(tvecA);
  frame(tvecB);
  return s.str();
}

struct Outcome {
  double rmsBlur = 0, rmsSharp = 0, sigma = 0;
  double rmsMatched = 0;  // with blur and the model's response curve and vignetting (when given)
  std::optional<double> rmsBlurGl;  // with blur on the GL path (when asked and OpenGL is there)
  double pinholeShiftPx = 0;        // how far the lens moves the twin's corners against a pinhole (px, largest)
  std::optional<double> rmsPinhole;  // with blur, drawn through a pinhole that ignores the lens
};

// What the model knows beyond blur (as `blurmatch diagnose` fits it), for the
// scenes that have it.
struct Beyond {
  std::string sceneEffects;
  // The model's effects beyond blur (name, values), applied through the effects.
  std::vector<estimation::model::ModelEffect> model;
  std::array<double, 5> distortion{};  // the camera's calibrated lens (session.json's intrinsics)
  bool alsoGl = false;                 // composite on the GL path too
};

Outcome runCheck(const Psf& psf, const cv::Vec3d& rvec, const cv::Vec3d& tvecA, const std::string& tag,
                 const Beyond& beyond = {}) {
  cv::Matx33d R;
  cv::Rodrigues(rvec, R);
  const cv::Vec3d tvecB = tvecA + R * cv::Vec3d(kDx * kSizeM, 0, 0);
  auto scene =
      hwsim::parseScene(sceneYaml(rvec, tvecA, tvecB, psf, beyond.sceneEffects, beyond.distortion), "realism scene");
  EXPECT_TRUE(scene.hasValue()) << scene.status().message();
  if (!scene) return {};
  auto a = hwsim::renderFrameImage(*scene, scene->frames[0], true);
  auto b = hwsim::renderFrameImage(*scene, scene->frames[1], false);
  EXPECT_TRUE(a.hasValue() && b.hasValue());
  if (!a || !b) return {};

  estimation::EstimatorOptions opt;
  opt.expectedId = 7;
  const estimation::CameraModel cam{900, 900, 511.5, 383.5, beyond.distortion};
  std::shared_ptr<const estimation::model::AppliedCameraModel> applied;
  if (!beyond.model.empty()) {
    auto m = estimation::model::AppliedCameraModel::create(beyond.model, {1024, 768, 511.5, 383.5, 255}, "test");
    EXPECT_TRUE(m.hasValue()) << m.status().message();
    if (!m) return {};
    applied = *m;
  }
  opt.cameraModel = applied;  // a known response: the estimate on the linearised frame
  const estimation::FrameEstimate e = estimation::estimateFrame(*a, &cam, kSizeM, opt);
  EXPECT_EQ(e.status, "ok") << e.message;
  if (e.status != "ok" || !e.pose) return {};
  auto levels = render::measureMarkerLevels(*a, e.corners, e.psf.rPx + e.psf.lPx);
  EXPECT_TRUE(levels.hasValue()) << levels.status().message();
  if (!levels) return {};

  const render::RenderCamera rcam{1024, 768, 900, 900, 511.5, 383.5, beyond.distortion};
  render::CompositeRequest req{rcam, {e.pose->rvec, e.pose->tvec, kSizeM},
                               {render::PsfKind::kExact, e.psf.rPx, e.psf.lPx, e.psf.thetaRad}, *levels};
  const render::VirtualObject twin = render::makeTwin(kDx, 0, 7);
  render::CompositeOptions withBlur, sharp;
  sharp.blur = false;
  auto c1 = render::compositeFrame(*a, 255, twin, req, withBlur, nullptr);
  auto c0 = render::compositeFrame(*a, 255, twin, req, sharp, nullptr);
  EXPECT_TRUE(c1.hasValue() && c0.hasValue());
  if (!c1 || !c0) return {};
  render::CompositeOptions matched;
  // The model's pixel transfer for the renderer (as apps/frame_composite's pixelTransferOf).
  if (applied && applied->hasResponse()) {
    matched.transfer.toLinear = [applied](double dn) { return applied->linearOf(dn); };
    matched.transfer.toOutput = [applied](double linear) { return applied->outputOf(linear); };
  }
  if (applied && applied->hasGain()) matched.transfer.gain = [applied](double u, double v) { return applied->gainAt(u, v); };
  render::CompositeRequest matchedReq = req;
  matchedReq.blur.gaussianSigmaPx = applied ? std::sqrt(applied->extraGaussVarPx2()) : 0.0;
  auto c2 = render::compositeFrame(*a, 255, twin, matchedReq, matched, nullptr);
  EXPECT_TRUE(c2.hasValue()) << c2.status().message();
  if (!c2) return {};
  std::optional<cv::Mat> cPinhole;
  if (rcam.hasDistortion()) {
    render::CompositeRequest pinholeReq = req;
    pinholeReq.camera.distortion = {};
    auto p = render::compositeFrame(*a, 255, twin, pinholeReq, withBlur, nullptr);
    EXPECT_TRUE(p.hasValue()) << p.status().message();
    if (p) cPinhole = p->image;
  }
  std::optional<cv::Mat> c1Gl;
  if (beyond.alsoGl) {
    if (!render::probeOpenGl()) {
      std::cout << "[realism " << tag << "] no OpenGL 3.3 core here: the GL path is not compared\n";
    } else {
      auto gl = render::GlCompositor::create();
      EXPECT_TRUE(gl.hasValue()) << gl.status().message();
      if (gl) {
        auto g = render::compositeFrame(*a, 255, twin, req, withBlur, gl->get());
        EXPECT_TRUE(g.hasValue()) << g.status().message();
        if (g) {
          EXPECT_TRUE(g->usedGl);
          c1Gl = g->image;
        }
      }
    }
  }

  // The twin's quiet zone, through the true pose.
  std::vector<cv::Point3d> q;
  for (auto [x, y] : {std::pair{-0.75, 0.75}, {0.75, 0.75}, {0.75, -0.75}, {-0.75, -0.75}})
    q.emplace_back((kDx + x) * kSizeM, y * kSizeM, 0);
  std::vector<cv::Point2d> px, pinhole;
  const cv::Matx33d k(900, 0, 511.5, 0, 900, 383.5, 0, 0, 1);
  cv::projectPoints(q, rvec, tvecA, k, std::vector<double>(beyond.distortion.begin(), beyond.distortion.end()), px);
  cv::projectPoints(q, rvec, tvecA, k, cv::noArray(), pinhole);
  std::vector<cv::Point> poly;
  for (const auto& p : px) poly.emplace_back(static_cast<int>(std::lround(p.x)), static_cast<int>(std::lround(p.y)));
  cv::Mat mask = cv::Mat::zeros(768, 1024, CV_8UC1);
  cv::fillConvexPoly(mask, poly, cv::Scalar(255));
  auto rms = [&](const cv::Mat& img) {
    cv::Mat d;
    cv::absdiff(img, *b, d);
    d.convertTo(d, CV_64F);
    d = d.mul(d);
    return std::sqrt(cv::mean(d, mask)[0]);
  };
  Outcome o{rms(c1->image), rms(c0->image), levels->paperSigma, rms(c2->image), std::nullopt, 0.0};
  if (c1Gl) o.rmsBlurGl = rms(*c1Gl);
  if (cPinhole) o.rmsPinhole = rms(*cPinhole);
  for (size_t i = 0; i < px.size(); ++i) o.pinholeShiftPx = std::max(o.pinholeShiftPx, cv::norm(px[i] - pinhole[i]));
  std::cout << "[realism " << tag << "] truth r " << psf.r << " l " << psf.l << " theta " << psf.theta << "; estimated r "
            << e.psf.rPx << " l " << e.psf.lPx << " theta " << e.psf.thetaRad << "; noise sigma " << o.sigma
            << " (ink " << levels->inkSigma << ") DN; RMS vs real twin: with blur " << o.rmsBlur << " DN ("
            << o.rmsBlur / o.sigma << " sigma), without " << o.rmsSharp << " DN (" << o.rmsSharp / o.sigma
            << " sigma)";
  if (!beyond.model.empty())
    std::cout << ", with blur and what the model knows matched " << o.rmsMatched << " DN (" << o.rmsMatched / o.sigma
              << " sigma)";
  if (o.rmsBlurGl) std::cout << "; GL path with blur " << *o.rmsBlurGl << " DN (" << *o.rmsBlurGl / o.sigma << " sigma)";
  if (o.pinholeShiftPx > 0) std::cout << "; the lens moves the twin by up to " << o.pinholeShiftPx << " px";
  if (o.rmsPinhole) std::cout << "; drawn through a pinhole " << *o.rmsPinhole << " DN (" << *o.rmsPinhole / o.sigma << " sigma)";
  std::cout << "\n";
  if (const char* dir = std::getenv("BLURMATCH_REALISM_OUT")) {
    // Side by side: the real twin | blurred virtual twin | sharp virtual twin, cropped to the twin.
    const cv::Rect box = cv::boundingRect(poly) & cv::Rect(0, 0, 1024, 768);
    cv::Mat row;
    std::vector<cv::Mat> tiles{(*b)(box), c1->image(box), c0->image(box)};
    if (!beyond.model.empty()) tiles.insert(tiles.begin() + 1, c2->image(box));
    cv::hconcat(tiles, row);
    (void)writePngGray(std::string(dir) + "/realism_" + tag + ".png", row);
  }
  return o;
}

TEST(CompositeRealism, EstimatedBlurMatchesTheRealTwin) {
  const Outcome o = runCheck({2.0, 3.0, 0.5}, {3.0, 0.15, 0.1}, {-0.09, 0.0, 0.7}, "motion");
  ASSERT_GT(o.sigma, 0.0);
  EXPECT_LE(o.rmsBlur, 1.5 * o.sigma);
  EXPECT_GE(o.rmsSharp, 2.0 * 1.5 * o.sigma);
}

TEST(CompositeRealism, DefocusOnly) {
  const Outcome o = runCheck({3.0, 0.0, 0.0}, {3.1416, -0.1, 0.0}, {-0.09, 0.01, 0.65}, "defocus");
  ASSERT_GT(o.sigma, 0.0);
  EXPECT_LE(o.rmsBlur, 1.5 * o.sigma);
  EXPECT_GE(o.rmsSharp, 2.0 * 1.5 * o.sigma);
}

// Beyond blur: the camera has a response curve and vignetting, which the model
// knows (the values `blurmatch diagnose --add response_curve --add vignetting`
// fits). Composited in the linear signal and lit by the vignetting field, the
// twin matches the real one; with blur alone its edges and levels are off.
TEST(CompositeRealism, ResponseCurveAndVignettingMatchedWhenTheModelKnowsThem) {
  Beyond beyond;
  beyond.sceneEffects = "effects: {response_curve: {gamma: 2.2}, vignetting: {k1: -0.3, k2: 0.05}}\n";
  beyond.model = {{"response_curve", {2.2}}, {"vignetting", {-0.3, 0.05, 511.5, 383.5}}};
  // The twin well off the marker towards the image corner, where the fall-off differs.
  const Outcome o = runCheck({2.0, 2.0, 0.3}, {3.0, 0.15, 0.1}, {-0.16, -0.12, 0.7}, "beyond", beyond);
  ASSERT_GT(o.sigma, 0.0);
  EXPECT_LE(o.rmsMatched, 1.5 * o.sigma);
  EXPECT_LT(o.rmsMatched, 0.7 * o.rmsBlur);
}

// An extra Gaussian blur (sigma 1 px) the model knows: the estimate fits r
// and l without it, and the twin is drawn with the PSF convolved with it.
TEST(CompositeRealism, ExtraGaussianDrawnWhenTheModelKnowsIt) {
  Beyond beyond;
  beyond.sceneEffects = "effects: {gaussian_blur: {sigma_px: 1.0}}\n";
  beyond.model = {{"gaussian_blur", {1.0}}};
  const Outcome o = runCheck({1.0, 1.5, 0.8}, {3.0, 0.15, 0.1}, {-0.09, 0.0, 0.7}, "gaussian", beyond);
  ASSERT_GT(o.sigma, 0.0);
  EXPECT_LE(o.rmsMatched, 1.5 * o.sigma);
  EXPECT_LT(o.rmsMatched, 0.7 * o.rmsBlur) << "without the Gaussian the twin is too sharp";
}

// Through a calibrated lens (k1 -0.25, k2 0.05), the twin towards the image's
// corner where the lens moves it by pixels against a pinhole: drawn through
// the lens on both paths, it matches the real twin within the frame's noise.
TEST(CompositeRealism, ThroughACalibratedLensOnBothPaths) {
  Beyond lens;
  lens.distortion = {-0.25, 0.05, 0, 0, 0};
  lens.alsoGl = true;
  const Outcome o = runCheck({2.0, 2.0, 0.3}, {3.0, 0.15, 0.1}, {-0.16, -0.12, 0.7}, "lens", lens);
  ASSERT_GT(o.sigma, 0.0);
  EXPECT_GT(o.pinholeShiftPx, 3.0) << "the lens matters here";
  ASSERT_TRUE(o.rmsPinhole);
  EXPECT_GT(*o.rmsPinhole, 2.0 * 1.5 * o.sigma) << "a pinhole drawing would miss";
  EXPECT_LE(o.rmsBlur, 1.5 * o.sigma);
  if (o.rmsBlurGl) EXPECT_LE(*o.rmsBlurGl, 1.5 * o.sigma);
}

}  // namespace
}  // namespace blurmatch

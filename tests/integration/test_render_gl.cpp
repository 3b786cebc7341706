// The GL path against the CPU reference: the same layer and the same composite
// to 1 DN, for the twin and the cube, both PSF families. Runs under Xvfb
// (scripts/test.sh); skipped, saying why, where OpenGL 3.3 core is unavailable.
#include <cmath>
#include <numbers>

#include <gtest/gtest.h>

#include "render/blur_kernel.h"
#include "render/compositor.h"
#include "render/cpu_compositor.h"
#include "render/gl_compositor.h"
#include "render/gl_probe.h"
#include "render/prepared_object.h"

namespace blurmatch::render {
namespace {

const RenderCamera kCam{640, 480, 800.0, 790.0, 319.5, 239.5, {}};
// A tilted marker, seen obliquely: perspective matters.
const MarkerPose kPose{{2.9, 0.25, 0.15}, {-0.07, 0.01, 0.62}, 0.1};

class RenderGl : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    auto probe = probeOpenGl();
    if (!probe) {
      skipReason_ = "OpenGL 3.3 core unavailable: " + probe.status().message();
      return;
    }
    auto gl = GlCompositor::create();
    if (!gl) {
      skipReason_ = "GL compositor unavailable: " + gl.status().message();
      return;
    }
    gl_ = std::move(*gl);
  }
  static void TearDownTestSuite() { gl_.reset(); }
  void SetUp() override {
    if (!gl_) GTEST_SKIP() << skipReason_;
  }
  static std::unique_ptr<GlCompositor> gl_;
  static std::string skipReason_;
};
std::unique_ptr<GlCompositor> RenderGl::gl_;
std::string RenderGl::skipReason_;

// The GL layer against the CPU one: something drawn, the same coverage, and
// the premultiplied level within 1 DN.
void expectSameLayer(const cv::Mat& cpu, const cv::Mat& gl) {
  std::vector<cv::Mat> a, b;
  cv::split(cpu, a);
  cv::split(gl, b);
  const double alphaSum = cv::sum(a[1])[0];
  EXPECT_GT(alphaSum, 1000.0);
  EXPECT_NEAR(cv::sum(b[1])[0], alphaSum, 1e-3 * alphaSum);  // same coverage
  EXPECT_LE(cv::norm(a[0], b[0], cv::NORM_INF), 1.0);       // premultiplied level, DN
}

struct Case {
  const char* object;
  PsfKind kind;
  double r, l, theta;
};

TEST_F(RenderGl, LayerAndCompositeMatchTheCpuPathToOneDn) {
  for (const Case& c : {Case{"twin", PsfKind::kExact, 1.5, 2.5, 0.6}, Case{"twin", PsfKind::kPaper, 2.0, 1.0, 2.0},
                        Case{"twin", PsfKind::kExact, 0.0, 0.0, 0.0}, Case{"cube:0.3,0.2", PsfKind::kExact, 1.0, 3.0, 1.2},
                        Case{"cube:1.6,0", PsfKind::kPaper, 0.5, 0.5, 0.0}}) {
    SCOPED_TRACE(std::string(c.object) + " r " + std::to_string(c.r) + " l " + std::to_string(c.l));
    auto object = makeObject(c.object, 93);
    ASSERT_TRUE(object.hasValue());
    auto kernel = buildBlurKernel({c.kind, c.r, c.l, c.theta});
    ASSERT_TRUE(kernel.hasValue());
    auto prepared = prepareObject(*object, kCam, kPose, {25, 210}, kernel->rows / 2);
    ASSERT_TRUE(prepared.hasValue()) << prepared.status().message();
    const cv::Mat cpu = blurLayerCpu(rasteriseLayerCpu(*prepared, kCam, 4), *kernel);
    auto gl = gl_->renderLayer(*prepared, kCam, 4, *kernel);
    ASSERT_TRUE(gl.hasValue()) << gl.status().message();
    ASSERT_EQ(gl->size(), cpu.size());
    expectSameLayer(cpu, *gl);

    // The whole composite, quantised.
    cv::Mat frame(kCam.height, kCam.width, CV_8UC1);
    cv::randu(frame, 40, 120);
    MarkerLevels levels;
    levels.levels = {25, 210};
    CompositeRequest req{kCam, kPose, {c.kind, c.r, c.l, c.theta}, levels};
    auto onCpu = compositeFrame(frame, 255, *object, req, {}, nullptr);
    auto onGl = compositeFrame(frame, 255, *object, req, {}, gl_.get());
    ASSERT_TRUE(onCpu.hasValue() && onGl.hasValue());
    EXPECT_TRUE(onGl->usedGl);
    EXPECT_LE(cv::norm(onCpu->image, onGl->image, cv::NORM_INF), 1.0);
    EXPECT_GT(cv::norm(onCpu->image, frame, cv::NORM_INF), 50.0);  // something was drawn
  }
}

// Through a distorting lens each primitive is drawn as its box on the sensor
// and the shader casts the undistorted ray, with its own depth: the same layer
// as the CPU path's per-sample rays, cube faces ordered the same way.
TEST_F(RenderGl, ThroughALensTheLayerMatchesTheCpuPath) {
  RenderCamera lens = kCam;
  lens.distortion = {-0.25, 0.05, 0.001, -0.0005, 0.0};
  for (const char* name : {"twin", "cube:0.3,0.2"}) {
    SCOPED_TRACE(name);
    auto object = makeObject(name, 93);
    ASSERT_TRUE(object.hasValue());
    auto kernel = buildBlurKernel({PsfKind::kExact, 1.5, 2.0, 0.6});
    ASSERT_TRUE(kernel.hasValue());
    auto prepared = prepareObject(*object, lens, kPose, {25, 210}, kernel->rows / 2);
    ASSERT_TRUE(prepared.hasValue()) << prepared.status().message();
    auto pinhole = prepareObject(*object, kCam, kPose, {25, 210}, kernel->rows / 2);
    ASSERT_TRUE(pinhole.hasValue());
    EXPECT_NE(prepared->objectBox, pinhole->objectBox) << "the lens moves the object";
    const cv::Mat cpu = blurLayerCpu(rasteriseLayerCpu(*prepared, lens, 4), *kernel);
    auto gl = gl_->renderLayer(*prepared, lens, 4, *kernel);
    ASSERT_TRUE(gl.hasValue()) << gl.status().message();
    ASSERT_EQ(gl->size(), cpu.size());
    expectSameLayer(cpu, *gl);
  }
}

TEST_F(RenderGl, ReportsTheDriver) {
  EXPECT_FALSE(gl_->info().renderer.empty());
}

}  // namespace
}  // namespace blurmatch::render

#include "render/gl_compositor.h"

#include <epoxy/gl.h>
#include <GLFW/glfw3.h>

#include <cstdlib>
#include <string>
#include <vector>

#include "config/log.h"
#include "marker/marker_spec.h"
#include "render/gl_shader.h"
#include "render/glfw_library.h"
#include "render/projection.h"

namespace blurmatch::render {
namespace {

constexpr int kFloatsPerVertex = 25;

// Vertex: camera-frame position (metres), then constant over the primitive:
// (material, shade, shape) and its plane (origin o, the dual edges a1 and a2 with
// s = (p - o) . a1, t = (p - o) . a2, and the normal n), and its texture:
// uv(s, t) = uvOrigin + s uvS + t uvT, the texture's layer (-1: none).
constexpr const char* kSceneVs = R"(#version 330 core
layout(location = 0) in vec3 aPosCam;
layout(location = 1) in vec3 aMaterial;
layout(location = 2) in vec3 aOrigin;
layout(location = 3) in vec3 aA1;
layout(location = 4) in vec3 aA2;
layout(location = 5) in vec3 aNormal;
layout(location = 6) in vec4 aUvA;  // uvOrigin, uvS
layout(location = 7) in vec3 aUvB;  // uvT, layer
uniform mat4 uProjection;
flat out vec3 vMaterial;
flat out vec3 vOrigin;
flat out vec3 vA1;
flat out vec3 vA2;
flat out vec3 vNormal;
flat out vec4 vUvA;
flat out vec3 vUvB;
void main() {
  vUvA = aUvA;
  vUvB = aUvB;
  vMaterial = aMaterial;
  vOrigin = aOrigin;
  vA1 = aA1;
  vA2 = aA2;
  vNormal = aNormal;
  gl_Position = uProjection * vec4(aPosCam, 1.0);
}
)";

// The GLSL twin of objects.cpp's shadeSample: change both together.
// (s, t) come from the sample's own ray meeting the primitive's plane, as on
// the CPU path, rather than from interpolation (which loses precision on
// faces seen at a grazing angle).
//
// Through a lens (DISTORTED, prepended after the version line), each primitive
// is drawn as its box on the sensor, the sample's ray comes from its
// undistorted position (Newton's method on OpenCV's model, as
// config/lens_distortion.h), and the depth is the hit's own z, so that the
// depth test orders what the lens bends.
constexpr const char* kSceneFsVersion = "#version 330 core\n";
constexpr const char* kSceneFs = R"(
flat in vec3 vMaterial;
flat in vec3 vOrigin;
flat in vec3 vA1;
flat in vec3 vA2;
flat in vec3 vNormal;
flat in vec4 vUvA;
flat in vec3 vUvB;
uniform sampler2DArray uTextures;  // the drawn channel of each texture (one size), R32F
uniform vec4 uIntrinsics;  // fx, fy, cx, cy
uniform vec3 uBox;         // box x, box y, samples per pixel
uniform float uInk;
uniform float uPaper;
uniform vec2 uDots[12];
uniform int uDotCount;
uniform float uQuietHalf;
uniform float uBodyHalf;
uniform float uDiskRadius;
uniform float uDotRadius;
uniform float uGridCells;
uniform float uGridHalfWidth;
out vec2 outLevel;
#ifdef DISTORTED
uniform float uK[5];      // k1, k2, p1, p2, k3
uniform vec2 uDepthRange;  // near, far (m)
vec2 undistortNormalised(vec2 dist) {
  vec2 x = dist;
  for (int it = 0; it < 12; ++it) {
    float r2 = dot(x, x);
    float radial = 1.0 + r2 * (uK[0] + r2 * (uK[1] + r2 * uK[4]));
    float dRadial = uK[0] + r2 * (2.0 * uK[1] + 3.0 * uK[4] * r2);
    vec2 f = vec2(x.x * radial + 2.0 * uK[2] * x.x * x.y + uK[3] * (r2 + 2.0 * x.x * x.x),
                  x.y * radial + uK[2] * (r2 + 2.0 * x.y * x.y) + 2.0 * uK[3] * x.x * x.y) - dist;
    float jxx = radial + 2.0 * x.x * x.x * dRadial + 2.0 * uK[2] * x.y + 6.0 * uK[3] * x.x;
    float jyy = radial + 2.0 * x.y * x.y * dRadial + 6.0 * uK[2] * x.y + 2.0 * uK[3] * x.x;
    float jxy = 2.0 * x.x * x.y * dRadial + 2.0 * uK[2] * x.x + 2.0 * uK[3] * x.y;
    float det = jxx * jyy - jxy * jxy;
    if (!(det > 1e-6)) discard;  // the model folds: no ray
    x -= vec2(jyy * f.x - jxy * f.y, -jxy * f.x + jxx * f.y) / det;
  }
  return x;
}
#endif
// objects.cpp's sampleTexture: bilinear, repeating, row 0 at v = 1.
float texel(vec2 uv, float layer) {
  ivec3 size = textureSize(uTextures, 0);
  float fu = uv.x - floor(uv.x), fv = (1.0 - uv.y) - floor(1.0 - uv.y);
  float x = fu * float(size.x) - 0.5, y = fv * float(size.y) - 0.5;
  float x0 = floor(x), y0 = floor(y);
  float ax = x - x0, ay = y - y0;
  int xa = int(x0), ya = int(y0);
  int xa0 = ((xa % size.x) + size.x) % size.x, xb0 = (((xa + 1) % size.x) + size.x) % size.x;
  int ya0 = ((ya % size.y) + size.y) % size.y, yb0 = (((ya + 1) % size.y) + size.y) % size.y;
  int l = int(layer + 0.5);
  float a = texelFetch(uTextures, ivec3(xa0, ya0, l), 0).x, b = texelFetch(uTextures, ivec3(xb0, ya0, l), 0).x;
  float c = texelFetch(uTextures, ivec3(xa0, yb0, l), 0).x, d = texelFetch(uTextures, ivec3(xb0, yb0, l), 0).x;
  return (1.0 - ay) * ((1.0 - ax) * a + ax * b) + ay * ((1.0 - ax) * c + ax * d);
}
void main() {
  float u = uBox.x - 0.5 + gl_FragCoord.x / uBox.z, v = uBox.y - 0.5 + gl_FragCoord.y / uBox.z;
  vec3 d = vec3((u - uIntrinsics.z) / uIntrinsics.x, (v - uIntrinsics.w) / uIntrinsics.y, 1.0);
#ifdef DISTORTED
  d = vec3(undistortNormalised(d.xy), 1.0);
#endif
  float nd = dot(vNormal, d);
  if (nd == 0.0) discard;
  float lambda = dot(vNormal, vOrigin) / nd;
#ifdef DISTORTED
  if (!(lambda > 0.0)) discard;
  gl_FragDepth = clamp((lambda - uDepthRange.x) / (uDepthRange.y - uDepthRange.x), 0.0, 1.0);
#endif
  vec3 w = lambda * d - vOrigin;
  float s = dot(w, vA1), t = dot(w, vA2);
  bool inside = vMaterial.z < 0.5 ? (s >= 0.0 && s <= 1.0 && t >= 0.0 && t <= 1.0)
                                  : (s >= 0.0 && t >= 0.0 && s + t <= 1.0);
  if (!inside) discard;
  float level;
  if (vMaterial.x < 0.5) {
    level = vUvB.z < 0.0 ? uInk + (uPaper - uInk) * vMaterial.y
                         : uInk + (uPaper - uInk) * vMaterial.y * texel(vUvA.xy + s * vUvA.zw + t * vUvB.xy, vUvB.z);
  } else if (vMaterial.x < 1.5) {
    vec2 p = vec2(-uQuietHalf) + 2.0 * uQuietHalf * vec2(s, t);
    bool white = abs(p.x) > uBodyHalf || abs(p.y) > uBodyHalf || dot(p, p) <= uDiskRadius * uDiskRadius;
    for (int k = 0; k < uDotCount && !white; ++k) {
      vec2 d = p - uDots[k];
      white = dot(d, d) <= uDotRadius * uDotRadius;
    }
    level = white ? uPaper : uInk;
  } else {
    float gs = s * uGridCells, gt = t * uGridCells;
    float ds = abs(gs - floor(gs + 0.5)) / uGridCells, dt = abs(gt - floor(gt + 0.5)) / uGridCells;
    level = (ds <= uGridHalfWidth || dt <= uGridHalfWidth) ? uInk : uInk + (uPaper - uInk) * vMaterial.y;
  }
  outLevel = vec2(level, 1.0);
}
)";

constexpr const char* kFullscreenVs = R"(#version 330 core
void main() {
  vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
  gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
)";

constexpr const char* kDownsampleFs = R"(#version 330 core
uniform sampler2D uSamples;
uniform int uS;
out vec2 outLayer;
void main() {
  ivec2 p = ivec2(gl_FragCoord.xy);
  vec2 acc = vec2(0.0);
  for (int j = 0; j < uS; ++j)
    for (int i = 0; i < uS; ++i) acc += texelFetch(uSamples, p * uS + ivec2(i, j), 0).xy;
  outLayer = acc / float(uS * uS);
}
)";

// out(p) = sum_d K(d) layer(p - d), zero outside the layer.
constexpr const char* kBlurFs = R"(#version 330 core
uniform sampler2D uLayer;
uniform sampler2D uKernel;
uniform int uRadius;
out vec2 outLayer;
void main() {
  ivec2 p = ivec2(gl_FragCoord.xy);
  ivec2 size = textureSize(uLayer, 0);
  vec2 acc = vec2(0.0);
  for (int dy = -uRadius; dy <= uRadius; ++dy) {
    int y = p.y - dy;
    if (y < 0 || y >= size.y) continue;
    for (int dx = -uRadius; dx <= uRadius; ++dx) {
      int x = p.x - dx;
      if (x < 0 || x >= size.x) continue;
      acc += texelFetch(uLayer, ivec2(x, y), 0).xy * texelFetch(uKernel, ivec2(dx + uRadius, dy + uRadius), 0).x;
    }
  }
  outLayer = acc;
}
)";

constexpr const char* kCompositeFs = R"(#version 330 core
uniform sampler2D uLayer;
uniform sampler2D uFrame;
uniform ivec2 uOffset;
out float outValue;
void main() {
  ivec2 p = ivec2(gl_FragCoord.xy);
  vec2 src = texelFetch(uLayer, p + uOffset, 0).xy;
  outValue = src.x + (1.0 - src.y) * texelFetch(uFrame, p, 0).x;
}
)";

GLuint makeTexture(GLenum internalFormat, int w, int h, GLenum format, const void* data) {
  GLuint t = 0;
  glGenTextures(1, &t);
  glBindTexture(GL_TEXTURE_2D, t);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glTexImage2D(GL_TEXTURE_2D, 0, static_cast<GLint>(internalFormat), w, h, 0, format, GL_FLOAT, data);
  return t;
}

// A texture with a framebuffer drawing into it (and an optional depth buffer).
struct Target {
  GLuint texture = 0, fbo = 0, depth = 0;
  int width = 0, height = 0;
  ~Target() {
    if (depth) glDeleteRenderbuffers(1, &depth);
    if (fbo) glDeleteFramebuffers(1, &fbo);
    if (texture) glDeleteTextures(1, &texture);
  }
};

Status makeTarget(Target& t, GLenum internalFormat, GLenum format, int w, int h, bool withDepth) {
  t.width = w;
  t.height = h;
  t.texture = makeTexture(internalFormat, w, h, format, nullptr);
  glGenFramebuffers(1, &t.fbo);
  glBindFramebuffer(GL_FRAMEBUFFER, t.fbo);
  glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, t.texture, 0);
  if (withDepth) {
    glGenRenderbuffers(1, &t.depth);
    glBindRenderbuffer(GL_RENDERBUFFER, t.depth);
    glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT24, w, h);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, t.depth);
  }
  const GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
  if (status != GL_FRAMEBUFFER_COMPLETE)
    return internalError("GL: framebuffer " + std::to_string(w) + "x" + std::to_string(h) + " incomplete (0x" +
                         std::to_string(status) + ")");
  glViewport(0, 0, w, h);
  return Status::ok();
}

Status glErrors(const char* stage) {
  const GLenum e = glGetError();
  if (e == GL_NO_ERROR) return Status::ok();
  while (glGetError() != GL_NO_ERROR) {
  }
  return internalError(std::string("GL error 0x") + std::to_string(e) + " in " + stage);
}

}  // namespace

struct GlCompositor::Gl {
  explicit Gl(detail::GlfwLibrary g) : glfw(std::move(g)) {}
  detail::GlfwLibrary glfw;  // declared first: released last, after the window
  GLFWwindow* window = nullptr;
  GLuint scene = 0, sceneDistorted = 0, downsample = 0, blur = 0, composite = 0;
  GLuint emptyVao = 0, sceneVao = 0, sceneVbo = 0;
  GLint maxLayers = 0;
  GLint maxTexture = 0;
  ~Gl() {
    if (window) {
      glfwMakeContextCurrent(window);
      for (GLuint p : {scene, sceneDistorted, downsample, blur, composite})
        if (p) glDeleteProgram(p);
      if (sceneVbo) glDeleteBuffers(1, &sceneVbo);
      if (sceneVao) glDeleteVertexArrays(1, &sceneVao);
      if (emptyVao) glDeleteVertexArrays(1, &emptyVao);
      glfwDestroyWindow(window);
    }
  }
};

Expected<std::unique_ptr<GlCompositor>> GlCompositor::create() {
  BM_ASSIGN_OR_RETURN(detail::GlfwLibrary glfw, detail::GlfwLibrary::acquire());
  std::unique_ptr<GlCompositor> c(new GlCompositor());
  c->gl_ = std::make_unique<Gl>(std::move(glfw));
  glfwWindowHint(GLFW_VISIBLE, GLFW_FALSE);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
  glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
  glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
  c->gl_->window = glfwCreateWindow(16, 16, "blurmatch compositor", nullptr, nullptr);
  if (!c->gl_->window)
    return unavailable("no OpenGL 3.3 core context on display " + detail::GlfwLibrary::display() + ": " +
                       detail::GlfwLibrary::lastError());
  glfwMakeContextCurrent(c->gl_->window);
  auto str = [](GLenum n) {
    const GLubyte* s = glGetString(n);
    return s ? std::string(reinterpret_cast<const char*>(s)) : std::string();
  };
  c->info_.glfwVersion = glfwGetVersionString();
  c->info_.vendor = str(GL_VENDOR);
  c->info_.renderer = str(GL_RENDERER);
  c->info_.version = str(GL_VERSION);
  Gl& g = *c->gl_;
  const std::string sceneFs = std::string(kSceneFsVersion) + kSceneFs;
  const std::string sceneFsDistorted = std::string(kSceneFsVersion) + "#define DISTORTED 1\n" + kSceneFs;
  BM_ASSIGN_OR_RETURN(g.scene, detail::linkProgram(kSceneVs, sceneFs.c_str(), "scene"));
  BM_ASSIGN_OR_RETURN(g.sceneDistorted,
                      detail::linkProgram(kSceneVs, sceneFsDistorted.c_str(), "scene through a lens"));
  BM_ASSIGN_OR_RETURN(g.downsample, detail::linkProgram(kFullscreenVs, kDownsampleFs, "downsample"));
  BM_ASSIGN_OR_RETURN(g.blur, detail::linkProgram(kFullscreenVs, kBlurFs, "blur"));
  BM_ASSIGN_OR_RETURN(g.composite, detail::linkProgram(kFullscreenVs, kCompositeFs, "composite"));
  glGenVertexArrays(1, &g.emptyVao);
  glGenVertexArrays(1, &g.sceneVao);
  glGenBuffers(1, &g.sceneVbo);
  glBindVertexArray(g.sceneVao);
  glBindBuffer(GL_ARRAY_BUFFER, g.sceneVbo);
  const GLsizei stride = kFloatsPerVertex * sizeof(float);
  for (GLuint a = 0; a < 6; ++a) {
    glVertexAttribPointer(a, 3, GL_FLOAT, GL_FALSE, stride, reinterpret_cast<void*>(static_cast<size_t>(a) * 3 * sizeof(float)));
    glEnableVertexAttribArray(a);
  }
  glVertexAttribPointer(6, 4, GL_FLOAT, GL_FALSE, stride, reinterpret_cast<void*>(18 * sizeof(float)));
  glEnableVertexAttribArray(6);
  glVertexAttribPointer(7, 3, GL_FLOAT, GL_FALSE, stride, reinterpret_cast<void*>(22 * sizeof(float)));
  glEnableVertexAttribArray(7);
  glGetIntegerv(GL_MAX_TEXTURE_SIZE, &g.maxTexture);
  glGetIntegerv(GL_MAX_ARRAY_TEXTURE_LAYERS, &g.maxLayers);
  BM_RETURN_IF_ERROR(glErrors("setup"));
  BM_LOG(Render, Info) << "GL compositor on " << c->info_.renderer << " (" << c->info_.version << ")";
  return c;
}

GlCompositor::~GlCompositor() = default;

namespace {

// The primitives, each grown a little beyond its (s, t) range so that the
// fragment shader, not the rasteriser's edge rule, decides the silhouette.
//
// Through a lens (`camera` distorted), each primitive is instead the rectangle
// of its box on the sensor, at a depth inside the clip range (the fragment
// shader finds the hit and its depth).
std::vector<float> sceneVertices(const PreparedObject& object, const RenderCamera& camera) {
  constexpr double e = 0.01;
  std::vector<float> v;
  const bool distorted = camera.hasDistortion();
  for (size_t k = 0; k < object.primitives.size(); ++k) {
    const Primitive& p = object.primitives[k];
    const CameraPrimitive& c = object.camera[k];
    const cv::Vec3d n = c.edgeSM.cross(c.edgeTM);
    const cv::Vec3d b1 = c.edgeTM.cross(n), b2 = n.cross(c.edgeSM);
    const cv::Vec3d a1 = b1 / c.edgeSM.dot(b1), a2 = b2 / c.edgeTM.dot(b2);
    const cv::Vec3d nUnit = n / cv::norm(n);
    auto pushPoint = [&](const cv::Vec3d& q) {
      const double values[kFloatsPerVertex] = {q[0], q[1], q[2], static_cast<double>(p.material), p.shade,
                                               static_cast<double>(p.shape), c.originM[0], c.originM[1], c.originM[2],
                                               a1[0], a1[1], a1[2], a2[0], a2[1], a2[2], nUnit[0], nUnit[1], nUnit[2],
                                               p.uvOrigin[0], p.uvOrigin[1], p.uvS[0], p.uvS[1], p.uvT[0], p.uvT[1],
                                               static_cast<double>(p.texture)};
      for (double x : values) v.push_back(static_cast<float>(x));
    };
    auto push = [&](double s, double t) { pushPoint(c.originM + s * c.edgeSM + t * c.edgeTM); };
    if (distorted) {
      const cv::Vec4d& b = object.sensorBounds[k];
      const double z = 0.5 * (object.nearM + object.farM);
      auto at = [&](double u, double w) {
        pushPoint(cv::Vec3d(z * (u - camera.cx) / camera.fx, z * (w - camera.cy) / camera.fy, z));
      };
      at(b[0], b[1]), at(b[2], b[1]), at(b[2], b[3]);
      at(b[0], b[1]), at(b[2], b[3]), at(b[0], b[3]);
    } else if (p.shape == Shape::kParallelogram) {
      push(-e, -e), push(1 + e, -e), push(1 + e, 1 + e);
      push(-e, -e), push(1 + e, 1 + e), push(-e, 1 + e);
    } else {
      const double g = 1.0 / 3.0, f = 1.0 + 3 * e;
      push(g + f * (0 - g), g + f * (0 - g)), push(g + f * (1 - g), g + f * (0 - g)), push(g + f * (0 - g), g + f * (1 - g));
    }
  }
  return v;
}

}  // namespace

Expected<cv::Mat> GlCompositor::renderLayer(const PreparedObject& object, const RenderCamera& camera, int samplesPerPx,
                                            const cv::Mat& kernel) {
  const cv::Rect box = object.layerBox;
  if (box.empty()) return cv::Mat();
  Gl& g = *gl_;
  glfwMakeContextCurrent(g.window);
  // The textures' drawn channel as the layers of one array texture: they must
  // share a size (else the CPU path draws the object).
  const bool textured = hasTexturedPrimitive(object);
  std::vector<float> texels;
  cv::Size texSize(1, 1);
  if (textured) {
    texSize = object.textures.front().size();
    for (const Texture& t : object.textures) {
      if (t.size() != texSize || t.type() != CV_32FC3)
        return unavailable("the GL path draws textures of one size only (" + std::to_string(texSize.width) + "x" +
                           std::to_string(texSize.height) + " and " + std::to_string(t.cols) + "x" +
                           std::to_string(t.rows) + "): the CPU path draws them");
      for (int y = 0; y < t.rows; ++y)
        for (int x = 0; x < t.cols; ++x) {
          const cv::Vec3f& v = t.at<cv::Vec3f>(y, x);
          texels.push_back(object.channel < 0 ? static_cast<float>(0.2126 * v[0] + 0.7152 * v[1] + 0.0722 * v[2])
                                              : v[object.channel]);
        }
    }
    if (texSize.width > g.maxTexture || texSize.height > g.maxTexture ||
        static_cast<int>(object.textures.size()) > g.maxLayers)
      return unavailable("the object's textures exceed the GL texture limits: the CPU path draws them");
  } else {
    texels.push_back(1.0f);
  }
  const int layers = textured ? static_cast<int>(object.textures.size()) : 1;
  const int S = std::max(1, samplesPerPx);
  if (box.width * S > g.maxTexture || box.height * S > g.maxTexture)
    return invalidArgument("GL: the object's layer (" + std::to_string(box.width) + "x" + std::to_string(box.height) +
                           " px at " + std::to_string(S) + " samples per pixel) exceeds the texture limit " +
                           std::to_string(g.maxTexture));
  // 1. The samples.
  Target samples;
  BM_RETURN_IF_ERROR(makeTarget(samples, GL_RG32F, GL_RG, box.width * S, box.height * S, true));
  glClearColor(0, 0, 0, 0);
  glClearDepth(1.0);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LESS);
  glDisable(GL_CULL_FACE);
  glDisable(GL_BLEND);
  const std::vector<float> vertices = sceneVertices(object, camera);
  const GLuint scene = camera.hasDistortion() ? g.sceneDistorted : g.scene;
  glUseProgram(scene);
  const auto proj = toColumnMajor(glProjection(camera, box, S, object.nearM, object.farM));
  glUniformMatrix4fv(glGetUniformLocation(scene, "uProjection"), 1, GL_FALSE, proj.data());
  glUniform4f(glGetUniformLocation(scene, "uIntrinsics"), static_cast<float>(camera.fx), static_cast<float>(camera.fy),
              static_cast<float>(camera.cx), static_cast<float>(camera.cy));
  glUniform3f(glGetUniformLocation(scene, "uBox"), static_cast<float>(box.x), static_cast<float>(box.y),
              static_cast<float>(S));
  glUniform1f(glGetUniformLocation(scene, "uInk"), static_cast<float>(object.levels.inkLevel));
  glUniform1f(glGetUniformLocation(scene, "uPaper"), static_cast<float>(object.levels.paperLevel));
  if (camera.hasDistortion()) {
    float k[5];
    for (int i = 0; i < 5; ++i) k[i] = static_cast<float>(camera.distortion[static_cast<size_t>(i)]);
    glUniform1fv(glGetUniformLocation(scene, "uK"), 5, k);
    glUniform2f(glGetUniformLocation(scene, "uDepthRange"), static_cast<float>(object.nearM),
                static_cast<float>(object.farM));
  }
  std::vector<float> dots;
  const auto slots = marker::slotsForId(object.twinId);
  for (int k = 0; k < marker::kSlotCount; ++k)
    if (slots[static_cast<size_t>(k)]) {
      const marker::Point2 c = marker::slotCentre(k);
      dots.push_back(static_cast<float>(c.x));
      dots.push_back(static_cast<float>(c.y));
    }
  glUniform2fv(glGetUniformLocation(scene, "uDots"), static_cast<GLsizei>(dots.size() / 2), dots.data());
  glUniform1i(glGetUniformLocation(scene, "uDotCount"), static_cast<GLint>(dots.size() / 2));
  glUniform1f(glGetUniformLocation(scene, "uQuietHalf"), static_cast<float>(marker::kQuietHalfSide));
  glUniform1f(glGetUniformLocation(scene, "uBodyHalf"), static_cast<float>(marker::kBodyHalfSide));
  glUniform1f(glGetUniformLocation(scene, "uDiskRadius"), static_cast<float>(marker::kDiskRadius));
  glUniform1f(glGetUniformLocation(scene, "uDotRadius"), static_cast<float>(marker::kDotRadius));
  glUniform1f(glGetUniformLocation(scene, "uGridCells"), static_cast<float>(kGridCells));
  glUniform1f(glGetUniformLocation(scene, "uGridHalfWidth"), static_cast<float>(kGridHalfWidth));
  GLuint textureArray = 0;
  glGenTextures(1, &textureArray);
  glActiveTexture(GL_TEXTURE2);
  glBindTexture(GL_TEXTURE_2D_ARRAY, textureArray);
  glTexParameteri(GL_TEXTURE_2D_ARRAY, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D_ARRAY, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glTexImage3D(GL_TEXTURE_2D_ARRAY, 0, GL_R32F, texSize.width, texSize.height, layers, 0, GL_RED, GL_FLOAT,
               texels.data());
  glUniform1i(glGetUniformLocation(scene, "uTextures"), 2);
  glBindVertexArray(g.sceneVao);
  glBindBuffer(GL_ARRAY_BUFFER, g.sceneVbo);
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(vertices.size() * sizeof(float)), vertices.data(),
               GL_STREAM_DRAW);
  glDrawArrays(GL_TRIANGLES, 0, static_cast<GLsizei>(vertices.size() / kFloatsPerVertex));
  glDisable(GL_DEPTH_TEST);
  glFinish();
  glDeleteTextures(1, &textureArray);
  glActiveTexture(GL_TEXTURE0);
  BM_RETURN_IF_ERROR(glErrors("the scene pass"));

  // 2. Average the samples per pixel.
  Target layer;
  BM_RETURN_IF_ERROR(makeTarget(layer, GL_RG32F, GL_RG, box.width, box.height, false));
  glUseProgram(g.downsample);
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_2D, samples.texture);
  glUniform1i(glGetUniformLocation(g.downsample, "uSamples"), 0);
  glUniform1i(glGetUniformLocation(g.downsample, "uS"), S);
  glBindVertexArray(g.emptyVao);
  glDrawArrays(GL_TRIANGLES, 0, 3);
  BM_RETURN_IF_ERROR(glErrors("the downsample pass"));

  // 3. Blur over the layer box.
  Target blurred;
  const Target* result = &layer;
  const bool identity = kernel.empty() || (kernel.rows == 1 && kernel.at<float>(0, 0) == 1.0f);
  if (!identity) {
    cv::Mat k = kernel.isContinuous() ? kernel : kernel.clone();
    BM_RETURN_IF_ERROR(makeTarget(blurred, GL_RG32F, GL_RG, box.width, box.height, false));
    GLuint kernelTex = makeTexture(GL_R32F, k.cols, k.rows, GL_RED, k.ptr<float>());
    glUseProgram(g.blur);
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_2D, layer.texture);
    glActiveTexture(GL_TEXTURE1);
    glBindTexture(GL_TEXTURE_2D, kernelTex);
    glUniform1i(glGetUniformLocation(g.blur, "uLayer"), 0);
    glUniform1i(glGetUniformLocation(g.blur, "uKernel"), 1);
    glUniform1i(glGetUniformLocation(g.blur, "uRadius"), k.rows / 2);
    glBindVertexArray(g.emptyVao);
    glDrawArrays(GL_TRIANGLES, 0, 3);
    glFinish();
    glDeleteTextures(1, &kernelTex);
    glActiveTexture(GL_TEXTURE0);
    BM_RETURN_IF_ERROR(glErrors("the blur pass"));
    result = &blurred;
  }
  cv::Mat out(box.height, box.width, CV_32FC2);
  glBindFramebuffer(GL_FRAMEBUFFER, result->fbo);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, box.width, box.height, GL_RG, GL_FLOAT, out.ptr<float>());
  BM_RETURN_IF_ERROR(glErrors("reading the layer back"));
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  return out;
}

Expected<cv::Mat> GlCompositor::composite(const PreparedObject& object, const RenderCamera& camera, int samplesPerPx,
                                          const cv::Mat& kernel, cv::Mat& frame) {
  BM_ASSIGN_OR_RETURN(cv::Mat layer, renderLayer(object, camera, samplesPerPx, kernel));
  const cv::Rect box = object.layerBox;
  const cv::Rect visible = box & cv::Rect(0, 0, frame.cols, frame.rows);
  if (layer.empty() || visible.empty()) return layer;
  Gl& g = *gl_;
  // The blurred layer goes back up (renderLayer read it for the caller) and the
  // frame's part under it; the composite is drawn and read back.
  GLuint layerTex = makeTexture(GL_RG32F, box.width, box.height, GL_RG, layer.ptr<float>());
  cv::Mat under = frame(visible).clone();
  GLuint frameTex = makeTexture(GL_R32F, visible.width, visible.height, GL_RED, under.ptr<float>());
  Target target;
  Status s = makeTarget(target, GL_R32F, GL_RED, visible.width, visible.height, false);
  if (s.isOk()) {
    glUseProgram(g.composite);
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_2D, layerTex);
    glActiveTexture(GL_TEXTURE1);
    glBindTexture(GL_TEXTURE_2D, frameTex);
    glUniform1i(glGetUniformLocation(g.composite, "uLayer"), 0);
    glUniform1i(glGetUniformLocation(g.composite, "uFrame"), 1);
    glUniform2i(glGetUniformLocation(g.composite, "uOffset"), visible.x - box.x, visible.y - box.y);
    glBindVertexArray(g.emptyVao);
    glDrawArrays(GL_TRIANGLES, 0, 3);
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glReadPixels(0, 0, visible.width, visible.height, GL_RED, GL_FLOAT, under.ptr<float>());
    glActiveTexture(GL_TEXTURE0);
    s = glErrors("the composite pass");
  }
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  glDeleteTextures(1, &layerTex);
  glDeleteTextures(1, &frameTex);
  BM_RETURN_IF_ERROR(s);
  under.copyTo(frame(visible));
  return layer;
}

}  // namespace blurmatch::render

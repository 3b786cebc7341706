#include "render/prepared_object.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <opencv2/calib3d.hpp>

#include "config/lens_distortion.h"

namespace blurmatch::render {

std::vector<cv::Vec3d> primitiveCorners(const CameraPrimitive& p, Shape shape) {
  if (shape == Shape::kTriangle) return {p.originM, p.originM + p.edgeSM, p.originM + p.edgeTM};
  return {p.originM, p.originM + p.edgeSM, p.originM + p.edgeSM + p.edgeTM, p.originM + p.edgeTM};
}

bool hasTexturedPrimitive(const PreparedObject& object) {
  for (const Primitive& p : object.primitives)
    if (p.texture >= 0) return true;
  return false;
}

Expected<PreparedObject> prepareObject(const VirtualObject& object, const RenderCamera& camera, const MarkerPose& pose,
                                       const Photometry& levels, int kernelRadius, int channel) {
  if (!(camera.width > 0 && camera.height > 0 && camera.fx > 0 && camera.fy > 0))
    return invalidArgument("camera: width, height, fx and fy must be positive");
  if (!(pose.markerSizeM > 0) || !std::isfinite(pose.markerSizeM))
    return invalidArgument("marker size must be positive (session.json marker.size_m)");
  for (int i = 0; i < 3; ++i)
    if (!std::isfinite(pose.rvec[i]) || !std::isfinite(pose.tvec[i])) return invalidArgument("pose is not finite");
  cv::Matx33d R;
  cv::Rodrigues(pose.rvec, R);
  PreparedObject out;
  VirtualObject shaded = object;
  prepareForView(shaded, R, pose.tvec, pose.markerSizeM, channel);
  out.primitives = shaded.primitives;
  out.twinId = object.twinId;
  out.textures = object.textures;
  out.channel = channel;
  out.levels = levels;
  out.kernelRadius = kernelRadius;
  const double s = pose.markerSizeM;
  double zMin = std::numeric_limits<double>::infinity(), zMax = 0;
  double uMin = zMin, vMin = zMin, uMax = -zMin, vMax = -zMin;
  const bool distorted = camera.hasDistortion();
  for (const Primitive& p : out.primitives) {
    CameraPrimitive c;
    c.originM = R * (p.origin * s) + pose.tvec;
    c.edgeSM = R * (p.edgeS * s);
    c.edgeTM = R * (p.edgeT * s);
    const std::vector<cv::Vec3d> corners = primitiveCorners(c, p.shape);
    for (const cv::Vec3d& q : corners) {
      if (!(q[2] > 1e-3))
        return invalidArgument("the object " + object.name + " reaches behind the camera or within 1 mm of it");
      zMin = std::min(zMin, q[2]);
      zMax = std::max(zMax, q[2]);
    }
    // The outline on the sensor: the corners through the pinhole, or through
    // the lens every edge sampled (a straight edge bends), with a pixel of margin.
    cv::Vec4d b(1e300, 1e300, -1e300, -1e300);
    auto take = [&](const cv::Vec3d& q) {
      double x = q[0] / q[2], y = q[1] / q[2];
      if (distorted) {
        const lens::Point d = lens::distort(camera.distortion, {x, y});
        x = d.x, y = d.y;
      }
      const double u = camera.fx * x + camera.cx, v = camera.fy * y + camera.cy;
      b[0] = std::min(b[0], u), b[1] = std::min(b[1], v), b[2] = std::max(b[2], u), b[3] = std::max(b[3], v);
    };
    constexpr int kEdgeSamples = 32;
    for (size_t e = 0; e < corners.size(); ++e) {
      const cv::Vec3d& a = corners[e];
      const cv::Vec3d& z = corners[(e + 1) % corners.size()];
      for (int i = 0; i < (distorted ? kEdgeSamples : 1); ++i) take(a + (z - a) * (static_cast<double>(i) / kEdgeSamples));
    }
    if (distorted) b += cv::Vec4d(-1, -1, 1, 1);
    uMin = std::min(uMin, b[0]), vMin = std::min(vMin, b[1]), uMax = std::max(uMax, b[2]), vMax = std::max(vMax, b[3]);
    out.sensorBounds.push_back(b);
    out.camera.push_back(c);
  }
  if (out.primitives.empty()) return out;  // nothing faces the camera: empty boxes
  out.nearM = 0.5 * zMin;
  out.farM = 2.0 * zMax;
  // Pixels whose area [x - 1/2, x + 1/2] the projection may touch, one more for safety.
  const double big = 1e6;
  const int x0 = static_cast<int>(std::floor(std::clamp(uMin, -big, big) + 0.5)) - 1;
  const int y0 = static_cast<int>(std::floor(std::clamp(vMin, -big, big) + 0.5)) - 1;
  const int x1 = static_cast<int>(std::ceil(std::clamp(uMax, -big, big) - 0.5)) + 1;
  const int y1 = static_cast<int>(std::ceil(std::clamp(vMax, -big, big) - 0.5)) + 1;
  out.objectBox = cv::Rect(x0, y0, x1 - x0 + 1, y1 - y0 + 1);
  const int k = kernelRadius;
  const cv::Rect grown(out.objectBox.x - k, out.objectBox.y - k, out.objectBox.width + 2 * k,
                       out.objectBox.height + 2 * k);
  const cv::Rect imageGrown(-k, -k, camera.width + 2 * k, camera.height + 2 * k);
  out.layerBox = grown & imageGrown;
  if ((out.layerBox & cv::Rect(0, 0, camera.width, camera.height)).empty()) out.layerBox = cv::Rect();
  return out;
}

}  // namespace blurmatch::render

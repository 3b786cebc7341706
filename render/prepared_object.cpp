#include "render/prepared_object.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <opencv2/calib3d.hpp>

namespace blurmatch::render {

std::vector<cv::Vec3d> primitiveCorners(const CameraPrimitive& p, Shape shape) {
  if (shape == Shape::kTriangle) return {p.originM, p.originM + p.edgeSM, p.originM + p.edgeTM};
  return {p.originM, p.originM + p.edgeSM, p.originM + p.edgeSM + p.edgeTM, p.originM + p.edgeTM};
}

Expected<PreparedObject> prepareObject(const VirtualObject& object, const RenderCamera& camera, const MarkerPose& pose,
                                       const Photometry& levels, int kernelRadius) {
  if (camera.hasDistortion())
    return invalidArgument(
        "the camera has lens distortion: the compositor draws through a pinhole only (undistort the frames first)");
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
  prepareForView(shaded, R, pose.tvec, pose.markerSizeM);
  out.primitives = shaded.primitives;
  out.twinId = object.twinId;
  out.levels = levels;
  out.kernelRadius = kernelRadius;
  const double s = pose.markerSizeM;
  double zMin = std::numeric_limits<double>::infinity(), zMax = 0;
  double uMin = zMin, vMin = zMin, uMax = -zMin, vMax = -zMin;
  for (const Primitive& p : out.primitives) {
    CameraPrimitive c;
    c.originM = R * (p.origin * s) + pose.tvec;
    c.edgeSM = R * (p.edgeS * s);
    c.edgeTM = R * (p.edgeT * s);
    for (const cv::Vec3d& q : primitiveCorners(c, p.shape)) {
      if (!(q[2] > 1e-3))
        return invalidArgument("the object " + object.name + " reaches behind the camera or within 1 mm of it");
      zMin = std::min(zMin, q[2]);
      zMax = std::max(zMax, q[2]);
      const double u = camera.fx * q[0] / q[2] + camera.cx, v = camera.fy * q[1] / q[2] + camera.cy;
      uMin = std::min(uMin, u);
      uMax = std::max(uMax, u);
      vMin = std::min(vMin, v);
      vMax = std::max(vMax, v);
    }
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

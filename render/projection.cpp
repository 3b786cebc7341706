#include "render/projection.h"

namespace blurmatch::render {

cv::Matx44d glProjection(const RenderCamera& camera, const cv::Rect& box, int samplesPerPx, double nearM, double farM) {
  // Window x (in samples) = S (u - box.x + 0.5), NDC x = 2 xw / (S w) - 1, with
  // u = fx x / z + cx; so clip_x = (2 fx / w) x + (2 (cx - box.x + 0.5) / w - 1) z and clip_w = z.
  // The sample count S cancels: it only scales the viewport.
  (void)samplesPerPx;
  const double w = box.width, h = box.height;
  cv::Matx44d p = cv::Matx44d::zeros();
  p(0, 0) = 2.0 * camera.fx / w;
  p(0, 2) = 2.0 * (camera.cx - box.x + 0.5) / w - 1.0;
  p(1, 1) = 2.0 * camera.fy / h;
  p(1, 2) = 2.0 * (camera.cy - box.y + 0.5) / h - 1.0;
  p(2, 2) = (farM + nearM) / (farM - nearM);
  p(2, 3) = -2.0 * farM * nearM / (farM - nearM);
  p(3, 2) = 1.0;
  return p;
}

std::array<float, 16> toColumnMajor(const cv::Matx44d& m) {
  std::array<float, 16> out{};
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) out[static_cast<size_t>(c * 4 + r)] = static_cast<float>(m(r, c));
  return out;
}

cv::Point2d pixelFromClip(const cv::Matx44d& projection, const cv::Rect& box, int samplesPerPx, const cv::Vec3d& pointCam) {
  const cv::Vec4d clip = projection * cv::Vec4d(pointCam[0], pointCam[1], pointCam[2], 1.0);
  const double ndcX = clip[0] / clip[3], ndcY = clip[1] / clip[3];
  const double s = samplesPerPx;
  const double xw = (ndcX + 1.0) * 0.5 * s * box.width;  // window coordinates in samples
  const double yw = (ndcY + 1.0) * 0.5 * s * box.height;
  return {box.x - 0.5 + xw / s, box.y - 0.5 + yw / s};
}

}  // namespace blurmatch::render

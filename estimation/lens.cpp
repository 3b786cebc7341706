#include "estimation/lens.h"

#include <cmath>
#include <limits>
#include <mutex>

#include "config/lens_distortion.h"

namespace blurmatch::estimation {

bool hasDistortion(const CameraModel& camera) { return lens::any(camera.distortion); }

LensUndistortion::LensUndistortion(const CameraModel& camera, int width, int height)
    : camera_(camera), width_(width), height_(height),
      offset_(static_cast<size_t>(width) * static_cast<size_t>(height)) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (int y = 0; y < height; ++y) {
    // Each pixel starts from its left neighbour's answer (two or three steps).
    lens::Point x;
    bool chained = false;
    for (int px = 0; px < width; ++px) {
      const lens::Point d{(px - camera.cx) / camera.fx, (y - camera.cy) / camera.fy};
      if (!chained) x = d;
      cv::Point2f& o = offset_[static_cast<size_t>(y) * width + px];
      if (lens::undistort(camera.distortion, d, x)) {
        o = cv::Point2f(static_cast<float>(camera.fx * x.x + camera.cx - px),
                        static_cast<float>(camera.fy * x.y + camera.cy - y));
        chained = true;
      } else {
        o = cv::Point2f(nan, nan);
        chained = false;
      }
    }
  }
}

cv::Point2d LensUndistortion::distort(cv::Point2d u) const {
  const lens::Point d =
      lens::distort(camera_.distortion, {(u.x - camera_.cx) / camera_.fx, (u.y - camera_.cy) / camera_.fy});
  return {camera_.fx * d.x + camera_.cx, camera_.fy * d.y + camera_.cy};
}

bool LensUndistortion::undistort(cv::Point2d p, cv::Point2d& u) const {
  const lens::Point d{(p.x - camera_.cx) / camera_.fx, (p.y - camera_.cy) / camera_.fy};
  lens::Point x = d;
  if (!lens::undistort(camera_.distortion, d, x)) return false;
  u = {camera_.fx * x.x + camera_.cx, camera_.fy * x.y + camera_.cy};
  return true;
}

cv::Matx22d LensUndistortion::undistortJacobian(cv::Point2d u) const {
  // d(sensor px)/d(undistorted px) = F J_D F^-1 with F = diag(fx, fy); its inverse.
  const auto jd =
      lens::distortJacobian(camera_.distortion, {(u.x - camera_.cx) / camera_.fx, (u.y - camera_.cy) / camera_.fy});
  const cv::Matx22d forward(jd[0], jd[1] * camera_.fx / camera_.fy, jd[2] * camera_.fy / camera_.fx, jd[3]);
  return forward.inv();
}

double LensUndistortion::sensorScale(cv::Point2d u, cv::Point2d n, double* sensorNormalRad) const {
  const cv::Matx22d j = undistortJacobian(u);
  // The gradient of n . U(p) in the sensor: J^T n.
  const double gx = j(0, 0) * n.x + j(1, 0) * n.y, gy = j(0, 1) * n.x + j(1, 1) * n.y;
  if (sensorNormalRad) *sensorNormalRad = std::atan2(gy, gx);
  return 1.0 / std::hypot(gx, gy);
}

std::shared_ptr<const LensUndistortion> lensFor(const CameraModel& camera, int width, int height) {
  if (!hasDistortion(camera) || width <= 0 || height <= 0) return nullptr;
  static std::mutex mutex;
  static std::vector<std::shared_ptr<const LensUndistortion>> cache;  // newest last
  auto same = [&](const LensUndistortion& l) {
    const CameraModel& c = l.camera();
    return l.width() == width && l.height() == height && c.fx == camera.fx && c.fy == camera.fy &&
           c.cx == camera.cx && c.cy == camera.cy && c.distortion == camera.distortion;
  };
  // Built under the lock (tens of milliseconds at 1024x768): the threads of
  // one session all wait for the one table they need.
  std::lock_guard<std::mutex> lock(mutex);
  for (const auto& l : cache)
    if (same(*l)) return l;
  auto built = std::make_shared<const LensUndistortion>(camera, width, height);
  if (cache.size() >= 4) cache.erase(cache.begin());
  cache.push_back(built);
  return built;
}

}  // namespace blurmatch::estimation

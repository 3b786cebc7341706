#include "estimation/planar_pose.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

namespace blurmatch::estimation {
namespace {

bool allFinite(const cv::Matx33d& m) {
  for (double v : m.val)
    if (!std::isfinite(v)) return false;
  return true;
}

// (R - R^T) / 2 as a vector: sin(angle) times the axis.
cv::Vec3d skewPart(const cv::Matx33d& r) {
  return {0.5 * (r(2, 1) - r(1, 2)), 0.5 * (r(0, 2) - r(2, 0)), 0.5 * (r(1, 0) - r(0, 1))};
}

// The homography taking the unit square's corners (0, 0), (1, 0), (1, 1),
// (0, 1) to q[0..3], in closed form (Heckbert, "Fundamentals of Texture
// Mapping and Image Warping", 1989, section 2.2.3); false where q's
// corners leave it undetermined.
bool squareToQuad(const std::array<cv::Point2d, 4>& q, cv::Matx33d& h) {
  const double sx = q[0].x - q[1].x + q[2].x - q[3].x, sy = q[0].y - q[1].y + q[2].y - q[3].y;
  const double dx1 = q[1].x - q[2].x, dx2 = q[3].x - q[2].x, dy1 = q[1].y - q[2].y, dy2 = q[3].y - q[2].y;
  const double den = dx1 * dy2 - dx2 * dy1;
  if (!(std::abs(den) > 0)) return false;
  const double g = (sx * dy2 - dx2 * sy) / den, k = (dx1 * sy - sx * dy1) / den;
  h = cv::Matx33d(q[1].x - q[0].x + g * q[1].x, q[3].x - q[0].x + k * q[3].x, q[0].x,  //
                  q[1].y - q[0].y + g * q[1].y, q[3].y - q[0].y + k * q[3].y, q[0].y,  //
                  g, k, 1.0);
  return allFinite(h);
}

}  // namespace

cv::Matx33d rotationFromVector(const cv::Vec3d& w) {
  const double t2 = w.dot(w), t = std::sqrt(t2);
  // R = I + a [w]x + b [w]x^2, a = sin t / t, b = (1 - cos t) / t^2 (their
  // series where t is small: the closed forms lose digits there).
  const double a = t < 1e-4 ? 1.0 - t2 / 6.0 : std::sin(t) / t;
  const double b = t < 1e-4 ? 0.5 - t2 / 24.0 : (1.0 - std::cos(t)) / t2;
  const cv::Matx33d k(0, -w[2], w[1], w[2], 0, -w[0], -w[1], w[0], 0);
  return cv::Matx33d::eye() + a * k + b * (k * k);
}

cv::Vec3d vectorFromRotation(const cv::Matx33d& r) {
  const cv::Vec3d s = skewPart(r);
  const double c = std::clamp(0.5 * (r(0, 0) + r(1, 1) + r(2, 2) - 1.0), -1.0, 1.0);
  const double sn = std::sqrt(s.dot(s)), angle = std::atan2(sn, c);
  if (c > -0.9) {
    // angle / sin(angle) times sin(angle) times the axis (1 + angle^2 / 6 near 0)
    const double f = sn < 1e-8 ? 1.0 + angle * angle / 6.0 : angle / sn;
    return s * f;
  }
  // Near pi the skew part vanishes: the axis from the symmetric part,
  // (R + R^T) / 2 = cos(angle) I + (1 - cos(angle)) a a^T, by its largest
  // diagonal entry's column; its sign from the skew part.
  int k = 0;
  for (int i = 1; i < 3; ++i)
    if (r(i, i) > r(k, k)) k = i;
  cv::Vec3d a;
  for (int i = 0; i < 3; ++i) a[i] = (0.5 * (r(i, k) + r(k, i)) - (i == k ? c : 0.0)) / (1.0 - c);
  a *= 1.0 / std::sqrt(a.dot(a));
  const double along = a.dot(s);
  if (along < 0 || (along == 0 && a[k] < 0)) a = -a;
  return a * angle;
}

double rotationAngleBetween(const cv::Matx33d& a, const cv::Matx33d& b) {
  const cv::Matx33d m = a.t() * b;
  const cv::Vec3d s = skewPart(m);
  return std::atan2(std::sqrt(s.dot(s)), 0.5 * (m(0, 0) + m(1, 1) + m(2, 2) - 1.0));
}

std::vector<PlanarPose> planarPoses(const std::array<cv::Point2d, 4>& model,
                                    const std::array<cv::Point2d, 4>& normalized) {
  std::vector<PlanarPose> out;
  // The model centred on its centroid: IPPE solves at the model's origin.
  cv::Point2d centroid(0, 0);
  for (const auto& p : model) centroid += 0.25 * p;
  // The homography from the centred model to the image, h22 = 1: the unit
  // square's maps to the image's quadrilateral after the inverse of its map
  // to the model's.
  std::array<cv::Point2d, 4> centred;
  for (int i = 0; i < 4; ++i) centred[i] = model[i] - centroid;
  cv::Matx33d toModel, toImage;
  if (!squareToQuad(centred, toModel) || !squareToQuad(normalized, toImage)) return out;
  const double modelDet = cv::determinant(toModel);
  if (!(std::abs(modelDet) > 0)) return out;
  cv::Matx33d hm = toImage * toModel.inv(cv::DECOMP_LU);
  if (!(std::abs(hm(2, 2)) > 0)) return out;
  hm *= 1.0 / hm(2, 2);
  if (!allFinite(hm)) return out;
  const double h[8] = {hm(0, 0), hm(0, 1), hm(0, 2), hm(1, 0), hm(1, 1), hm(1, 2), hm(2, 0), hm(2, 1)};
  // Where the origin lands (v) and the homography's Jacobian there (J).
  const double v0 = h[2], v1 = h[5];
  const double j00 = h[0] - h[6] * v0, j01 = h[1] - h[7] * v0;
  const double j10 = h[3] - h[6] * v1, j11 = h[4] - h[7] * v1;
  // (the plane seen edge on, or the points collinear: no pose)
  if (!(std::abs(j00 * j11 - j01 * j10) > 1e-12 * (j00 * j00 + j01 * j01 + j10 * j10 + j11 * j11))) return out;
  // Rv: the rotation taking the optical axis to the line of sight through v.
  const double norm = std::sqrt(v0 * v0 + v1 * v1 + 1.0);
  const double px = v0 / norm, py = v1 / norm, pz = 1.0 / norm, d = 1.0 / (1.0 + pz);
  const cv::Matx33d rv(1.0 - px * px * d, -px * py * d, px,  //
                       -px * py * d, 1.0 - py * py * d, py,  //
                       -px, -py, 1.0 - (px * px + py * py) * d);
  // In Rv's frame the plane's first two rotation columns, scaled, are A =
  // B^-1 J, B the projection's Jacobian there; the scale is A's largest
  // singular value.
  const double b00 = rv(0, 0) - v0 * rv(2, 0), b01 = rv(0, 1) - v0 * rv(2, 1);
  const double b10 = rv(1, 0) - v1 * rv(2, 0), b11 = rv(1, 1) - v1 * rv(2, 1);
  const double det = b00 * b11 - b01 * b10;
  const double a00 = (b11 * j00 - b01 * j10) / det, a01 = (b11 * j01 - b01 * j11) / det;
  const double a10 = (-b10 * j00 + b00 * j10) / det, a11 = (-b10 * j01 + b00 * j11) / det;
  const double s00 = a00 * a00 + a01 * a01, s01 = a00 * a10 + a01 * a11, s11 = a10 * a10 + a11 * a11;
  const double gamma = std::sqrt(0.5 * (s00 + s11 + std::sqrt((s00 - s11) * (s00 - s11) + 4.0 * s01 * s01)));
  if (!(gamma > 0) || !std::isfinite(gamma)) return out;
  const double r00 = a00 / gamma, r01 = a01 / gamma, r10 = a10 / gamma, r11 = a11 / gamma;
  // The columns' third components, up to one sign for both: the two solutions.
  double c0 = std::sqrt(std::max(0.0, 1.0 - r00 * r00 - r10 * r10));
  double c1 = std::sqrt(std::max(0.0, 1.0 - r01 * r01 - r11 * r11));
  if (-(r00 * r01 + r10 * r11) < 0) c1 = -c1;  // the columns orthogonal
  for (double sign : {1.0, -1.0}) {
    const cv::Vec3d col0(r00, r10, sign * c0), col1(r01, r11, sign * c1);
    const cv::Vec3d col2 = col0.cross(col1);
    const cv::Matx33d local(col0[0], col1[0], col2[0], col0[1], col1[1], col2[1], col0[2], col1[2], col2[2]);
    PlanarPose pose;
    pose.rotation = rv * local;
    if (!allFinite(pose.rotation)) return {};
    // The translation by least squares: (R X + t) along each point's line of
    // sight, two linear equations a point.
    Eigen::Matrix3d m = Eigen::Matrix3d::Zero();
    Eigen::Vector3d g = Eigen::Vector3d::Zero();
    for (int i = 0; i < 4; ++i) {
      const cv::Vec3d rx = pose.rotation * cv::Vec3d(model[i].x - centroid.x, model[i].y - centroid.y, 0.0);
      const double u = normalized[i].x, v = normalized[i].y;
      const double bx = u * rx[2] - rx[0], by = v * rx[2] - rx[1];
      m(0, 0) += 1, m(1, 1) += 1, m(0, 2) -= u, m(1, 2) -= v, m(2, 2) += u * u + v * v;
      g(0) += bx, g(1) += by, g(2) -= u * bx + v * by;
    }
    m(2, 0) = m(0, 2), m(2, 1) = m(1, 2);
    const Eigen::LDLT<Eigen::Matrix3d> ldlt(m);
    if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().minCoeff() > 0)) return {};
    const Eigen::Vector3d t = ldlt.solve(g);
    pose.translation = cv::Vec3d(t(0), t(1), t(2)) - pose.rotation * cv::Vec3d(centroid.x, centroid.y, 0.0);
    if (!std::isfinite(pose.translation[0] + pose.translation[1] + pose.translation[2])) return {};
    out.push_back(pose);
  }
  return out;
}

}  // namespace blurmatch::estimation

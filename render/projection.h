// The OpenCV pinhole camera as an OpenGL projection, for rendering into a pixel
// rectangle of the image at S x S samples per pixel.
//
// Conventions: OpenCV camera frame (x right, y down, z forward), pixel centres
// at integer coordinates (session-format.md). The render target holds the box
// [box.x - 0.5, box.x + box.width - 0.5] x [box.y - 0.5, ...] at S samples per
// pixel, so GL's window sample (i + 0.5, j + 0.5) sits at the image point
// u = box.x - 0.5 + (i + 0.5) / S, v = box.y - 0.5 + (j + 0.5) / S. Window y
// grows with image v (no flip): row 0 of the target is image row box.y, and the
// triangles' winding is mirrored (render/ never culls in GL).
#pragma once

#include <array>

#include <opencv2/core.hpp>

#include "render/render_types.h"

namespace blurmatch::render {

// The 4x4 matrix taking camera-frame points (x, y, z, 1) to GL clip space for
// `box` at `samplesPerPx`; depth maps [nearM, farM] to [-1, 1]. Distortion is
// not part of it (a pinhole matrix cannot hold it).
cv::Matx44d glProjection(const RenderCamera& camera, const cv::Rect& box, int samplesPerPx, double nearM, double farM);

// Column-major float copy of a matrix, as glUniformMatrix4fv takes it.
std::array<float, 16> toColumnMajor(const cv::Matx44d& m);

// The image point (OpenCV pixels) where `projection` puts the camera-frame
// point: clip -> NDC -> window samples -> pixels. The inverse of the mapping
// above; used to check glProjection against cv::projectPoints.
cv::Point2d pixelFromClip(const cv::Matx44d& projection, const cv::Rect& box, int samplesPerPx, const cv::Vec3d& pointCam);

}  // namespace blurmatch::render

// A virtual object made ready for one frame: shaded for the view, in the
// camera frame, with the pixel box it is drawn in. Both paths (CPU and GL)
// draw from this, so they see the same primitives and the same box.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "config/status.h"
#include "render/objects.h"
#include "render/render_types.h"

namespace blurmatch::render {

struct CameraPrimitive {
  cv::Vec3d originM, edgeSM, edgeTM;  // camera frame, metres
};

struct PreparedObject {
  std::vector<Primitive> primitives;   // shaded, back faces of a closed object removed
  std::vector<CameraPrimitive> camera;  // the same, in the camera frame
  int twinId = 0;
  std::vector<Texture> textures;  // the object's (Primitive::texture)
  int channel = kGrey;            // the channel drawn (objects.h kGrey: a monochrome camera)
  Photometry levels;
  int kernelRadius = 0;
  cv::Rect objectBox;  // pixels the object's projection touches (unclipped)
  // objectBox grown by the kernel radius and limited to the image grown by it:
  // the layer that is rendered and blurred. Empty when the object is entirely
  // outside the image.
  cv::Rect layerBox;
  double nearM = 0, farM = 0;  // depth range for GL, around the object's
  // Each primitive's bounds on the sensor, pixels (x0, y0, x1, y1): through a
  // distorting lens, a conservative box around its bent outline (sampled along
  // every edge, a pixel of margin); without one, its pinhole projection's box.
  std::vector<cv::Vec4d> sensorBounds;
};

// Prepares `object` at `pose`. InvalidArgument when the pose or size is not
// finite / positive, or the object reaches within 1 mm of the camera plane or
// behind it. A camera with lens distortion is drawn through it: both paths cast
// each sample's ray through the undistorted sensor position, and the blur acts
// on the sensor, after the lens. `channel`: the colour channel drawn (0 R, 1
// G, 2 B: the albedo and textures of that channel), kGrey for a monochrome camera.
Expected<PreparedObject> prepareObject(const VirtualObject& object, const RenderCamera& camera, const MarkerPose& pose,
                                       const Photometry& levels, int kernelRadius, int channel = kGrey);
// Whether any primitive left to draw is textured.
bool hasTexturedPrimitive(const PreparedObject& object);

// The corners of a primitive, (s, t) in {0, 1}^2 or the triangle's three.
std::vector<cv::Vec3d> primitiveCorners(const CameraPrimitive& p, Shape shape);

}  // namespace blurmatch::render

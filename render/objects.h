// Virtual objects in marker coordinates (units of the marker side s; x right,
// y towards the marker's top, z out of the paper), as flat primitives that the
// CPU and GL paths draw identically.
//
// Every primitive is a parallelogram or a triangle spanned by two edges,
// point(s, t) = origin + s * edgeS + t * edgeT, inside for s, t in [0, 1]
// (parallelogram) or s, t >= 0, s + t <= 1 (triangle). Coverage and shading
// are decided per sample from (s, t), on both paths, so that the silhouette is
// the same to float precision rather than to each rasteriser's edge rules.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "config/status.h"

namespace blurmatch::render {

enum class Material {
  kFlat = 0,  // the primitive's level
  kTwin = 1,  // the marker of marker.md (quiet zone included): ink and paper levels
  kGrid = 2,  // the cube's face: the primitive's level with ink grid lines every 1/4 side
};

enum class Shape { kParallelogram = 0, kTriangle = 1 };

struct Primitive {
  Shape shape = Shape::kParallelogram;
  cv::Vec3d origin, edgeS, edgeT;  // marker units
  Material material = Material::kFlat;
  // kFlat / kGrid: the level as a fraction of the way from ink (0) to paper (1),
  // set from the shading by prepareForView(); kTwin ignores it.
  double shade = 1.0;
};

struct VirtualObject {
  std::string name;  // "twin", "cube", the OBJ file's name
  std::vector<Primitive> primitives;
  int twinId = 0;           // kTwin: the ID the twin carries
  bool closedConvex = false;  // back faces may be dropped (the cube)
};

// Grid lines of kGrid: 4 cells per face side, lines 0.04 of the side wide.
inline constexpr double kGridCells = 4.0;
inline constexpr double kGridHalfWidth = 0.02;

// The twin: marker.md's marker with quiet zone (1.5 x 1.5 units) in the
// marker's plane, centred at (dx, dy), carrying `id`.
VirtualObject makeTwin(double dx, double dy, int id);

// The grid-textured cube of side 1 marker unit standing on the marker's plane
// (z from 0 to 1), its base centred at (dx, dy).
VirtualObject makeCube(double dx, double dy);

// A minimal OBJ reader: `v x y z` and `f` lines with 3 or 4 vertices (indices
// may carry /vt/vn parts, negative indices count from the end; quads are split
// into two triangles); other lines are ignored. Coordinates are marker units.
// InvalidArgument naming "<file> line N" for a malformed v or f line, an index
// out of range, a face with other than 3 or 4 vertices, or no face at all;
// NotFound / IoError when the file cannot be read.
Expected<VirtualObject> loadObj(const std::filesystem::path& path);
Expected<VirtualObject> parseObj(const std::string& text, const std::string& source);

// "twin", "twin:DX,DY", "cube", "cube:DX,DY" or a path ending in .obj.
// `markerId` is the ID the twin carries. InvalidArgument for anything else
// (naming the text), or the OBJ reader's error.
Expected<VirtualObject> makeObject(const std::string& spec, int markerId);

// The level of a sample of `p` at (s, t), in DN, and whether (s, t) is on it.
// The C++ twin of the GLSL in gl_compositor.cpp: change both together.
bool shadeSample(const Primitive& p, int twinId, double inkLevel, double paperLevel, double s, double t, double& level);

// Sets each kFlat / kGrid primitive's shade from a fixed light (from the
// camera's upper left) and its normal in the camera frame, and drops the back
// faces of a closed convex object. `camFromMarker` maps marker units to camera
// metres (rotation R, translation t, scaled by the marker size).
void prepareForView(VirtualObject& object, const cv::Matx33d& rotation, const cv::Vec3d& translationM, double sizeM);

}  // namespace blurmatch::render

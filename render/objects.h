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
#include <functional>
#include <map>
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
  // Colour (an OBJ's material, MTL Kd and map_Kd): the diffuse albedo per
  // channel R, G, B relative to the marker's paper (1: as white as the paper),
  // linear; prepareForView folds the drawn channel's into `shade`. `texture`
  // (-1: none) indexes VirtualObject::textures, multiplied by the albedo, at
  // the texture coordinate uv(s, t) = uvOrigin + s uvS + t uvT (OBJ's vt: v up).
  cv::Vec3d albedo{1.0, 1.0, 1.0};
  int texture = -1;
  cv::Vec2d uvOrigin, uvS, uvT;
  bool white() const { return albedo == cv::Vec3d(1.0, 1.0, 1.0) && texture < 0; }
};

// A diffuse texture: CV_32FC3, linear R, G, B in [0, 1] (the image's sRGB decoded).
using Texture = cv::Mat;

struct VirtualObject {
  std::string name;  // "twin", "cube", the OBJ file's name
  std::vector<Primitive> primitives;
  int twinId = 0;           // kTwin: the ID the twin carries
  bool closedConvex = false;  // back faces may be dropped (the cube)
  std::vector<Texture> textures;  // the primitives' diffuse textures (Primitive::texture)
  bool coloured() const;          // any primitive not white (an albedo or a texture)
};

// The channel a colour path draws: 0 R, 1 G, 2 B; kGrey for a monochrome
// camera (the albedo's luminance, Rec. 709 weights; a white object is drawn
// exactly as before colour existed).
inline constexpr int kGrey = -1;

// Grid lines of kGrid: 4 cells per face side, lines 0.04 of the side wide.
inline constexpr double kGridCells = 4.0;
inline constexpr double kGridHalfWidth = 0.02;

// The twin: marker.md's marker with quiet zone (1.5 x 1.5 units) in the
// marker's plane, centred at (dx, dy), carrying `id`.
VirtualObject makeTwin(double dx, double dy, int id);

// The grid-textured cube of side 1 marker unit standing on the marker's plane
// (z from 0 to 1), its base centred at (dx, dy).
VirtualObject makeCube(double dx, double dy);

// An OBJ's materials are bounded as its triangles are (docs/render.md):
// at most this many materials an MTL file, textures an object, and pixels a texture.
inline constexpr int kMaxObjMaterials = 256;
inline constexpr int kMaxObjTextures = 16;
inline constexpr int kMaxTexturePixels = 4096 * 4096;

// A material of an MTL file: its diffuse colour Kd and diffuse texture map_Kd.
struct ObjMaterial {
  cv::Vec3d kd{1.0, 1.0, 1.0};
  int texture = -1;  // index into MaterialLibrary::textures
};
struct MaterialLibrary {
  std::map<std::string, ObjMaterial> materials;
  std::vector<Texture> textures;
};

// Reads the texture `name` that line `where` of an MTL file names (map_Kd);
// null: textures are not read (a map_Kd line is then checked and ignored).
using TextureReader = std::function<Expected<Texture>(const std::string& name, const std::string& where)>;
// The MTL reader: `newmtl NAME`, `Kd r g b` (each in [0, 1]) and `map_Kd FILE`
// (its last word; options before it are ignored); other lines are ignored.
// InvalidArgument naming "<file> line N" for a malformed line, a Kd or map_Kd
// before any newmtl, a material defined twice, or more than
// kMaxObjMaterials materials; the texture reader's errors.
Expected<MaterialLibrary> parseMtl(const std::string& text, const std::string& source, const TextureReader& textures);

// Reads the material library `name` that line `where` of an OBJ names (mtllib).
using MtlReader = std::function<Expected<MaterialLibrary>(const std::string& name, const std::string& where)>;

// A minimal OBJ reader: `v x y z`, `vt u v` and `f` lines with 3 or 4 vertices
// (indices may carry /vt/vn parts, negative indices count from the end; quads
// are split into two triangles), `mtllib FILE` and `usemtl NAME`; other lines
// are ignored. Coordinates are marker units. InvalidArgument naming "<file> line
// N" for a malformed v, vt or f line, an index out of range, a face with other
// than 3 or 4 vertices, a usemtl naming no material of the mtllib files read
// (when `mtl` reads them), or no face at all; NotFound / IoError when the file
// cannot be read. Without `mtl` (parseObj on text alone) mtllib lines are
// ignored and the faces are white. loadObj reads mtllib and map_Kd files
// beside the OBJ (resolved inside its folder, files.h resolveInside; each
// bounded by limits.h; a texture is a PNG, 8-bit grey or RGB).
Expected<VirtualObject> loadObj(const std::filesystem::path& path);
Expected<VirtualObject> parseObj(const std::string& text, const std::string& source, const MtlReader& mtl = nullptr);

// "twin", "twin:DX,DY", "cube", "cube:DX,DY" or a path ending in .obj.
// `markerId` is the ID the twin carries. InvalidArgument for anything else
// (naming the text), or the OBJ reader's error.
Expected<VirtualObject> makeObject(const std::string& spec, int markerId);

// The level of a sample of `p` at (s, t), in DN, and whether (s, t) is on it.
// The C++ twin of the GLSL in gl_compositor.cpp: change both together.
// `textures` and `channel`: a textured primitive's texture, in the channel
// drawn (the GL path's twin: its texel()).
bool shadeSample(const Primitive& p, int twinId, double inkLevel, double paperLevel, double s, double t, double& level,
                 const std::vector<Texture>* textures = nullptr, int channel = kGrey);

// The texture's value in `channel` (kGrey: its luminance) at (u, v): bilinear,
// repeating, v up (row 0 of the image at v = 1).
double sampleTexture(const Texture& texture, double u, double v, int channel);

// Sets each kFlat / kGrid primitive's shade from a fixed light (from the
// camera's upper left) and its normal in the camera frame, and drops the back
// faces of a closed convex object. `camFromMarker` maps marker units to camera
// metres (rotation R, translation t, scaled by the marker size).
// The albedo of `channel` (kGrey: the luminance) multiplies the shade of a
// kFlat / kGrid primitive (a white one keeps it as it was).
void prepareForView(VirtualObject& object, const cv::Matx33d& rotation, const cv::Vec3d& translationM, double sizeM,
                    int channel = kGrey);

}  // namespace blurmatch::render

#include "render/objects.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <sstream>

#include "config/files.h"
#include "config/limits.h"
#include "config/strict_parse.h"
#include "marker/marker_spec.h"

namespace blurmatch::render {

VirtualObject makeTwin(double dx, double dy, int id) {
  VirtualObject o;
  o.name = "twin";
  o.twinId = id;
  const double h = marker::kQuietHalfSide;
  Primitive p;
  p.shape = Shape::kParallelogram;
  p.origin = {dx - h, dy - h, 0.0};
  p.edgeS = {2 * h, 0.0, 0.0};
  p.edgeT = {0.0, 2 * h, 0.0};
  p.material = Material::kTwin;
  o.primitives.push_back(p);
  return o;
}

VirtualObject makeCube(double dx, double dy) {
  VirtualObject o;
  o.name = "cube";
  o.closedConvex = true;
  const cv::Vec3d c0(dx - 0.5, dy - 0.5, 0.0);
  const cv::Vec3d X(1, 0, 0), Y(0, 1, 0), Z(0, 0, 1);
  auto face = [&](cv::Vec3d origin, cv::Vec3d s, cv::Vec3d t) {
    Primitive p;
    p.origin = origin;
    p.edgeS = s;
    p.edgeT = t;
    p.material = Material::kGrid;
    o.primitives.push_back(p);
  };
  // Each face's s x t points outwards.
  face(c0, Y, X);           // bottom (z = 0), normal -z
  face(c0 + Z, X, Y);       // top (z = 1), normal +z
  face(c0, X, Z);           // y = min, normal -y
  face(c0 + Y, Z, X);       // y = max, normal +y
  face(c0, Z, Y);           // x = min, normal -x
  face(c0 + X, Y, Z);       // x = max, normal +x
  return o;
}

namespace {

bool parseIndex(const std::string& token, int vertexCount, int& out) {
  const std::string head = token.substr(0, token.find('/'));
  if (head.empty()) return false;
  size_t used = 0;
  long v = 0;
  try {
    v = std::stol(head, &used);
  } catch (...) {
    return false;
  }
  if (used != head.size() || v == 0) return false;
  const long idx = v > 0 ? v - 1 : vertexCount + v;
  if (idx < 0 || idx >= vertexCount) return false;
  out = static_cast<int>(idx);
  return true;
}

}  // namespace

Expected<VirtualObject> parseObj(const std::string& text, const std::string& source) {
  VirtualObject o;
  o.name = source;
  std::vector<cv::Vec3d> vertices;
  // Lines end in LF, CR LF or CR, and a UTF-8 byte order mark is no part of the first line.
  std::istringstream in(withLfLineEnds(text));
  std::string line;
  int lineNo = 0;
  while (std::getline(in, line)) {
    ++lineNo;
    std::istringstream ls(line);
    std::string tag;
    if (!(ls >> tag) || tag[0] == '#') continue;
    const std::string where = source + " line " + std::to_string(lineNo);
    if (tag == "v") {
      double x, y, z;
      if (!(ls >> x >> y >> z) || !std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z))
        return invalidArgument(where + ": expected `v x y z` with three finite numbers, got \"" +
                               (line.size() > 80 ? line.substr(0, 77) + "..." : line) + "\"");
      vertices.emplace_back(x, y, z);
    } else if (tag == "f") {
      std::vector<int> idx;
      std::string token;
      while (ls >> token) {
        int i = 0;
        if (!parseIndex(token, static_cast<int>(vertices.size()), i))
          return invalidArgument(where + ": face index \"" + (token.size() > 40 ? token.substr(0, 37) + "..." : token) + "\" is not a vertex defined above (1.." +
                                 std::to_string(vertices.size()) + ", or negative from the end)");
        idx.push_back(i);
      }
      if (idx.size() != 3 && idx.size() != 4)
        return invalidArgument(where + ": a face needs 3 or 4 vertices, got " + std::to_string(idx.size()));
      auto tri = [&](int a, int b, int c) {
        Primitive p;
        p.shape = Shape::kTriangle;
        p.origin = vertices[static_cast<size_t>(a)];
        p.edgeS = vertices[static_cast<size_t>(b)] - p.origin;
        p.edgeT = vertices[static_cast<size_t>(c)] - p.origin;
        p.material = Material::kFlat;
        if (cv::norm(p.edgeS.cross(p.edgeT)) > 0) o.primitives.push_back(p);  // degenerate: nothing to draw
      };
      tri(idx[0], idx[1], idx[2]);
      if (idx.size() == 4) tri(idx[0], idx[2], idx[3]);
      if (o.primitives.size() > static_cast<size_t>(limits::kMaxObjTriangles))
        return invalidArgument(where + ": more than " + std::to_string(limits::kMaxObjTriangles) +
                               " triangles; composite draws every triangle at every sample, so an object is kept "
                               "to that many (docs/input-limits.md): simplify the mesh");
    }
  }
  if (o.primitives.empty()) return invalidArgument(source + ": no face (an OBJ needs `v` and `f` lines)");
  return o;
}

Expected<VirtualObject> loadObj(const std::filesystem::path& path) {
  BM_ASSIGN_OR_RETURN(std::string text, readFile(path, limits::kObjBytes));
  BM_ASSIGN_OR_RETURN(VirtualObject o, parseObj(text, path.string()));
  o.name = path.filename().string();
  return o;
}

namespace {

bool parseOffset(const std::string& text, double& dx, double& dy) {
  const size_t comma = text.find(',');
  if (comma == std::string::npos) return false;
  try {
    size_t a = 0, b = 0;
    const std::string sx = text.substr(0, comma), sy = text.substr(comma + 1);
    dx = std::stod(sx, &a);
    dy = std::stod(sy, &b);
    return a == sx.size() && b == sy.size() && std::isfinite(dx) && std::isfinite(dy);
  } catch (...) {
    return false;
  }
}

}  // namespace

Expected<VirtualObject> makeObject(const std::string& spec, int markerId) {
  const std::string lower = [&] {
    std::string s = spec;
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    return s;
  }();
  if (lower.size() > 4 && lower.substr(lower.size() - 4) == ".obj") return loadObj(spec);
  const size_t colon = spec.find(':');
  const std::string kind = spec.substr(0, colon);
  double dx = 1.6, dy = 0.0;
  if (colon != std::string::npos && !parseOffset(spec.substr(colon + 1), dx, dy))
    return invalidArgument("--object " + spec + ": expected " + kind + ":DX,DY with two numbers (marker units)");
  if (kind == "twin") return makeTwin(dx, dy, markerId);
  if (kind == "cube") return makeCube(dx, dy);
  return invalidArgument("--object " + spec + ": expected cube, twin, twin:DX,DY, cube:DX,DY or a FILE.obj");
}

namespace {

// marker::paintAt inside the quiet zone, with the slot centres computed once
// (paintAt recomputes them per call; this runs per sample). A unit test checks
// the two agree.
bool twinIsWhite(int id, double x, double y) {
  static const std::array<marker::Point2, marker::kSlotCount> centres = [] {
    std::array<marker::Point2, marker::kSlotCount> c{};
    for (int k = 0; k < marker::kSlotCount; ++k) c[static_cast<size_t>(k)] = marker::slotCentre(k);
    return c;
  }();
  if (std::abs(x) > marker::kBodyHalfSide || std::abs(y) > marker::kBodyHalfSide) return true;
  const double r2 = x * x + y * y;
  if (r2 <= marker::kDiskRadius * marker::kDiskRadius) return true;
  const double lo = marker::kSlotCircleRadius - marker::kDotRadius, hi = marker::kSlotCircleRadius + marker::kDotRadius;
  if (r2 < lo * lo || r2 > hi * hi) return false;
  const auto slots = marker::slotsForId(id);
  for (int k = 0; k < marker::kSlotCount; ++k) {
    if (!slots[static_cast<size_t>(k)]) continue;
    const double dx = x - centres[static_cast<size_t>(k)].x, dy = y - centres[static_cast<size_t>(k)].y;
    if (dx * dx + dy * dy <= marker::kDotRadius * marker::kDotRadius) return true;
  }
  return false;
}

}  // namespace

bool shadeSample(const Primitive& p, int twinId, double inkLevel, double paperLevel, double s, double t, double& level) {
  const bool inside = p.shape == Shape::kParallelogram ? (s >= 0.0 && s <= 1.0 && t >= 0.0 && t <= 1.0)
                                                       : (s >= 0.0 && t >= 0.0 && s + t <= 1.0);
  if (!inside) return false;
  switch (p.material) {
    case Material::kFlat:
      level = inkLevel + (paperLevel - inkLevel) * p.shade;
      break;
    case Material::kTwin: {
      const double h = marker::kQuietHalfSide;
      const double x = -h + 2 * h * s, y = -h + 2 * h * t;
      level = twinIsWhite(twinId, x, y) ? paperLevel : inkLevel;
      break;
    }
    case Material::kGrid: {
      const double gs = s * kGridCells, gt = t * kGridCells;
      const double ds = std::abs(gs - std::round(gs)) / kGridCells, dt = std::abs(gt - std::round(gt)) / kGridCells;
      level = (ds <= kGridHalfWidth || dt <= kGridHalfWidth) ? inkLevel
                                                             : inkLevel + (paperLevel - inkLevel) * p.shade;
      break;
    }
  }
  return true;
}

void prepareForView(VirtualObject& object, const cv::Matx33d& rotation, const cv::Vec3d& translationM, double sizeM) {
  const cv::Vec3d light = cv::normalize(cv::Vec3d(0.4, -0.6, -1.0));  // towards the upper-left light, camera frame
  std::vector<Primitive> kept;
  for (Primitive p : object.primitives) {
    const cv::Vec3d n = cv::normalize(rotation * p.edgeS.cross(p.edgeT));
    const cv::Vec3d centre = rotation * ((p.origin + 0.5 * p.edgeS + 0.5 * p.edgeT) * sizeM) + translationM;
    if (object.closedConvex && n.dot(centre) >= 0) continue;  // faces away from the camera
    const double lambert = std::abs(n.dot(light));
    if (p.material != Material::kTwin) p.shade = 0.35 + 0.65 * lambert;
    kept.push_back(p);
  }
  object.primitives = std::move(kept);
}

}  // namespace blurmatch::render

#include "render/objects.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <sstream>

#include <opencv2/imgproc.hpp>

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

bool VirtualObject::coloured() const {
  for (const Primitive& p : primitives)
    if (!p.white()) return true;
  return false;
}

namespace {

// One index of a face's vertex token ("7", "7/3", "7//2", "7/3/2", "-1/-1"):
// the part `which` (0 the vertex, 1 the texture coordinate) into 0..count-1.
// An empty part is `absent` (only the texture coordinate may be).
bool parseIndexPart(const std::string& token, int which, int count, int& out, bool& absent) {
  absent = false;
  size_t begin = 0;
  for (int k = 0; k < which; ++k) {
    begin = token.find('/', begin);
    if (begin == std::string::npos) {
      absent = true;
      return true;
    }
    ++begin;
  }
  const std::string head = token.substr(begin, token.find('/', begin) - begin);
  if (head.empty()) {
    absent = which > 0;
    return which > 0;
  }
  size_t used = 0;
  long v = 0;
  try {
    v = std::stol(head, &used);
  } catch (...) {
    return false;
  }
  if (used != head.size() || v == 0) return false;
  const long idx = v > 0 ? v - 1 : count + v;
  if (idx < 0 || idx >= count) return false;
  out = static_cast<int>(idx);
  return true;
}

bool parseIndex(const std::string& token, int vertexCount, int& out) {
  bool absent = false;
  return parseIndexPart(token, 0, vertexCount, out, absent);
}

std::string shown(const std::string& text, size_t most) {
  return text.size() > most ? text.substr(0, most - 3) + "..." : text;
}

// The rest of a line after its tag, without the surrounding blanks.
std::string restOfLine(std::istringstream& ls) {
  std::string rest;
  std::getline(ls, rest);
  const size_t a = rest.find_first_not_of(" \t"), b = rest.find_last_not_of(" \t\r");
  return a == std::string::npos ? std::string() : rest.substr(a, b - a + 1);
}

}  // namespace

Expected<MaterialLibrary> parseMtl(const std::string& text, const std::string& source, const TextureReader& textures) {
  MaterialLibrary lib;
  std::istringstream in(withLfLineEnds(text));
  std::string line, current;
  std::map<std::string, int> textureOf;  // a file named twice is read once
  int lineNo = 0;
  while (std::getline(in, line)) {
    ++lineNo;
    std::istringstream ls(line);
    std::string tag;
    if (!(ls >> tag) || tag[0] == '#') continue;
    const std::string where = source + " line " + std::to_string(lineNo);
    if (tag == "newmtl") {
      current = restOfLine(ls);
      if (current.empty()) return invalidArgument(where + ": newmtl needs a material name");
      if (lib.materials.count(current)) return invalidArgument(where + ": material \"" + shown(current, 40) + "\" defined twice");
      if (static_cast<int>(lib.materials.size()) >= kMaxObjMaterials)
        return invalidArgument(where + ": more than " + std::to_string(kMaxObjMaterials) + " materials");
      lib.materials[current] = ObjMaterial{};
    } else if (tag == "Kd" || tag == "map_Kd") {
      if (current.empty()) return invalidArgument(where + ": " + tag + " before any newmtl");
      ObjMaterial& m = lib.materials[current];
      if (tag == "Kd") {
        double r, g, b;
        std::string extra;
        if (!(ls >> r >> g >> b) || (ls >> extra) || !(r >= 0 && r <= 1) || !(g >= 0 && g <= 1) || !(b >= 0 && b <= 1))
          return invalidArgument(where + ": expected `Kd r g b` with three numbers in [0, 1], got \"" + shown(line, 80) + "\"");
        m.kd = {r, g, b};
      } else {
        // map_Kd [options] FILE: the file is the last word.
        std::string word, file;
        while (ls >> word) file = word;
        if (file.empty()) return invalidArgument(where + ": map_Kd needs a file name");
        if (!textures) continue;
        auto it = textureOf.find(file);
        if (it == textureOf.end()) {
          if (static_cast<int>(lib.textures.size()) >= kMaxObjTextures)
            return invalidArgument(where + ": more than " + std::to_string(kMaxObjTextures) + " textures");
          BM_ASSIGN_OR_RETURN(Texture t, textures(file, where));
          lib.textures.push_back(std::move(t));
          it = textureOf.emplace(file, static_cast<int>(lib.textures.size()) - 1).first;
        }
        m.texture = it->second;
      }
    }
  }
  return lib;
}

Expected<VirtualObject> parseObj(const std::string& text, const std::string& source, const MtlReader& mtl) {
  VirtualObject o;
  o.name = source;
  std::vector<cv::Vec3d> vertices;
  std::vector<cv::Vec2d> uvs;
  std::map<std::string, ObjMaterial> materials;
  ObjMaterial material;  // the current one: white until a usemtl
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
    } else if (tag == "vt") {
      // vt u [v [w]]: v is 0 when left out, w is not used.
      double u = 0, v = 0;
      std::string second;
      bool ok = static_cast<bool>(ls >> u);
      if (ok && (ls >> second)) {
        try {
          size_t used = 0;
          v = std::stod(second, &used);
          ok = used == second.size();
        } catch (...) {
          ok = false;
        }
      }
      if (!ok || !std::isfinite(u) || !std::isfinite(v) || std::abs(u) > 1e6 || std::abs(v) > 1e6)
        return invalidArgument(where + ": expected `vt u [v]` with finite numbers (at most 1e6), got \"" +
                               shown(line, 80) + "\"");
      uvs.emplace_back(u, v);
    } else if (tag == "mtllib") {
      if (!mtl) continue;
      const std::string name = restOfLine(ls);
      if (name.empty()) return invalidArgument(where + ": mtllib needs a file name");
      BM_ASSIGN_OR_RETURN(MaterialLibrary lib, mtl(name, where));
      const int base = static_cast<int>(o.textures.size());
      if (base + static_cast<int>(lib.textures.size()) > kMaxObjTextures)
        return invalidArgument(where + ": more than " + std::to_string(kMaxObjTextures) + " textures");
      for (Texture& t : lib.textures) o.textures.push_back(std::move(t));
      for (auto& [n, m] : lib.materials) {
        if (m.texture >= 0) m.texture += base;
        materials[n] = m;
        if (static_cast<int>(materials.size()) > kMaxObjMaterials)
          return invalidArgument(where + ": more than " + std::to_string(kMaxObjMaterials) + " materials");
      }
    } else if (tag == "usemtl") {
      if (!mtl) continue;
      const std::string name = restOfLine(ls);
      auto it = materials.find(name);
      if (it == materials.end())
        return invalidArgument(where + ": usemtl \"" + shown(name, 40) + "\": no such material in the mtllib files read above");
      material = it->second;
    } else if (tag == "f") {
      std::vector<int> idx, tidx;
      bool allUv = true;
      std::string token;
      while (ls >> token) {
        int i = 0, ti = -1;
        if (!parseIndex(token, static_cast<int>(vertices.size()), i))
          return invalidArgument(where + ": face index \"" + (token.size() > 40 ? token.substr(0, 37) + "..." : token) + "\" is not a vertex defined above (1.." +
                                 std::to_string(vertices.size()) + ", or negative from the end)");
        // The texture coordinate matters (and is checked) only under a textured material.
        bool absent = false;
        if (material.texture >= 0 && !parseIndexPart(token, 1, static_cast<int>(uvs.size()), ti, absent))
          return invalidArgument(where + ": texture coordinate index in \"" + shown(token, 40) +
                                 "\" is not a vt defined above (1.." + std::to_string(uvs.size()) +
                                 ", or negative from the end)");
        if (absent) allUv = false;
        idx.push_back(i);
        tidx.push_back(ti);
      }
      if (idx.size() != 3 && idx.size() != 4)
        return invalidArgument(where + ": a face needs 3 or 4 vertices, got " + std::to_string(idx.size()));
      if (material.texture >= 0 && !allUv)
        return invalidArgument(where + ": the material has a texture (map_Kd) but the face's vertices have no "
                                       "texture coordinates (f v/vt ...)");
      auto tri = [&](int a, int b, int c) {
        Primitive p;
        p.shape = Shape::kTriangle;
        p.origin = vertices[static_cast<size_t>(a)];
        p.edgeS = vertices[static_cast<size_t>(b)] - p.origin;
        p.edgeT = vertices[static_cast<size_t>(c)] - p.origin;
        p.material = Material::kFlat;
        p.albedo = material.kd;
        p.texture = material.texture;
        if (cv::norm(p.edgeS.cross(p.edgeT)) > 0) o.primitives.push_back(p);  // degenerate: nothing to draw
      };
      auto triAt = [&](size_t a, size_t b, size_t c) {
        const size_t before = o.primitives.size();
        tri(idx[a], idx[b], idx[c]);
        if (o.primitives.size() > before && material.texture >= 0) {
          Primitive& p = o.primitives.back();
          const cv::Vec2d ua = uvs[static_cast<size_t>(tidx[a])], ub = uvs[static_cast<size_t>(tidx[b])],
                          uc = uvs[static_cast<size_t>(tidx[c])];
          p.uvOrigin = ua;
          p.uvS = ub - ua;
          p.uvT = uc - ua;
        }
      };
      triAt(0, 1, 2);
      if (idx.size() == 4) triAt(0, 2, 3);
      if (o.primitives.size() > static_cast<size_t>(limits::kMaxObjTriangles))
        return invalidArgument(where + ": more than " + std::to_string(limits::kMaxObjTriangles) +
                               " triangles; composite draws every triangle at every sample, so an object is kept "
                               "to that many (docs/input-limits.md): simplify the mesh");
    }
  }
  if (o.primitives.empty()) return invalidArgument(source + ": no face (an OBJ needs `v` and `f` lines)");
  return o;
}

namespace {

double srgbToLinear(double c) { return c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4); }

// A map_Kd PNG (8-bit grey or RGB, 16-bit grey) as a Texture: linear R, G, B.
Expected<Texture> readTexture(const std::filesystem::path& file, const std::string& where) {
  BM_ASSIGN_OR_RETURN(PngInfo info, readPngInfo(file));
  if (static_cast<int64_t>(info.width) * info.height > kMaxTexturePixels)
    return invalidArgument(where + ": " + file.string() + " is " + std::to_string(info.width) + "x" +
                           std::to_string(info.height) + ", beyond a texture's " + std::to_string(kMaxTexturePixels) +
                           " pixels");
  cv::Mat image;
  if (info.channels == 3) {
    auto bgr = readPngBgr(file);
    if (!bgr) return bgr.status().withContext(where);
    cv::cvtColor(*bgr, image, cv::COLOR_BGR2RGB);
  } else if (info.channels == 1) {
    auto grey = readPngGray(file);
    if (!grey) return grey.status().withContext(where);
    cv::cvtColor(*grey, image, cv::COLOR_GRAY2RGB);
  } else {
    return invalidArgument(where + ": " + file.string() + ": a texture is a grey or RGB PNG (no alpha)");
  }
  // A 256-entry table for 8 bits (every texture an 8-bit PNG but a 16-bit grey one).
  Texture t(image.rows, image.cols, CV_32FC3);
  const double top = image.depth() == CV_16U ? 65535.0 : 255.0;
  for (int y = 0; y < image.rows; ++y)
    for (int x = 0; x < image.cols; ++x)
      for (int c = 0; c < 3; ++c) {
        const double v = image.depth() == CV_16U ? image.at<cv::Vec<uint16_t, 3>>(y, x)[c] : image.at<cv::Vec3b>(y, x)[c];
        t.at<cv::Vec3f>(y, x)[c] = static_cast<float>(srgbToLinear(v / top));
      }
  return t;
}

}  // namespace

Expected<VirtualObject> loadObj(const std::filesystem::path& path) {
  BM_ASSIGN_OR_RETURN(std::string text, readFile(path, limits::kObjBytes));
  const std::filesystem::path folder = path.parent_path().empty() ? std::filesystem::path(".") : path.parent_path();
  MtlReader mtl = [&](const std::string& name, const std::string& where) -> Expected<MaterialLibrary> {
    BM_ASSIGN_OR_RETURN(std::filesystem::path file, resolveInside(folder, name, where + ": mtllib"));
    auto mtlText = readFile(file, limits::kObjBytes);
    if (!mtlText) return mtlText.status().withContext(where + ": mtllib");
    const std::filesystem::path mtlFolder = file.parent_path();
    TextureReader textures = [&](const std::string& image, const std::string& at) -> Expected<Texture> {
      BM_ASSIGN_OR_RETURN(std::filesystem::path png, resolveInside(mtlFolder, image, at + ": map_Kd"));
      return readTexture(png, at + ": map_Kd");
    };
    return parseMtl(*mtlText, file.string(), textures);
  };
  BM_ASSIGN_OR_RETURN(VirtualObject o, parseObj(text, path.string(), mtl));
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

double sampleTexture(const Texture& texture, double u, double v, int channel) {
  if (texture.empty()) return 1.0;
  const int w = texture.cols, h = texture.rows;
  // Repeating; texel centres at (i + 1/2) / w; row 0 at v = 1.
  const double fu = u - std::floor(u), fv = (1.0 - v) - std::floor(1.0 - v);
  const double x = fu * w - 0.5, y = fv * h - 0.5;
  const double x0 = std::floor(x), y0 = std::floor(y);
  const double ax = x - x0, ay = y - y0;
  auto wrap = [](int i, int n) { return ((i % n) + n) % n; };
  const int xa = wrap(static_cast<int>(x0), w), xb = wrap(static_cast<int>(x0) + 1, w);
  const int ya = wrap(static_cast<int>(y0), h), yb = wrap(static_cast<int>(y0) + 1, h);
  auto at = [&](int yy, int xx) {
    const cv::Vec3f& p = texture.at<cv::Vec3f>(yy, xx);
    return channel < 0 ? 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2] : static_cast<double>(p[channel]);
  };
  return (1 - ay) * ((1 - ax) * at(ya, xa) + ax * at(ya, xb)) + ay * ((1 - ax) * at(yb, xa) + ax * at(yb, xb));
}

bool shadeSample(const Primitive& p, int twinId, double inkLevel, double paperLevel, double s, double t, double& level,
                 const std::vector<Texture>* textures, int channel) {
  const bool inside = p.shape == Shape::kParallelogram ? (s >= 0.0 && s <= 1.0 && t >= 0.0 && t <= 1.0)
                                                       : (s >= 0.0 && t >= 0.0 && s + t <= 1.0);
  if (!inside) return false;
  // A textured primitive's texel (its albedo is already in the shade).
  auto texel = [&]() {
    if (p.texture < 0 || !textures || p.texture >= static_cast<int>(textures->size())) return 1.0;
    const cv::Vec2d uv = p.uvOrigin + s * p.uvS + t * p.uvT;
    return sampleTexture((*textures)[static_cast<size_t>(p.texture)], uv[0], uv[1], channel);
  };
  switch (p.material) {
    case Material::kFlat:
      level = p.texture < 0 ? inkLevel + (paperLevel - inkLevel) * p.shade
                            : inkLevel + (paperLevel - inkLevel) * p.shade * texel();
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

void prepareForView(VirtualObject& object, const cv::Matx33d& rotation, const cv::Vec3d& translationM, double sizeM,
                    int channel) {
  const cv::Vec3d light = cv::normalize(cv::Vec3d(0.4, -0.6, -1.0));  // towards the upper-left light, camera frame
  std::vector<Primitive> kept;
  for (Primitive p : object.primitives) {
    const cv::Vec3d n = cv::normalize(rotation * p.edgeS.cross(p.edgeT));
    const cv::Vec3d centre = rotation * ((p.origin + 0.5 * p.edgeS + 0.5 * p.edgeT) * sizeM) + translationM;
    if (object.closedConvex && n.dot(centre) >= 0) continue;  // faces away from the camera
    const double lambert = std::abs(n.dot(light));
    if (p.material != Material::kTwin) p.shade = 0.35 + 0.65 * lambert;
    if (p.material != Material::kTwin && p.albedo != cv::Vec3d(1.0, 1.0, 1.0))
      p.shade *= channel < 0 ? 0.2126 * p.albedo[0] + 0.7152 * p.albedo[1] + 0.0722 * p.albedo[2]
                             : p.albedo[channel];
    kept.push_back(p);
  }
  object.primitives = std::move(kept);
}

}  // namespace blurmatch::render

#include "acquisition/calibration.h"

#include <cmath>
#include <cstdlib>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "config/files.h"
#include "config/limits.h"
#include "config/strict_parse.h"
#include "config/validators.h"

namespace blurmatch::acquisition {
namespace {

// The numbers of a matrix node: {data: [...]} or a plain sequence.
bool numbers(const YAML::Node& n, std::vector<double>& out) {
  YAML::Node seq = n.IsMap() ? n["data"] : n;
  if (!seq || !seq.IsSequence()) return false;
  out.clear();
  for (const auto& v : seq) out.push_back(v.as<double>());
  return true;
}

}  // namespace

Expected<session::Intrinsics> loadIntrinsics(const std::filesystem::path& path, int expectWidth, int expectHeight) {
  const std::string name = path.string();
  auto text = readFile(path, limits::kYamlBytes);
  if (!text) {
    if (text.status().code() == StatusCode::kNotFound) return notFound(name + ": calibration file not found");
    return text.status();
  }
  std::string s = withLfLineEnds(*text);  // CR or CR LF line ends, a UTF-8 byte order mark: as LF
  // OpenCV writes a "%YAML:1.0" directive that yaml-cpp does not take; the line
  // is kept empty so that line numbers stay those of the file.
  if (s.rfind("%YAML:", 0) == 0) s = s.substr(s.find('\n') == std::string::npos ? s.size() : s.find('\n'));
  BM_ASSIGN_OR_RETURN(YAML::Node root, loadYamlStrict(s, name));
  try {
    if (!root.IsMap()) return invalidArgument(name + ": not a calibration file (not a YAML map)");
    std::vector<double> k, d;
    const char* kKey = root["camera_matrix"] ? "camera_matrix" : root["K"] ? "K" : root["k"] ? "k" : nullptr;
    const char* dKey = root["distortion_coefficients"] ? "distortion_coefficients"
                       : root["D"]                     ? "D"
                       : root["d"]                     ? "d"
                                                       : nullptr;
    if (!kKey)
      return invalidArgument(name + ": no camera_matrix (OpenCV or ROS camera_info) and no K (CameraInfo)");
    if (!numbers(root[kKey], k) || k.size() != 9)
      return invalidArgument(name + ": " + kKey + " is not a 3x3 matrix (" + std::to_string(k.size()) + " values)");
    if (dKey && !numbers(root[dKey], d)) return invalidArgument(name + ": " + dKey + " is not a list of numbers");
    for (const auto* values : {&k, &d})
      for (double v : *values)
        if (!std::isfinite(v))
          return invalidArgument(name + ": " + (values == &k ? kKey : dKey) + " holds a value that is not a finite number");
    if (root["distortion_model"]) {
      std::string model = root["distortion_model"].as<std::string>();
      if (model != "plumb_bob" && model != "radtan")
        return unsupported(name + ": distortion_model " + model + " is not OpenCV's (k1, k2, p1, p2, k3)");
    }
    if (!d.empty() && d.size() < 4)
      return invalidArgument(name + ": " + dKey + " has " + std::to_string(d.size()) + " values, need 4 or 5");
    if (d.size() > 5) {
      bool extraZero = true;
      for (size_t i = 5; i < d.size(); ++i) extraZero = extraZero && d[i] == 0.0;
      if (!extraZero)
        return unsupported(name + ": " + std::to_string(d.size()) +
                           " distortion coefficients (rational/thin-prism model); session.json holds k1 k2 p1 p2 k3");
    }
    // The image size, where the file gives it: read as a number, judged by the
    // shared validator (an integer within the session limits), the key named.
    int w = 0, h = 0;
    const char* wKey = root["image_width"] ? "image_width" : root["width"] ? "width" : nullptr;
    const char* hKey = root["image_height"] ? "image_height" : root["height"] ? "height" : nullptr;
    if (wKey || hKey) {
      if (!wKey || !hKey)
        return invalidArgument(name + ": " + (wKey ? wKey : hKey) + " is given without " +
                               (wKey ? "image_height" : "image_width") + "; give both or neither");
      double wd = 0, hd = 0;
      for (auto [key, out] : {std::pair<const char*, double*>{wKey, &wd}, {hKey, &hd}}) {
        const YAML::Node n = root[key];
        char* end = nullptr;
        if (n.IsScalar()) *out = std::strtod(n.Scalar().c_str(), &end);
        if (!n.IsScalar() || n.Scalar().empty() || end == nullptr || *end != '\0')
          return invalidArgument(name + ": " + key + ": expected a number of pixels, got " +
                                 (n.IsScalar() ? "\"" + n.Scalar() + "\"" : std::string("a list or mapping")));
      }
      if (auto bad = validators::imageSize(wd, hd))
        return invalidArgument(name + ": " + (bad->field == "width" ? wKey : hKey) + ": " + bad->text);
      w = static_cast<int>(wd), h = static_cast<int>(hd);
    }
    if (expectWidth > 0 && expectHeight > 0 && w > 0 && h > 0 && (w != expectWidth || h != expectHeight))
      return invalidArgument(name + ": calibrated for " + std::to_string(w) + "x" + std::to_string(h) +
                             " images, but the camera delivers " + std::to_string(expectWidth) + "x" +
                             std::to_string(expectHeight));
    validators::Intrinsics check;
    check.fx = k[0], check.skew = k[1], check.cx = k[2], check.k10 = k[3], check.fy = k[4], check.cy = k[5];
    check.lastRow = {k[6], k[7], k[8]};
    for (size_t i = 0; i < d.size() && i < 5; ++i) check.distortion[i] = d[i];
    const bool sized = w > 0 && h > 0;
    if (auto bad = validators::intrinsics(check, sized ? w : expectWidth, sized ? h : expectHeight)) {
      // Named as the file names it: K's entries, or the distortion's key.
      std::string field = bad->field;
      if (field == "fx") field = std::string(kKey) + "[0][0] (fx)";
      else if (field == "fy") field = std::string(kKey) + "[1][1] (fy)";
      else if (field == "cx") field = std::string(kKey) + "[0][2] (cx)";
      else if (field == "cy") field = std::string(kKey) + "[1][2] (cy)";
      else if (field == "skew") field = std::string(kKey) + "[0][1] (skew)";
      else if (field.rfind("K[", 0) == 0) field = std::string(kKey) + field.substr(1);
      else if (field.rfind("distortion", 0) == 0 && dKey) field = std::string(dKey) + field.substr(10);
      return invalidArgument(name + ": " + field + ": " + bad->text);
    }
    session::Intrinsics out;
    out.fx = k[0];
    out.fy = k[4];
    out.cx = k[2];
    out.cy = k[5];
    for (size_t i = 0; i < d.size() && i < 5; ++i) out.distortion[i] = d[i];
    return out;
  } catch (const YAML::Exception& e) {
    return invalidArgument(name + " line " + std::to_string(e.mark.line + 1) + ": " + e.msg);
  }
}

}  // namespace blurmatch::acquisition

// JSON conversion of the session records, exactly the keys of
// docs/session-format.md. Unknown keys are kept in `extra` and written back.
#include "session/session.h"

#include <cmath>
#include <cstdio>
#include <limits>
#include <set>
#include <string>

#include "config/config.h"
#include "config/limits.h"
#include "config/validators.h"
#include "session/session_json_util.h"

namespace blurmatch::session {

using nlohmann::json;
using nlohmann::ordered_json;

namespace {

constexpr int64_t kInt64Max = std::numeric_limits<int64_t>::max();
constexpr double kInf = std::numeric_limits<double>::infinity();

// Written keys in the order of the spec, so that a person reading the files sees
// them as documented; then the fields this version does not know.
void appendExtra(ordered_json& out, const json& extra) {
  if (!extra.is_object()) return;
  for (auto it = extra.begin(); it != extra.end(); ++it) {
    if (!out.contains(it.key())) out[it.key()] = ordered_json(it.value());
  }
}

ordered_json orderedCamera(const CameraInfo& c) {
  ordered_json j;
  j["width"] = c.width;
  j["height"] = c.height;
  j["pixel_format"] = c.pixelFormat;
  j["bit_depth"] = c.bitDepth;
  if (c.intrinsics) {
    j["fx"] = c.intrinsics->fx;
    j["fy"] = c.intrinsics->fy;
    j["cx"] = c.intrinsics->cx;
    j["cy"] = c.intrinsics->cy;
    j["distortion"] = c.intrinsics->distortion;
  }
  appendExtra(j, c.extra);
  return j;
}

ordered_json orderedMarker(const MarkerInfo& m) {
  ordered_json j = ordered_json::object();
  if (m.sizeM) j["size_m"] = *m.sizeM;
  if (m.id) j["id"] = *m.id;
  appendExtra(j, m.extra);
  return j;
}

}  // namespace

ordered_json toOrderedJson(const SessionInfo& info) {
  ordered_json j;
  j["format"] = info.format;
  j["source"] = info.source;
  j["camera"] = orderedCamera(info.camera);
  if (info.marker) j["marker"] = orderedMarker(*info.marker);
  appendExtra(j, info.extra);
  return j;
}

ordered_json toOrderedJson(const FrameRecord& f) {
  ordered_json j;
  j["index"] = f.index;
  if (f.file) j["file"] = *f.file;
  if (f.timestampNs) j["timestamp_ns"] = *f.timestampNs;
  if (f.exposureUs) j["exposure_us"] = *f.exposureUs;
  if (f.gainDb) j["gain_db"] = *f.gainDb;
  if (f.triggerIndex) j["trigger_index"] = *f.triggerIndex;
  j["status"] = f.status;
  appendExtra(j, f.extra);
  return j;
}

ordered_json toOrderedJson(const TruthRecord& t) {
  ordered_json j;
  j["index"] = t.index;
  j["r_px"] = t.rPx;
  j["l_px"] = t.lPx;
  j["theta_rad"] = t.thetaRad;
  j["rvec"] = t.rvec;
  j["tvec"] = t.tvec;
  j["effects"] = t.effects.is_object() ? ordered_json(t.effects) : ordered_json::object();
  if (t.exposureUs) j["exposure_us"] = *t.exposureUs;
  appendExtra(j, t.extra);
  return j;
}

json toJson(const SessionInfo& info) { return json(toOrderedJson(info)); }
json toJson(const FrameRecord& frame) { return json(toOrderedJson(frame)); }
json toJson(const TruthRecord& truth) { return json(toOrderedJson(truth)); }

bool isColour(const CameraInfo& camera) {
  const auto f = pixelFormatFromName(camera.pixelFormat);
  return f && pixelFormatIsColour(*f);
}

Status refuseColourForEstimation(const SessionInfo& info, const std::string& where) {
  if (!isColour(info.camera)) return Status::ok();
  return unsupported(where + ": camera.pixel_format \"" + info.camera.pixelFormat + "\": " + kColourRefusal);
}

std::string frameFileName(int64_t index) {
  char name[48];
  std::snprintf(name, sizeof(name), "frames/%06lld.png", static_cast<long long>(index));
  return name;
}

Expected<SessionInfo> sessionInfoFromJson(const json& j, const std::string& where) {
  if (!j.is_object()) return invalidArgument(where + ": expected a JSON object, got " + briefJson(j));
  SessionInfo info;
  FieldReader top(j, where, "");

  BM_ASSIGN_OR_RETURN(std::string format, top.requiredString("format"));
  if (format != kFormat) {
    return unsupported(where + ": format \"" + format + "\" is not known (this build reads " + kFormat + ")");
  }
  info.format = format;
  BM_ASSIGN_OR_RETURN(auto source, top.optionalString("source", /*allowEmpty=*/true));
  info.source = source.value_or("");

  // camera
  BM_ASSIGN_OR_RETURN(const json* camera, top.requiredObject("camera"));
  FieldReader cam(*camera, where, "camera.");
  const std::string side = "an integer from 1 to " + std::to_string(limits::kMaxImageSide);
  // JSON integers here; their range by the shared validators (config/validators.h).
  constexpr int64_t kAnyInt = std::numeric_limits<int64_t>::max();
  BM_ASSIGN_OR_RETURN(int64_t width, cam.requiredInt("width", -kAnyInt, kAnyInt, side));
  BM_ASSIGN_OR_RETURN(int64_t height, cam.requiredInt("height", -kAnyInt, kAnyInt, side));
  if (auto bad = validators::imageSize(double(width), double(height)))
    return invalidArgument(bad->toString(where + ": camera."));
  BM_ASSIGN_OR_RETURN(int64_t bitDepth, cam.requiredInt("bit_depth", -kAnyInt, kAnyInt, "an integer from 1 to 16"));
  if (auto bad = validators::bitDepth(double(bitDepth))) return invalidArgument(bad->toString(where + ": camera."));
  info.camera.width = static_cast<int>(width);
  info.camera.height = static_cast<int>(height);
  info.camera.bitDepth = static_cast<int>(bitDepth);
  BM_ASSIGN_OR_RETURN(auto pixelFormat, cam.optionalString("pixel_format", /*allowEmpty=*/false));
  info.camera.pixelFormat = pixelFormat.value_or(bitDepth <= 8 ? "Mono8" : "Mono16");
  // Colour (docs/session-format.md "Colour cameras"): a Bayer mosaic or RGB8, by
  // its PFNC name; any other colour name is not one this build can read at all.
  // Whether a colour session is read is the reader's choice (ReadOptions::colour).
  if (auto known = pixelFormatFromName(info.camera.pixelFormat); known && pixelFormatIsColour(*known)) {
    if (bitDepth > pixelFormatBitDepth(*known))
      return invalidArgument(where + ": camera.bit_depth " + std::to_string(bitDepth) + " is more than " +
                             info.camera.pixelFormat + " holds (" + std::to_string(pixelFormatBitDepth(*known)) +
                             " bits)");
  } else {
    for (const char* colour : {"Bayer", "RGB", "BGR", "YUV", "YCbCr"})
      if (info.camera.pixelFormat.rfind(colour, 0) == 0)
        return unsupported(where + ": camera.pixel_format \"" + info.camera.pixelFormat +
                           "\" is a colour format this build does not read (it reads Mono8 to Mono16, the "
                           "Bayer RG/GR/GB/BG 8, 10, 12 and 16 bit mosaics and RGB8)");
  }

  static const char* kIntrinsicKeys[] = {"fx", "fy", "cx", "cy"};
  std::string present, absent;
  for (const char* k : kIntrinsicKeys) {
    std::string& list = cam.has(k) ? present : absent;
    list += (list.empty() ? "" : ", ") + std::string("camera.") + k;
  }
  std::optional<std::array<double, 5>> distortion;
  if (cam.has("distortion")) {
    const json& d = cam.raw("distortion");
    if (!d.is_array() || d.size() != 5)
      return cam.error("distortion", "expected an array of 5 numbers (k1, k2, p1, p2, k3)", &d);
    std::array<double, 5> values{};
    for (size_t i = 0; i < 5; ++i) {
      if (!d[i].is_number())
        return invalidArgument(where + ": camera.distortion[" + std::to_string(i) + "]: expected a number, got " +
                               briefJson(d[i]));
      values[i] = d[i].get<double>();
    }
    distortion = values;
  }
  if (!present.empty() && !absent.empty()) {
    return invalidArgument(where + ": camera: intrinsics are partial: " + absent + " missing (" + present +
                           " given); give all of fx, fy, cx, cy or none");
  }
  if (!present.empty()) {
    Intrinsics in;
    BM_ASSIGN_OR_RETURN(in.fx, cam.requiredNumber("fx", 0.0, kInf, "a positive number", /*exclusiveMin=*/true));
    BM_ASSIGN_OR_RETURN(in.fy, cam.requiredNumber("fy", 0.0, kInf, "a positive number", /*exclusiveMin=*/true));
    BM_ASSIGN_OR_RETURN(in.cx, cam.requiredNumber("cx", -kInf, kInf, "a number"));
    BM_ASSIGN_OR_RETURN(in.cy, cam.requiredNumber("cy", -kInf, kInf, "a number"));
    if (distortion) in.distortion = *distortion;
    validators::Intrinsics k;
    k.fx = in.fx, k.fy = in.fy, k.cx = in.cx, k.cy = in.cy, k.distortion = in.distortion;
    if (auto bad = validators::intrinsics(k, info.camera.width, info.camera.height))
      info.refused.push_back(bad->toString(where + ": camera.") +
                             "; the intrinsics are not used: the PSF is estimated, the pose is not");
    else
      info.camera.intrinsics = in;
  } else if (distortion) {
    for (double v : *distortion) {
      if (v != 0.0)
        return invalidArgument(where + ": camera.distortion is given without fx, fy, cx, cy; "
                               "distortion needs the intrinsics it belongs to");
    }
  }
  cam.markUsed("distortion");
  // camera.white_balance (colour cameras): [R, B], the gains relative to G the camera reported.
  if (cam.has("white_balance")) {
    const json& w = cam.raw("white_balance");
    const auto gain = [](const json& v) { return v.is_number() && std::isfinite(v.get<double>()) && v.get<double>() > 0; };
    if (!w.is_array() || w.size() != 2 || !gain(w[0]) || !gain(w[1]))
      return cam.error("white_balance", "expected [R, B], two positive numbers (the gains relative to G)", &w);
  }
  info.camera.extra = cam.rest();

  // marker (optional)
  BM_ASSIGN_OR_RETURN(const json* marker, top.optionalObject("marker"));
  if (marker) {
    FieldReader mk(*marker, where, "marker.");
    MarkerInfo m;
    BM_ASSIGN_OR_RETURN(m.sizeM, mk.optionalNumber("size_m", 0.0, kInf, "a positive number (metres)", true));
    if (m.sizeM)
      if (auto bad = validators::markerSize(*m.sizeM)) {
        info.refused.push_back(bad->toString(where + ": marker.") +
                               "; the marker's size is not used: the PSF is estimated, the pose is not");
        m.sizeM.reset();
      }
    BM_ASSIGN_OR_RETURN(auto id, mk.optionalInt("id", 0, 255, "an integer from 0 to 255"));
    if (id) m.id = static_cast<int>(*id);
    m.extra = mk.rest();
    info.marker = m;
  }
  info.extra = top.rest();
  return info;
}

Expected<FrameRecord> frameFromJson(const json& j, const std::string& where) {
  if (!j.is_object()) return invalidArgument(where + ": expected a JSON object, got " + briefJson(j));
  FieldReader r(j, where, "");
  FrameRecord f;
  BM_ASSIGN_OR_RETURN(f.index, r.requiredInt("index", 0, kInt64Max, "a non-negative integer"));
  BM_ASSIGN_OR_RETURN(f.file, r.optionalString("file", /*allowEmpty=*/false));
  if (f.file && !f.file->empty() && f.file->front() == '/')
    return r.error("file", "expected a path relative to the session folder", &r.raw("file"));
  BM_ASSIGN_OR_RETURN(f.timestampNs, r.optionalInt("timestamp_ns", std::numeric_limits<int64_t>::min(), kInt64Max,
                                                   "an integer (nanoseconds)"));
  BM_ASSIGN_OR_RETURN(f.exposureUs, r.optionalNumber("exposure_us", 0.0, kInf, "a non-negative number (microseconds)"));
  BM_ASSIGN_OR_RETURN(f.gainDb, r.optionalNumber("gain_db", -kInf, kInf, "a number (dB)"));
  BM_ASSIGN_OR_RETURN(f.triggerIndex, r.optionalInt("trigger_index", 0, kInt64Max, "a non-negative integer"));
  BM_ASSIGN_OR_RETURN(f.status, r.requiredString("status"));
  if (f.status.empty()) return r.error("status", "expected a non-empty word (ok, incomplete, missing, ...)", &r.raw("status"));
  if (f.status == "ok" && !f.file)
    return invalidArgument(where + ": status \"ok\" but no \"file\" (a frame without an image needs a status "
                           "such as \"missing\")");
  f.extra = r.rest();
  return f;
}

Expected<TruthRecord> truthFromJson(const json& j, const std::string& where) {
  if (!j.is_object()) return invalidArgument(where + ": expected a JSON object, got " + briefJson(j));
  FieldReader r(j, where, "");
  TruthRecord t;
  BM_ASSIGN_OR_RETURN(t.index, r.requiredInt("index", 0, kInt64Max, "a non-negative integer"));
  BM_ASSIGN_OR_RETURN(t.rPx, r.requiredNumber("r_px", 0.0, kInf, "a non-negative number (pixels)"));
  BM_ASSIGN_OR_RETURN(t.lPx, r.requiredNumber("l_px", 0.0, kInf, "a non-negative number (pixels)"));
  BM_ASSIGN_OR_RETURN(t.thetaRad, r.requiredNumber("theta_rad", -kInf, kInf, "a number (radians)"));
  BM_ASSIGN_OR_RETURN(t.rvec, r.requiredVec3("rvec"));
  BM_ASSIGN_OR_RETURN(t.tvec, r.requiredVec3("tvec"));
  BM_ASSIGN_OR_RETURN(const json* effects, r.optionalObject("effects"));
  t.effects = effects ? *effects : json::object();
  BM_ASSIGN_OR_RETURN(t.exposureUs, r.optionalNumber("exposure_us", 0.0, kInf, "a non-negative number (microseconds)"));
  t.extra = r.rest();
  return t;
}

}  // namespace blurmatch::session

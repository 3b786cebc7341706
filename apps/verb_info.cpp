// blurmatch info SESSION: validates a session folder and prints its summary.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include <opencv2/imgproc.hpp>

#include "apps/verb.h"
#include "config/config.h"
#include "config/files.h"
#include "config/validators.h"
#include "render/live_window.h"
#include "session/rig_index.h"
#include "session/session.h"
#include "session/session_summary.h"

namespace blurmatch::app {
namespace {

using nlohmann::ordered_json;
using session::SessionInfo;
using session::SessionSummary;

// A number with at most `decimals` decimals and no trailing zeros: 8000, 511.5, 0.3927.
std::string num(double v, int decimals = 3) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", decimals, v);
  std::string s = buf;
  if (s.find('.') != std::string::npos) {
    while (s.back() == '0') s.pop_back();
    if (s.back() == '.') s.pop_back();
  }
  return s == "-0" ? "0" : s;
}

bool allZero(const std::array<double, 5>& d) {
  for (double v : d)
    if (v != 0.0) return false;
  return true;
}

std::string describeIntrinsics(const session::CameraInfo& cam) {
  if (!cam.intrinsics) return "uncalibrated (no pose)";
  const auto& in = *cam.intrinsics;
  std::string s = "fx " + num(in.fx) + ", fy " + num(in.fy) + ", cx " + num(in.cx) + ", cy " + num(in.cy) + " px; ";
  if (allZero(in.distortion)) return s + "no distortion";
  static const char* kNames[] = {"k1", "k2", "p1", "p2", "k3"};
  s += "distortion";
  for (size_t i = 0; i < 5; ++i) s += std::string(i ? ", " : " ") + kNames[i] + " " + num(in.distortion[i], 6);
  return s;
}

// "Bayer RG mosaic (stored raw)", "RGB (three channels)", "" for mono.
std::string describeColour(const session::CameraInfo& cam) {
  const auto f = pixelFormatFromName(cam.pixelFormat);
  if (!f || !pixelFormatIsColour(*f)) return "";
  if (*f == PixelFormat::kRGB8) return "colour: RGB, three channels";
  return "colour: Bayer " + std::string(bayerPatternName(pixelFormatBayerPattern(*f))) +
         " mosaic, stored raw (one channel)";
}

// camera.white_balance as the camera reported it ([R, B] relative to G), if given as two numbers.
std::optional<std::array<double, 2>> whiteBalanceOf(const session::CameraInfo& cam) {
  if (!cam.extra.contains("white_balance")) return std::nullopt;
  const auto& w = cam.extra["white_balance"];
  if (!w.is_array() || w.size() != 2 || !w[0].is_number() || !w[1].is_number()) return std::nullopt;
  return std::array<double, 2>{w[0].get<double>(), w[1].get<double>()};
}

std::string describeMarker(const SessionInfo& info) {
  if (!info.marker) return "none configured (ID from detection)";
  const auto& m = *info.marker;
  std::string size = m.sizeM ? num(*m.sizeM * 1000.0, 2) + " mm" : "size not given";
  std::string id = m.id ? "id " + std::to_string(*m.id) : "id from detection";
  return size + ", " + id;
}

// A frame whose line or image did not pass: what `info` found by decoding every frame.
struct FrameProblem {
  int64_t index = 0;
  std::string message;
};

struct Findings {
  std::vector<FrameProblem> frames;
  int badLines = 0;
  int refused = 0;  // values of session.json no camera or marker can have (SessionInfo::refused)
  // Frames whose PNG holds values above 2^bit_depth - 1, and the largest such value.
  std::vector<int64_t> beyondDepth;
  int64_t beyondDepthMax = 0;
  bool valid() const { return frames.empty() && badLines == 0 && refused == 0; }
};

// "0..11", "0..3, 7, 9..10": frame indices (increasing) as runs.
std::string indexRuns(const std::vector<int64_t>& indices) {
  std::string out;
  for (size_t i = 0; i < indices.size();) {
    size_t j = i;
    while (j + 1 < indices.size() && indices[j + 1] == indices[j] + 1) ++j;
    out += (out.empty() ? "" : ", ") + std::to_string(indices[i]) + (j > i ? ".." + std::to_string(indices[j]) : "");
    i = j + 1;
  }
  return out;
}

// "frames 0..11 hold values up to 162, beyond bit_depth 4 (max 15)"; empty when none does.
std::string describeBeyondDepth(const Findings& found, int bitDepth) {
  if (found.beyondDepth.empty()) return "";
  const bool one = found.beyondDepth.size() == 1;
  return std::string(one ? "frame " : "frames ") + indexRuns(found.beyondDepth) + (one ? " holds" : " hold") +
         " values up to " + std::to_string(found.beyondDepthMax) + ", beyond bit_depth " + std::to_string(bitDepth) +
         " (max " + std::to_string((int64_t{1} << bitDepth) - 1) + ")";
}

// The warnings `info` gives: the reader's, then what the summary finds (timestamps out of order).
std::vector<std::string> infoWarnings(const session::SessionReader& reader, const SessionSummary& s) {
  std::vector<std::string> out = reader.warnings();
  if (!s.timestampProblem.empty())
    out.push_back((reader.dir() / "frames.jsonl").string() + ": " + s.timestampProblem);
  return out;
}

ordered_json summaryJson(const session::SessionReader& reader, const SessionSummary& s, const Findings& found) {
  const SessionInfo& info = reader.info();
  const auto& cam = info.camera;
  ordered_json j;
  j["session"] = reader.dir().string();
  j["valid"] = found.valid();
  j["complete"] = !reader.incomplete().has_value();
  j["incomplete_reason"] = reader.incomplete() ? ordered_json(*reader.incomplete()) : ordered_json();
  j["format"] = info.format;
  j["source"] = info.source;
  ordered_json camera;
  camera["width"] = cam.width;
  camera["height"] = cam.height;
  camera["pixel_format"] = cam.pixelFormat;
  camera["bit_depth"] = cam.bitDepth;
  {
    const auto f = pixelFormatFromName(cam.pixelFormat);
    const bool colour = f && pixelFormatIsColour(*f);
    camera["colour"] = colour;
    camera["bayer_pattern"] = colour && *f != PixelFormat::kRGB8
                                  ? ordered_json(std::string(bayerPatternName(pixelFormatBayerPattern(*f))))
                                  : ordered_json();
    const auto wb = whiteBalanceOf(cam);
    camera["white_balance"] = wb ? ordered_json(*wb) : ordered_json();
  }
  if (cam.intrinsics) {
    camera["intrinsics"] = {{"fx", cam.intrinsics->fx},
                            {"fy", cam.intrinsics->fy},
                            {"cx", cam.intrinsics->cx},
                            {"cy", cam.intrinsics->cy},
                            {"distortion", cam.intrinsics->distortion}};
  } else {
    camera["intrinsics"] = nullptr;
  }
  j["camera"] = camera;
  if (info.marker) {
    ordered_json marker = ordered_json::object();
    marker["size_m"] = info.marker->sizeM ? ordered_json(*info.marker->sizeM) : ordered_json();
    marker["id"] = info.marker->id ? ordered_json(*info.marker->id) : ordered_json();
    j["marker"] = marker;
  } else {
    j["marker"] = nullptr;
  }
  ordered_json frames;
  frames["total"] = s.frameCount;
  ordered_json byStatus = ordered_json::object();
  for (const auto& [status, count] : s.framesByStatus) byStatus[status] = count;
  frames["by_status"] = byStatus;
  frames["first_index"] = s.firstIndex ? ordered_json(*s.firstIndex) : ordered_json();
  frames["last_index"] = s.lastIndex ? ordered_json(*s.lastIndex) : ordered_json();
  frames["index_gaps"] = s.indexGaps;
  j["frames"] = frames;
  if (s.exposureUs) {
    j["exposure_us"] = {{"min", s.exposureUs->min},
                        {"median", s.exposureUs->median},
                        {"max", s.exposureUs->max},
                        {"frames", s.exposureUs->count}};
  } else {
    j["exposure_us"] = nullptr;
  }
  if (s.firstTimestampNs) {
    ordered_json time;
    time["first_ns"] = *s.firstTimestampNs;
    time["last_ns"] = *s.lastTimestampNs;
    time["span_s"] = s.timestampProblem.empty() ? ordered_json(s.spanS) : ordered_json();
    time["mean_fps"] = s.meanFps ? ordered_json(*s.meanFps) : ordered_json();
    time["frames"] = s.timestampCount;
    time["problem"] = s.timestampProblem.empty() ? ordered_json() : ordered_json(s.timestampProblem);
    j["time"] = time;
  } else {
    j["time"] = nullptr;
  }
  j["truth"] = {{"present", reader.hasTruth()}, {"lines", s.truthLines}};
  j["warnings"] = infoWarnings(reader, s);
  j["refused"] = info.refused;
  if (!found.beyondDepth.empty())
    j["beyond_bit_depth"] = {{"frames", found.beyondDepth},
                             {"max_value", found.beyondDepthMax},
                             {"bit_depth", cam.bitDepth},
                             {"summary", describeBeyondDepth(found, cam.bitDepth)}};
  else
    j["beyond_bit_depth"] = nullptr;
  ordered_json problems = ordered_json::array();
  for (const FrameProblem& p : found.frames) problems.push_back({{"index", p.index}, {"message", p.message}});
  j["frame_problems"] = problems;
  return j;
}

void printText(std::ostream& out, const session::SessionReader& reader, const SessionSummary& s, const Findings& found) {
  const SessionInfo& info = reader.info();
  const auto& cam = info.camera;
  // Every text from the files (source, pixel format, paths, warnings) is escaped for the terminal.
  auto row = [&out](const char* label, const std::string& text) {
    char head[16];
    std::snprintf(head, sizeof(head), "  %-11s", label);
    out << head << forTerminal(text) << "\n";
  };
  const std::string dir = forTerminal(reader.dir().string());
  if (found.valid() && !reader.incomplete())
    out << dir << ": valid " << info.format << " session\n";
  else
    out << dir << ": " << (reader.incomplete() ? "INCOMPLETE " : "") << info.format << " session"
        << (found.valid() ? "" : " with problems: " + std::to_string(found.frames.size()) + " frame(s) unreadable" +
                                     (found.beyondDepth.empty() ? std::string()
                                                                : " (" + std::to_string(found.beyondDepth.size()) +
                                                                      " beyond bit_depth)") +
                                     ", " +
                                     std::to_string(found.badLines) + " bad line(s) in frames.jsonl" +
                                     (found.refused ? ", " + std::to_string(found.refused) +
                                                          " value(s) of session.json refused"
                                                    : std::string()))
        << "\n";
  if (reader.incomplete()) row("incomplete", *reader.incomplete());
  row("source", info.source.empty() ? "(not given)" : info.source);
  row("camera", std::to_string(cam.width) + " x " + std::to_string(cam.height) + ", " + cam.pixelFormat + ", " +
                    std::to_string(cam.bitDepth) + "-bit");
  if (const std::string colour = describeColour(cam); !colour.empty()) {
    row("colour", colour.substr(8) + "; estimation verbs refuse colour sessions in this build");
    const auto wb = whiteBalanceOf(cam);
    row("white bal.", wb ? "R " + num((*wb)[0]) + ", B " + num((*wb)[1]) + " (relative to G, as the camera reported)"
                         : "not reported by the camera");
  }
  row("intrinsics", describeIntrinsics(cam));
  row("marker", describeMarker(info));

  std::string frames = session::describeFramesByStatus(s);
  if (s.firstIndex) {
    frames += " (index " + std::to_string(*s.firstIndex) + " to " + std::to_string(*s.lastIndex);
    if (s.indexGaps > 0) frames += ", " + std::to_string(s.indexGaps) + " indices without a line";
    frames += ")";
  }
  row("frames", frames);

  if (s.exposureUs) {
    const auto& e = *s.exposureUs;
    std::string text = e.min == e.max ? num(e.min, 1) + " us"
                                      : "min " + num(e.min, 1) + " us, median " + num(e.median, 1) + " us, max " +
                                            num(e.max, 1) + " us";
    if (e.count < s.frameCount) text += " (" + std::to_string(e.count) + " frames give it)";
    row("exposure", text);
  } else {
    row("exposure", s.frameCount ? "not recorded" : "-");
  }

  if (s.firstTimestampNs) {
    const std::string range =
        "timestamps " + std::to_string(*s.firstTimestampNs) + " to " + std::to_string(*s.lastTimestampNs) + " ns";
    std::string text = s.timestampProblem.empty() ? num(s.spanS, 3) + " s, " + range
                                                  : "none measured (" + s.timestampProblem + "), " + range;
    if (s.meanFps) text += ", mean " + num(*s.meanFps, 2) + " fps";
    row("time span", text);
  } else {
    row("time span", s.frameCount ? "no timestamps" : "-");
  }

  // The camera's clock against the host's, as the capture fitted it (stream_stats.clock_mapping).
  if (info.extra.contains("stream_stats") && info.extra["stream_stats"].is_object() &&
      info.extra["stream_stats"].contains("clock_mapping") && info.extra["stream_stats"]["clock_mapping"].is_object()) {
    const auto& c = info.extra["stream_stats"]["clock_mapping"];
    auto get = [&](const char* k) { return c.contains(k) && c[k].is_number() ? c[k].get<double>() : std::nan(""); };
    row("clock", "camera drift " + num(get("drift_ppm"), 2) + " ppm against the host's, arrival residual " +
                            num(get("residual_rms_us"), 1) + " us rms (max " + num(get("residual_max_us"), 1) +
                            " us) over " + num(get("frames"), 0) + " frames");
  }

  if (reader.hasTruth())
    row("truth", std::to_string(s.truthLines) + (s.truthLines == 1 ? " line" : " lines") + " (simulated session)");
  else
    row("truth", "none");

  const std::vector<std::string> warnings = infoWarnings(reader, s);
  if (warnings.empty()) {
    row("warnings", "none");
  } else {
    row("warnings", std::to_string(warnings.size()));
    for (const auto& w : warnings) out << "    - " << forTerminal(w) << "\n";
  }
  if (!found.frames.empty()) {
    row("unreadable", std::to_string(found.frames.size()) + " frame(s)");
    for (const FrameProblem& p : found.frames) out << "    - frame " << p.index << ": " << forTerminal(p.message) << "\n";
  }
  if (!found.beyondDepth.empty()) row("bit depth", describeBeyondDepth(found, cam.bitDepth));
}

class InfoVerb : public Verb {
 public:
  std::string name() const override { return "info"; }
  std::string summary() const override { return "Validate a session folder and print its summary"; }
  int order() const override { return 40; }
  void configure(CLI::App& cmd) override {
    cmd.description(
        "Reads SESSION (a folder with session.json, frames.jsonl and frames/, see\n"
        "docs/session-format.md), checks every line and every frame's image (size,\n"
        "bit depth, channels; colour sessions too), and prints the camera, the marker, the frames by status, the\n"
        "exposures and the time span. A problem is reported with the file and line at fault.\n"
        "Every frame is decoded completely (a cut or corrupt PNG is found, not only a bad header).\n"
        "Exit code 0: valid and complete; 2: not a valid session, a frame unreadable or a line of\n"
        "frames.jsonl bad (each listed), or a session whose writer did not finish (marked\n"
        "incomplete in session.json); 1: the folder could not be read.\n"
        "A rig folder (rig.json, written by `capture` with a multi-camera rig) is checked camera by camera,\n"
        "then trigger by trigger: answered by an ok frame in every camera, or why not, and the spread of\n"
        "the cameras' start of exposure.\n"
        "Example: blurmatch info S --json");
    cmd.add_option("SESSION", dir_, "The session folder (or a rig folder)")->required();
    cmd.add_flag("--json", json_, "Print the summary as JSON");
    cmd.add_option("--contact-sheet", sheet_,
                   "Also write FILE.png: up to 12 ok frames, demosaiced for display only");
  }
  int run() override {
    if (Status s = claimOutputFile(sheet_, "--contact-sheet"); !s) return reportError(name(), s);
    if (session::isRigIndex(dir_)) {
      if (!sheet_.empty()) return reportError(name(), invalidArgument("--contact-sheet takes a session, not a rig folder"));
      return runRig(session::rigFolder(dir_));
    }
    ordered_json summary;
    const int rc = checkSession(dir_, summary, std::cout);
    if (json_ && !summary.is_null())
      std::cout << summary.dump(2, ' ', /*ensure_ascii=*/true, ordered_json::error_handler_t::replace) << "\n";
    return rc;
  }

 private:
  // One session: its summary as JSON into `summary`, or printed on `out` (text).
  int checkSession(const std::filesystem::path& dir, ordered_json& summary, std::ostream& out) {
    session::ReadOptions options;
    options.colour = true;  // info reads colour sessions (the estimating verbs refuse them)
    auto reader = session::SessionReader::open(dir, options);
    if (!reader) return reportError(name(), reader.status());
    // Every frame decoded completely: a cut or corrupt PNG, a size or bit depth
    // other than session.json's, values above bit_depth, a path out of the session.
    Findings found;
    const bool tty = stderrIsTty();
    const auto& frames = reader->frames();
    for (size_t i = 0; i < frames.size(); ++i) {
      if (tty && i % 64 == 0) std::cerr << "\rchecking frame " << i + 1 << " of " << frames.size() << std::flush;
      if (!frames[i].file) continue;
      std::optional<int64_t> beyond;
      auto image = reader->loadImage(frames[i], &beyond);
      if (!image) found.frames.push_back({frames[i].index, image.status().message()});
      if (beyond) {
        found.beyondDepth.push_back(frames[i].index);
        found.beyondDepthMax = std::max(found.beyondDepthMax, *beyond);
      }
    }
    found.refused = static_cast<int>(reader->info().refused.size());
    if (tty && !frames.empty()) std::cerr << "\r\033[K" << std::flush;
    found.badLines = static_cast<int>(reader->badLineCount());
    SessionSummary s = session::summarize(*reader);
    if (json_) summary = summaryJson(*reader, s, found);
    else printText(out, *reader, s, found);
    if (!sheet_.empty()) {
      auto written = writeContactSheet(*reader, found, sheet_);
      if (!written) return reportError(name(), written.status());
      if (!json_) out << "  contact    " << *written << " frame(s) in " << forTerminal(sheet_) << "\n";
    }
    return found.valid() && !reader->incomplete() ? kExitOk : kExitUsage;
  }

  // Up to kSheetFrames ok frames spread over the session, each at most
  // kThumbWidth wide, four to a row, with its index; returns how many.
  Expected<int> writeContactSheet(const session::SessionReader& reader, const Findings& found, const std::string& path) {
    constexpr int kSheetFrames = 12, kColumns = 4, kThumbWidth = 320;
    std::vector<const session::FrameRecord*> ok;
    for (const auto& f : reader.frames()) {
      const bool bad = std::any_of(found.frames.begin(), found.frames.end(),
                                   [&](const FrameProblem& p) { return p.index == f.index; });
      if (f.file && f.status == "ok" && !bad) ok.push_back(&f);
    }
    if (ok.empty()) return invalidArgument(reader.dir().string() + ": no ok frame to put on a contact sheet");
    const auto& cam = reader.info().camera;
    const int n = std::min<int>(kSheetFrames, static_cast<int>(ok.size()));
    const double shrink = std::min(1.0, double(kThumbWidth) / cam.width);
    const int tw = std::max(1, static_cast<int>(std::lround(cam.width * shrink)));
    const int th = std::max(1, static_cast<int>(std::lround(cam.height * shrink)));
    const int columns = std::min(n, kColumns), rows = (n + kColumns - 1) / kColumns;
    cv::Mat sheet(rows * th, columns * tw, CV_8UC3, cv::Scalar(0, 0, 0));
    const double fullScale = double((int64_t{1} << cam.bitDepth) - 1);
    for (int i = 0; i < n; ++i) {
      const auto& frame = *ok[static_cast<size_t>(n == 1 ? 0 : int64_t(i) * (int64_t(ok.size()) - 1) / (n - 1))];
      BM_ASSIGN_OR_RETURN(cv::Mat image, reader.loadImage(frame));
      BM_ASSIGN_OR_RETURN(cv::Mat bgr, render::displayBgr(image, cam.pixelFormat, fullScale));
      cv::Mat thumb;
      cv::resize(bgr, thumb, cv::Size(tw, th), 0, 0, cv::INTER_AREA);
      cv::putText(thumb, std::to_string(frame.index), cv::Point(4, std::min(th - 4, 18)), cv::FONT_HERSHEY_SIMPLEX,
                  0.5, cv::Scalar(0, 220, 255), 1, cv::LINE_AA);
      thumb.copyTo(sheet(cv::Rect((i % kColumns) * tw, (i / kColumns) * th, tw, th)));
    }
    BM_RETURN_IF_ERROR(writePngBgr(path, sheet));
    return n;
  }

  // A multi-camera rig (rig.json): every camera's session, then every trigger
  // against every camera and the spread of their start of exposure.
  int runRig(const std::filesystem::path& rigDir) {
    auto index = session::readRigIndex(rigDir);
    if (!index) return reportError(name(), index.status());
    int rc = kExitOk;
    ordered_json cameras = ordered_json::array();
    for (const auto& c : index->cameras) {
      if (!json_)
        std::cout << "camera " << forTerminal(c.name) << " (" << forTerminal(c.deviceId)
                  << "): " << forTerminal((rigDir / c.session).string()) << "\n";
      ordered_json summary;
      if (checkSession(rigDir / c.session, summary, std::cout) != kExitOk) rc = kExitUsage;
      cameras.push_back({{"name", c.name}, {"device_id", c.deviceId}, {"session", c.session}, {"summary", summary}});
      if (!json_) std::cout << "\n";
    }
    if (index->incomplete) rc = kExitUsage;
    auto check = session::checkRigIndex(rigDir, *index);
    if (!check) return reportError(name(), check.status());
    if (json_) {
      ordered_json j;
      j["rig"] = rigDir.string();
      j["incomplete"] = index->incomplete ? ordered_json(*index->incomplete) : ordered_json();
      j["triggers"] = check->triggers;
      j["matched_in_every_camera"] = check->matchedInAll;
      j["ok_per_camera"] = check->okPerCamera;
      j["missing_per_camera"] = check->missingPerCamera;
      j["problems"] = check->problems;
      j["exposure_start_spread"] = {{"triggers", check->spreadFrames},
                                    {"median_us", check->spreadMedianUs},
                                    {"max_us", check->spreadMaxUs}};
      j["cameras"] = cameras;
      std::cout << j.dump(2, ' ', /*ensure_ascii=*/true, ordered_json::error_handler_t::replace) << "\n";
      return rc;
    }
    std::cout << "rig " << forTerminal(rigDir.string()) << ": " << index->cameras.size() << " cameras on one trigger"
              << (index->incomplete ? " (INCOMPLETE: " + forTerminal(*index->incomplete) + ")" : std::string()) << "\n"
              << "  triggers   " << check->triggers << ", answered by an ok frame in every camera: "
              << check->matchedInAll << "\n";
    for (size_t c = 0; c < index->cameras.size(); ++c)
      std::cout << "  " << forTerminal(index->cameras[c].name) << ": " << check->okPerCamera[c] << " ok, "
                << check->missingPerCamera[c] << " without an ok frame\n";
    for (const auto& p : check->problems) std::cout << "    - " << forTerminal(p) << "\n";
    if (check->spreadFrames > 0)
      std::cout << "  start of exposure across cameras (their own clocks): median spread " << check->spreadMedianUs
                << " us, max " << check->spreadMaxUs << " us over " << check->spreadFrames << " triggers\n";
    return rc;
  }

 private:
  std::string dir_;
  bool json_ = false;
  std::string sheet_;
};

BLURMATCH_REGISTER_VERB(InfoVerb)

}  // namespace
}  // namespace blurmatch::app

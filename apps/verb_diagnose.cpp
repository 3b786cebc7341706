// blurmatch diagnose SESSION: the image-formation model against the session's
// pixels: where it fails, which physical effect is missing, the error ladder;
// JSON (the contract in docs/diagnose.md) and a self-contained HTML report.
#include <cstdio>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "apps/camera_model_use.h"
#include "apps/rig_capture.h"
#include "apps/verb.h"
#include "config/validators.h"
#include "session/rig_index.h"
#include "config/effect_vocabulary.h"
#include "config/files.h"
#include "estimation/diagnose/diagnose.h"
#include "report/diagnosis_report.h"
#include "estimation/model/effect.h"
#include "session/session.h"

namespace blurmatch::app {
namespace {

// "+a,+b" or "a,b" -> {"a", "b"}; InvalidArgument naming a bad item.
Expected<std::vector<std::string>> parseEffectList(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream s(text);
  std::string item;
  while (std::getline(s, item, ',')) {
    if (!item.empty() && item[0] == '+') item = item.substr(1);
    if (item.empty()) return invalidArgument("--effects: empty effect name in \"" + text + "\"");
    auto e = estimation::model::EffectRegistry::instance().make(item);
    if (!e) return invalidArgument("--effects: " + e.status().message());
    out.push_back(item);
  }
  return out;
}

class DiagnoseVerb : public Verb {
 public:
  std::string name() const override { return "diagnose"; }
  std::string summary() const override {
    return "Fit the image-formation model over a session, show where it fails and name the missing effect";
  }
  int order() const override { return 45; }
  void configure(CLI::App& cmd) override {
    addPluginOption(cmd, plugins_);
    cmd.add_option("SESSION", sessionDir_,
                   "The session folder (needs intrinsics and the marker's size), or a rig folder: each camera's")
        ->required();
    cmd.add_option("--effects", effects_, "Effects to add to the base model: +name[,+name] (see docs/diagnose.md)");
    cmd.add_option("--motion", motion_, "frame: motion free per frame (default); exposure: l from the image velocity "
                                        "and the reported exposure")
        ->check(CLI::IsMember({"frame", "exposure"}));
    cmd.add_option("--json", jsonOut_, "Write the diagnosis as JSON to this file ('-' for stdout)");
    cmd.add_option("--report", reportDir_, "Write the HTML report to DIR/index.html");
    cmd.add_option("--save-model", modelOut_,
                   "Write what the fit learned about the camera to FILE (YAML, docs/camera-model.md): "
                   "`estimate --model FILE` then corrects for it");
    cmd.add_option("--jobs", jobs_,
                   "Threads the estimates, the fits and the residual analysis run on (default 2); the diagnosis is "
                   "the same whatever the threads")
        ->check(CLI::Range(1, 256));
    cmd.add_flag("--no-candidates", noCandidates_, "Fit the model only; try no candidate effect");
    cmd.add_option("--candidate-frames", candidateFrames_,
                   "Refit and compare the candidates on N frames spread over the session (0: all)")
        ->default_val(12)
        ->check(CLI::NonNegativeNumber);
    cmd.add_option("--max-frames", maxFrames_,
                   "Fit at most N of the session's ok frames, spread evenly over it (0: all). The fit's memory "
                   "and time grow with its frames (about 0.4 MB and 0.1 s of CPU a frame)")
        ->default_val(1000)
        ->check(CLI::NonNegativeNumber);
    cmd.description(
        "Fits the model (defocus, motion, pixel_aperture, photometry, plus --effects) to the pixels\n"
        "around the marker in every usable frame, with the noise measured on the marker's plateaus\n"
        "and held fixed, then refits with each effect not in the model and names the missing one\n"
        "(delta BIC <= -10, chi2/dof lowered by more than the model's own 0.01 floor, and at\n"
        "least half of the excess chi2 beyond that floor removed), or none, or says the residuals\n"
        "stay unexplained. The candidates are refit on --candidate-frames frames spread over the\n"
        "session, each screened with 4 iterations, the best two on to 10, the best one then to\n"
        "convergence.\n"
        "Exit 0 whatever the verdict; 1 if nothing could be fitted; 2 bad input.\n"
        "Example: blurmatch diagnose S --report S-diagnosis --json S-diagnosis.json\n"
        "         blurmatch diagnose S --effects +response_curve --save-model camera.yaml\n"
        "         blurmatch estimate S --model camera.yaml\n\n"
        "The effects (docs/effects.md), the base model's first; --effects adds one beyond it:\n" +
        vocab::describeAll());
  }

  int run() override {
    if (Status s = loadPlugins(plugins_); !s.isOk()) return reportError(name(), s);
    if (session::isRigIndex(sessionDir_)) return runRig();
    return runOne();
  }

 private:
  // A rig folder (rig.json): each camera diagnosed on its own (its own lens,
  // response, noise), its outputs named after it: --json d.json gives
  // d.<camera>.json, --report DIR gives DIR/<camera>/, --save-model m.yaml
  // gives m.<camera>.yaml.
  int runRig() {
    if (jsonOut_ == "-")
      return reportError(name(), invalidArgument("a rig folder gives one diagnosis per camera: name a file for --json "
                                                 "(each camera's goes to FILE.<camera>.json)"));
    const std::string json = jsonOut_, report = reportDir_, model = modelOut_;
    return forEachRigCamera(name(), sessionDir_, [&](const session::RigCamera& c, const std::string& dir) {
      sessionDir_ = dir;
      jsonOut_ = session::rigOutputPath(json, c.name);
      reportDir_ = report.empty() ? report : (std::filesystem::path(report) / c.name).string();
      modelOut_ = session::rigOutputPath(model, c.name);
      return runOne();
    });
  }

  // --motion exposure ties the motion to the exposure and to the time between
  // frames: the ok frames must give an exposure and timestamps that move forward.
  Status checkExposuresAndTimestamps(const std::vector<session::FrameRecord>& frames) const {
    const std::string where = sessionDir_ + "/frames.jsonl: --motion exposure: ";
    int64_t ok = 0, withExposure = 0, positive = 0;
    std::vector<std::pair<int64_t, int64_t>> series;
    for (const auto& rec : frames) {
      if (rec.status != "ok") continue;
      ++ok;
      if (rec.exposureUs) ++withExposure, positive += *rec.exposureUs > 0 ? 1 : 0;
      if (rec.timestampNs) series.emplace_back(rec.index, *rec.timestampNs);
    }
    if (ok == 0) return Status::ok();  // the diagnosis says there is no frame
    if (withExposure == 0) return invalidArgument(where + "no frame gives exposure_us");
    if (positive == 0)
      return invalidArgument(where + "exposure_us is 0 in every frame that gives it (" + std::to_string(withExposure) +
                             " of " + std::to_string(ok) + "): the exposure is unknown");
    if (series.empty()) return invalidArgument(where + "no frame gives timestamp_ns");
    const validators::TimestampFindings t = validators::timestampSeries(series);
    if (!t.monotonic() || t.spanAbsurd)
      return invalidArgument(where + t.describe() + (t.allEqual ? "" : "; the time between frames is needed"));
    return Status::ok();
  }

  int runOne() {
    auto added = parseEffectList(effects_);
    if (!added) return reportError(name(), added.status());
    auto reader = session::SessionReader::open(sessionDir_);
    if (!reader) return reportError(name(), reader.status());
    for (const auto& [path, option] : {std::pair{jsonOut_, "--json"}, std::pair{modelOut_, "--save-model"}})
      if (Status s = claimOutputFile(path, option); !s) return reportError(name(), s);
    if (!reportDir_.empty())
      if (Status s = claimOutputFolder(reportDir_, "--report"); !s) return reportError(name(), s);
    printWarnings(name(), reader->warnings());
    const session::SessionInfo& info = reader->info();
    if (!info.camera.intrinsics)
      return reportError(name(), invalidArgument(sessionDir_ + "/session.json: camera.intrinsics: needed for the pose"));
    if (!info.marker || !info.marker->sizeM)
      return reportError(name(), invalidArgument(sessionDir_ + "/session.json: marker.size_m: needed for the pose"));
    estimation::diagnose::InputSession in;
    const auto& k = *info.camera.intrinsics;
    in.camera = estimation::CameraModel{k.fx, k.fy, k.cx, k.cy, k.distortion};
    in.width = info.camera.width, in.height = info.camera.height, in.bitDepth = info.camera.bitDepth;
    in.markerSizeM = *info.marker->sizeM;
    in.markerId = info.marker->id;
    // Each image is loaded when its frame is estimated, and let go after (the
    // memory follows the fit, not the session's length).
    // At most --max-frames of the ok frames, spread evenly over the session:
    // a long session's fit stays within bounded memory and time, and its
    // session-scope parameters are as well determined from a thousand frames.
    std::vector<const session::FrameRecord*> okRecords, records;
    for (const auto& rec : reader->frames())
      if (rec.status == "ok") okRecords.push_back(&rec);
    const size_t okCount = okRecords.size();
    const size_t keep = maxFrames_ > 0 ? std::min(okCount, static_cast<size_t>(maxFrames_)) : okCount;
    for (size_t k = 0; k < keep; ++k) {
      const session::FrameRecord& rec = *okRecords[keep == okCount ? k : k * okCount / keep];
      records.push_back(&rec);
      in.frames.push_back({rec.index, cv::Mat(), rec.exposureUs.value_or(0.0), rec.timestampNs.value_or(0)});
    }
    if (motion_ == "exposure")
      if (Status s = checkExposuresAndTimestamps(reader->frames()); !s.isOk()) return reportError(name(), s);
    in.loadImage = [&](size_t i) -> Expected<cv::Mat> {
      auto image = reader->loadImage(*records[i]);
      if (!image)
        std::cerr << "blurmatch diagnose: warning: frame " + std::to_string(records[i]->index) + ": " +
                         forTerminal(image.status().message()) + "\n";
      return image;
    };
    estimation::diagnose::DiagnoseOptions opt;
    opt.addedEffects = *added;
    opt.motionFromExposure = motion_ == "exposure";
    opt.candidates = !noCandidates_;
    opt.candidateFrames = candidateFrames_;
    opt.fit.threads = jobs_;
    // Progress on stderr for a person watching (a line rewritten in place).
    const bool tty = stderrIsTty();
    if (tty)
      opt.progress = [](const std::string& step, int done, int total) {
        std::fprintf(stderr, "\r\033[K%s %d/%d", step.c_str(), done + 1, total);
      };
    auto result = estimation::diagnose::diagnoseSession(in, opt);
    if (tty) std::fprintf(stderr, "\r\033[K");
    if (!result) {
      const bool usage = result.status().code() == StatusCode::kInvalidArgument &&
                         result.status().message().rfind("no frame could be used", 0) != 0;
      if (usage) return reportError(name(), result.status());
      std::cerr << "blurmatch diagnose: error: " << forTerminal(sessionDir_) << ": " << forTerminal(result.status().message()) << "\n";
      return kExitFailed;
    }
    auto j = estimation::diagnose::toJson(*result);
    // How the fitted frames were chosen (--max-frames): of how many ok frames.
    j["session_ok_frames"] = okCount;
    j["max_frames"] = maxFrames_;
    if (!jsonOut_.empty()) {
      const std::string text = j.dump(1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
      if (Status s = writeOutput(jsonOut_, text); !s.isOk()) return reportError(name(), s);
    }
    if (!reportDir_.empty()) {
      if (Status s = estimation::diagnose::writeHtmlReport(*result, reportDir_, sessionDir_); !s.isOk())
        return reportError(name(), s);
    }
    if (!modelOut_.empty()) {
      const session::CameraModelFile model = cameraModelFromDiagnosis(*result, info, sessionDir_);
      if (Status s = session::writeCameraModel(modelOut_, model); !s.isOk()) return reportError(name(), s);
    }
    std::ostream& out = jsonOut_ == "-" ? std::cerr : std::cout;
    out << "model:";
    for (const auto& m : result->model) out << " " << m;
    // The fitted values of the effects the model was given (beyond the base model).
    for (const auto& [effect, rows] : result->params) {
      const auto* spec = vocab::Vocabulary::instance().find(effect);
      if (!spec || spec->base) continue;
      out << "\n  " << effect << ":";
      for (const auto& [param, value, sigma] : rows) out << " " << param << " " << value << " +- " << sigma;
    }
    if (keep < okCount)
      out << "\nfitted " << keep << " of the session's " << okCount
          << " ok frames, spread evenly over it (--max-frames " << maxFrames_ << "; 0 fits all)";
    out << "\nchi2/dof " << result->fit.chi2Dof << ", rms " << result->fit.rmsDn << " DN over " << result->fit.residualCount
        << " pixels (noise sigma " << result->noiseSigmaMidDn << " DN at mid-grey)\n";
    const size_t fitted = result->fit.residualsDn.size();
    if (!result->candidates.empty() && static_cast<size_t>(result->candidateFrames) < fitted)
      out << "candidates compared on " << result->candidateFrames << " of " << fitted
          << " frames spread over the session (the model's chi2/dof there " << result->candidateBaseChi2Dof << ")\n";
    for (const auto& c : result->candidates)
      out << "  candidate " << c.effect << ": delta BIC " << c.deltaBic << ", chi2/dof after " << c.chi2DofAfter
          << ", "
          << estimation::diagnose::describeExcessRemoved(c, result->candidateBaseChi2Dof, result->candidateBaseDof,
                                                         estimation::diagnose::noiseSamplesOf(*result))
          << (c.converged ? ""
              : c.screened ? " (screened: " + std::to_string(c.iterations) + " iterations)"
                           : " (stopped at " + std::to_string(c.iterations) + " iterations)")
          << "\n";
    out << "verdict: missing effect "
        << (result->verdict.missingEffect ? *result->verdict.missingEffect : std::string("none"))
        << (result->verdict.unexplained ? "; residuals unexplained" : "") << " (chi2/dof " << result->verdict.chi2Dof
        << (result->verdict.unexplained ? " above" : " within") << " the noise's bound "
        << result->verdict.boundChi2Dof << ")\n";
    if (result->ladder.size() > 1) {
      out << "ladder:";
      for (const auto& s : result->ladder) out << " " << s.label << " " << s.chi2Dof;
      out << "\n";
    }
    // What --save-model wrote, always, and whether the model it holds is complete.
    const std::string modelName = modelOut_.empty() ? std::string("camera.yaml") : modelOut_;
    if (!modelOut_.empty()) {
      out << "camera model written to " << modelOut_ << " (";
      for (size_t i = 0; i < result->model.size(); ++i) out << (i ? " " : "") << result->model[i];
      out << "; chi2/dof " << result->fit.chi2Dof << ")";
      if (result->verdict.missingEffect)
        out << "; it is incomplete: " << *result->verdict.missingEffect << " is missing";
      else if (result->verdict.unexplained)
        out << "; it is incomplete: residuals remain unexplained";
      out << "\n";
    }
    if (result->verdict.missingEffect) {
      // The next step: the model with the named effect added.
      std::string list;
      for (const auto& e : *added) list += "+" + e + ",";
      list += "+" + *result->verdict.missingEffect;
      out << "next: blurmatch diagnose " << sessionDir_ << " --effects " << list << " --save-model " << modelName << "\n";
    } else if (!modelOut_.empty()) {
      out << "next: blurmatch estimate " << sessionDir_ << " --model " << modelOut_ << "\n";
    }
    return kExitOk;
  }

  std::vector<std::string> plugins_;
  std::string sessionDir_;
  std::string effects_;
  std::string motion_ = "frame";
  std::string jsonOut_;
  std::string reportDir_;
  std::string modelOut_;
  bool noCandidates_ = false;
  int candidateFrames_ = 12;
  int jobs_ = 2;  // FitOptions::threads
  int maxFrames_ = 1000;
};

BLURMATCH_REGISTER_VERB(DiagnoseVerb)

}  // namespace
}  // namespace blurmatch::app

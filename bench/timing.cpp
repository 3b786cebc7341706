// Time per 1024x768 frame on one thread, by stage (A detection, B edge profiles
// and PSF fit, C corners and pose), next to cv::aruco::detectMarkers (DICT_4X4_50,
// default parameters, cv::setNumThreads(1)) on the same frames: best of 5 per
// frame, median over frames. Thread CPU time (CLOCK_THREAD_CPUTIME_ID), since the
// machine is shared. Frames: every 9th of the Fig. 6 grid session (80 frames;
// without that session, those 80 frames are rendered into their own, once).
//   build-bench/bin/bench_estimation_timing [--session DIR] [--every N] [--family exact|paper]
//                                           [--model FILE] [--reps N]
// With --model (a camera model file, `diagnose --save-model`): every frame of
// the session (--every 1 unless given) with and without the model in the same
// run, each best of --reps, thread CPU time, as `estimate --model` applies it
// (its effects, the sigmas carried into r, l and theta); then the medians, the
// ratio, and the median |r| and |l| errors against truth.jsonl both ways.
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <vector>

#include <opencv2/aruco.hpp>
#include <opencv2/core/utility.hpp>

#include <fstream>
#include <memory>

#include <nlohmann/json.hpp>

#include "bench/estimation_bench_support.h"
#include "estimation/model/applied_model.h"
#include "estimation/model/model_uncertainty.h"
#include "session/camera_model_file.h"
#include "config/memory.h"
#include "estimation/estimator.h"
#include "session/session.h"
#include "estimation/third_party_logging.h"

using namespace blurmatch;

namespace {
// The model file applied as `estimate --model` applies it (apps/camera_model_use.cpp,
// apps/verb_estimate.cpp): its effects through AppliedCameraModel, its sigmas
// as the model's uncertainty, its distortion (when it has one) the camera's.
int timeWithModel(const std::string& dir, const std::string& modelPath, const std::string& family, int reps) {
  auto reader = session::SessionReader::open(dir);
  if (!reader) {
    std::cerr << reader.status().toString() << "\n";
    return 1;
  }
  auto model = session::readCameraModel(modelPath);
  if (!model) {
    std::cerr << model.status().toString() << "\n";
    return 1;
  }
  const auto& info = reader->info();
  std::optional<estimation::CameraModel> cam;
  if (info.camera.intrinsics) {
    const auto& in = *info.camera.intrinsics;
    cam = estimation::CameraModel{in.fx, in.fy, in.cx, in.cy, in.distortion};
  }
  namespace em = estimation::model;
  std::vector<em::ModelEffect> effects;
  std::vector<std::vector<double>> sigmas;
  for (const auto& e : model->effects) effects.push_back({e.name, e.values}), sigmas.push_back(e.sigmas);
  em::ApplyContext context;
  context.width = info.camera.width, context.height = info.camera.height;
  context.cx = info.camera.intrinsics ? info.camera.intrinsics->cx : model->cx;
  context.cy = info.camera.intrinsics ? info.camera.intrinsics->cy : model->cy;
  context.fullScale = static_cast<double>((1 << info.camera.bitDepth) - 1);
  auto applied = em::AppliedCameraModel::create(effects, context, modelPath);
  if (!applied) {
    std::cerr << applied.status().toString() << "\n";
    return 1;
  }
  estimation::EstimatorOptions plain;
  if (!estimation::parsePsfFamily(family, plain.family)) return 2;
  plain.saturationLevel = context.fullScale;
  double sizeM = 0;
  if (info.marker) plain.expectedId = info.marker->id, sizeM = info.marker->sizeM.value_or(0.0);
  estimation::EstimatorOptions withModel = plain;
  withModel.cameraModel = *applied;
  std::optional<estimation::CameraModel> modelCam = cam;
  if (modelCam && (model->hasDistortion() || (*applied)->distorts()))
    modelCam->distortion = (*applied)->distortion(model->distortion);
  auto uncertainty = std::make_shared<em::ModelUncertainty>(em::modelUncertainty(effects, sigmas, (*applied)->context()));
  if (!uncertainty->empty()) withModel.modelUncertainty = uncertainty;
  // The truth, by frame index (hw_sim sessions).
  std::vector<nlohmann::json> truth;
  {
    std::ifstream in(dir + "/truth.jsonl");
    for (std::string line; std::getline(in, line);)
      if (!line.empty()) truth.push_back(nlohmann::json::parse(line));
  }
  std::vector<double> tPlain, tModel, errR[2], errL[2];
  int frames = 0, notOk = 0;
  for (size_t i = 0; i < reader->frames().size(); ++i) {
    auto image = reader->loadImage(reader->frames()[i]);
    if (!image) continue;
    ++frames;
    for (int m = 0; m < 2; ++m) {
      const estimation::EstimatorOptions& opt = m ? withModel : plain;
      const estimation::CameraModel* c = m ? (modelCam ? &*modelCam : nullptr) : (cam ? &*cam : nullptr);
      double best = 1e300;
      estimation::FrameEstimate e;
      for (int rep = 0; rep < reps; ++rep) {
        e = estimation::estimateFrame(*image, c, sizeM, opt);
        best = std::min(best, e.timeUs);
      }
      (m ? tModel : tPlain).push_back(best);
      if (e.status != "ok") {
        ++notOk;
        continue;
      }
      if (i < truth.size()) {
        errR[m].push_back(std::abs(e.psf.rPx - truth[i]["r_px"].get<double>()));
        errL[m].push_back(std::abs(e.psf.lPx - truth[i]["l_px"].get<double>()));
      }
    }
  }
  const double a = bench::median(tPlain) / 1000, b = bench::median(tModel) / 1000;
  std::printf("### estimate with and without the camera model (%s), %d frames of %s, best of %d, thread CPU time\n\n",
              modelPath.c_str(), frames, dir.c_str(), reps);
  std::printf("| | median ms per frame | median abs r error px | median abs l error px |\n|---|---|---|---|\n");
  std::printf("| without the model | %.3f | %.4f | %.4f |\n", a, bench::median(errR[0]), bench::median(errL[0]));
  std::printf("| with the model | %.3f | %.4f | %.4f |\n\n", b, bench::median(errR[1]), bench::median(errL[1]));
  std::printf("Ratio with / without: %.2f. Estimates not ok: %d.\n", b / a, notOk);
  return 0;
}
}  // namespace

int main(int argc, char** argv) {
  blurmatch::estimation::routeThirdPartyLogging();  // Ceres' glog lines through BLURMATCH_LOG
  keepFreedMemoryForReuse();  // as blurmatch runs (config/memory.h): the same for ArUco and for us
  std::string dir, family = "exact", modelPath;
  int every = 9, reps = 5;
  for (int i = 1; i + 1 < argc; ++i) {
    if (!std::strcmp(argv[i], "--session")) dir = argv[++i];
    else if (!std::strcmp(argv[i], "--every")) every = std::max(1, std::atoi(argv[++i]));
    else if (!std::strcmp(argv[i], "--family")) family = argv[++i];
    else if (!std::strcmp(argv[i], "--model")) modelPath = argv[++i];
    else if (!std::strcmp(argv[i], "--reps")) reps = std::max(1, std::atoi(argv[++i]));
  }
  cv::setNumThreads(1);
  if (!modelPath.empty()) {
    if (dir.empty()) {
      std::cerr << "--model needs --session (the session the model belongs to)\n";
      return 2;
    }
    return timeWithModel(dir, modelPath, family, reps);
  }
  // The Fig. 6 session when it is there (bench_fig6 renders it, 9 min); else
  // only the frames timed here, rendered once into their own session.
  size_t step = static_cast<size_t>(every);
  std::string yaml = bench::fig6SceneYaml();
  if (dir.empty()) {
    dir = "build-bench/fig6_session";
    if (!std::filesystem::exists(dir + "/session.json")) {
      dir = "build-bench/fig6_every" + std::to_string(every) + "_session";
      yaml = bench::fig6SceneYaml(every);
      step = 1;
    }
  }
  if (Status s = bench::ensureSession(yaml, dir, 2); !s.isOk()) {
    std::cerr << s.toString() << "\n";
    return 1;
  }
  auto reader = session::SessionReader::open(dir);
  if (!reader) {
    std::cerr << reader.status().toString() << "\n";
    return 1;
  }
  const auto& in = *reader->info().camera.intrinsics;
  const estimation::CameraModel cam{in.fx, in.fy, in.cx, in.cy, in.distortion};
  estimation::EstimatorOptions opt;
  if (!estimation::parsePsfFamily(family, opt.family)) return 2;
  opt.expectedId = 93;
  auto dict = cv::aruco::getPredefinedDictionary(cv::aruco::DICT_4X4_50);
  auto params = cv::aruco::DetectorParameters::create();
  std::vector<double> tA, tB, tC, tTotal, tAruco;
  int notOk = 0, frames = 0;
  for (size_t i = 0; i < reader->frames().size(); i += step) {
    auto image = reader->loadImage(reader->frames()[i]);
    if (!image) continue;
    ++frames;
    double best = 1e300, a = 0, b = 0, c = 0, bestAruco = 1e300;
    for (int rep = 0; rep < 5; ++rep) {
      const auto e = estimation::estimateFrame(*image, &cam, 0.10, opt);
      if (rep == 0 && e.status != "ok") ++notOk;
      if (e.timeUs < best) best = e.timeUs, a = e.detectUs, b = e.psfUs, c = e.cornersUs;
      std::vector<std::vector<cv::Point2f>> corners;
      std::vector<int> ids;
      const double t0 = bench::threadCpuUs();
      cv::aruco::detectMarkers(*image, dict, corners, ids, params);
      bestAruco = std::min(bestAruco, bench::threadCpuUs() - t0);
    }
    tA.push_back(a), tB.push_back(b), tC.push_back(c), tTotal.push_back(best), tAruco.push_back(bestAruco);
  }
  auto ms = [](const std::vector<double>& v) {
    char s[32];
    std::snprintf(s, sizeof s, "%.2f", bench::median(v) / 1000);
    return std::string(s);
  };
  // The mean too: the profile-likelihood intervals (r or l near 0) cost a
  // quarter of the frames several times the median frame.
  auto mean = [](const std::vector<double>& v) {
    double sum = 0;
    for (double x : v) sum += x;
    char s[32];
    std::snprintf(s, sizeof s, "%.2f", v.empty() ? 0.0 : sum / static_cast<double>(v.size()) / 1000);
    return std::string(s);
  };
  auto row = [&](const char* name, const std::vector<double>& v) {
    return std::string("| ") + name + " | " + ms(v) + " | " + mean(v) + " |\n";
  };
  std::cout << "### Time per 1024x768 frame, one thread (`" << family << "`, " << frames
            << " frames of the Fig. 6 session, best of 5 per frame, thread CPU time)\n\n"
            << "| stage | median ms | mean ms |\n|---|---|---|\n"
            << row("(A) detection", tA) << row("(B) edge profiles + PSF fit", tB) << row("(C) corners + pose", tC)
            << row("total A-C", tTotal) << row("cv::aruco::detectMarkers (DICT_4X4_50, defaults)", tAruco) << "\n"
            << "Frames not ok: " << notOk << " of " << frames << ". Ratio total / ArUco: "
            << bench::median(tTotal) / bench::median(tAruco) << " (medians), " << std::stod(mean(tTotal)) / std::stod(mean(tAruco))
            << " (means)\n";
  return 0;
}

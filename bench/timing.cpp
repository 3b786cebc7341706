// Time per 1024x768 frame on one thread, by stage (A detection, B edge profiles
// and PSF fit, C corners and pose), next to cv::aruco::detectMarkers (DICT_4X4_50,
// default parameters, cv::setNumThreads(1)) on the same frames: best of 5 per
// frame, median over frames. Thread CPU time (CLOCK_THREAD_CPUTIME_ID), since the
// machine is shared. Frames: every 9th of the Fig. 6 grid session (80 frames;
// without that session, those 80 frames are rendered into their own, once).
//   build-bench/bin/bench_estimation_timing [--session DIR] [--every N] [--family exact|paper]
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <vector>

#include <opencv2/aruco.hpp>
#include <opencv2/core/utility.hpp>

#include "bench/estimation_bench_support.h"
#include "config/memory.h"
#include "estimation/estimator.h"
#include "session/session.h"
#include "estimation/third_party_logging.h"

using namespace blurmatch;

int main(int argc, char** argv) {
  blurmatch::estimation::routeThirdPartyLogging();  // Ceres' glog lines through BLURMATCH_LOG
  keepFreedMemoryForReuse();  // as blurmatch runs (config/memory.h): the same for ArUco and for us
  std::string dir, family = "exact";
  int every = 9;
  for (int i = 1; i + 1 < argc; ++i) {
    if (!std::strcmp(argv[i], "--session")) dir = argv[++i];
    else if (!std::strcmp(argv[i], "--every")) every = std::max(1, std::atoi(argv[++i]));
    else if (!std::strcmp(argv[i], "--family")) family = argv[++i];
  }
  cv::setNumThreads(1);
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

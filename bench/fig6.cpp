// The seed's Fig. 6 on hw_sim frames: PSF error over the grid r 0.5..4.5 (step 0.5),
// l 0..4.5 (step 0.5), theta k pi/8 (k = 0..7), a 160 px marker on 1024x768, noise on,
// fixed seed; `paper` and `exact` side by side. Prints markdown tables.
//   build-bench/bin/bench_fig6 [--session DIR] [--jobs N]
// DIR (default build-bench/fig6_session) is rendered once and reused.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <map>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "bench/estimation_bench_support.h"
#include "estimation/estimator.h"
#include "session/session.h"
#include "estimation/third_party_logging.h"

using namespace blurmatch;

namespace {

constexpr double kPi = std::numbers::pi;

struct Errors {
  std::vector<double> r, l, theta, rSigned, lSigned;
  int failed = 0;
};

std::string fmt(double v, int digits = 3) {
  char b[32];
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

}  // namespace

int main(int argc, char** argv) {
  blurmatch::estimation::routeThirdPartyLogging();  // Ceres' glog lines through BLURMATCH_LOG
  std::string dir = "build-bench/fig6_session";
  int jobs = 2;
  for (int i = 1; i + 1 < argc; ++i) {
    if (!std::strcmp(argv[i], "--session")) dir = argv[++i];
    else if (!std::strcmp(argv[i], "--jobs")) jobs = std::atoi(argv[++i]);
  }
  if (Status s = bench::ensureSession(bench::fig6SceneYaml(), dir, jobs); !s.isOk()) {
    std::cerr << s.toString() << "\n";
    return 1;
  }
  auto reader = session::SessionReader::open(dir);
  if (!reader) {
    std::cerr << reader.status().toString() << "\n";
    return 1;
  }
  std::map<std::string, Errors> all;
  // By true r and by true l: signed and absolute errors per family.
  std::map<std::string, std::map<double, Errors>> byR, byL;
  std::map<std::string, std::vector<double>> times;
  // The exact family's 95 % intervals: how often they hold the truth, by true r and by true l.
  struct Coverage {
    int frames = 0, r = 0, l = 0, thetaFrames = 0, theta = 0, thetaUndetermined = 0, profiledL = 0;
  };
  std::map<double, Coverage> coverR, coverL;
  Coverage coverAll;
  for (const auto& frame : reader->frames()) {
    const auto* truth = reader->truthFor(frame.index);
    auto image = reader->loadImage(frame);
    if (!truth || !image) continue;
    for (auto family : {estimation::PsfFamily::kPaper, estimation::PsfFamily::kExact}) {
      const std::string name = estimation::psfFamilyName(family);
      estimation::EstimatorOptions opt;
      opt.family = family;
      opt.expectedId = 93;
      const auto e = estimation::estimateFrame(*image, nullptr, 0, opt);
      times[name].push_back(e.timeUs);
      if (family == estimation::PsfFamily::kExact && e.status == "ok" && e.psf.interval95.valid) {
        const auto& iv = e.psf.interval95;
        for (Coverage* c : {&coverAll, &coverR[truth->rPx], &coverL[truth->lPx]}) {
          ++c->frames;
          c->r += truth->rPx >= iv.r[0] && truth->rPx <= iv.r[1];
          c->l += truth->lPx >= iv.l[0] && truth->lPx <= iv.l[1];
          c->profiledL += iv.lProfiled;
          if (!iv.theta) {
            ++c->thetaUndetermined;
          } else if (truth->lPx > 0) {  // without motion the truth has no direction
            ++c->thetaFrames;
            // theta is defined modulo pi: the truth's nearest copy.
            const double mid = 0.5 * ((*iv.theta)[0] + (*iv.theta)[1]);
            double t = truth->thetaRad;
            while (t - mid > M_PI / 2) t -= M_PI;
            while (t - mid < -M_PI / 2) t += M_PI;
            c->theta += t >= (*iv.theta)[0] && t <= (*iv.theta)[1];
          }
        }
      }
      Errors* sets[3] = {&all[name], &byR[name][truth->rPx], &byL[name][truth->lPx]};
      for (Errors* s : sets) {
        if (e.status != "ok") {
          ++s->failed;
          continue;
        }
        s->rSigned.push_back(e.psf.rPx - truth->rPx);
        s->lSigned.push_back(e.psf.lPx - truth->lPx);
        s->r.push_back(std::abs(e.psf.rPx - truth->rPx));
        s->l.push_back(std::abs(e.psf.lPx - truth->lPx));
        if (truth->lPx >= 1.0) s->theta.push_back(bench::thetaError(e.psf.thetaRad, truth->thetaRad));
      }
    }
  }
  const size_t n = reader->frames().size();
  std::cout << "### Fig. 6 grid: " << n << " hw_sim frames (1024x768, 160 px marker, noise on, seed 6061)\n\n";
  std::cout << "| | seed (paper's Fig. 6) | `paper` median abs | `paper` p95 abs | `exact` median abs | `exact` p95 abs | "
               "goal (`exact`, median) |\n|---|---|---|---|---|---|---|\n";
  auto& P = all["paper"];
  auto& X = all["exact"];
  std::cout << "| r (px) | +0.5 bias | " << fmt(bench::median(P.r)) << " | " << fmt(bench::quantile(P.r, 0.95)) << " | "
            << fmt(bench::median(X.r)) << " | " << fmt(bench::quantile(X.r, 0.95)) << " | <= 0.05 |\n";
  std::cout << "| l (px) | -0.5 bias | " << fmt(bench::median(P.l)) << " | " << fmt(bench::quantile(P.l, 0.95)) << " | "
            << fmt(bench::median(X.l)) << " | " << fmt(bench::quantile(X.l, 0.95)) << " | <= 0.05 |\n";
  std::cout << "| theta (rad), l >= 1 | within +-0.24 | " << fmt(bench::median(P.theta)) << " | "
            << fmt(bench::quantile(P.theta, 0.95)) << " | " << fmt(bench::median(X.theta)) << " | "
            << fmt(bench::quantile(X.theta, 0.95)) << " | <= 0.03 |\n";
  std::cout << "| median signed r, l error | +0.5, -0.5 | " << fmt(bench::median(P.rSigned)) << ", "
            << fmt(bench::median(P.lSigned)) << " | | " << fmt(bench::median(X.rSigned)) << ", "
            << fmt(bench::median(X.lSigned)) << " | | |\n";
  std::cout << "| frames not ok | | " << P.failed << " of " << n << " | | " << X.failed << " of " << n << " | | |\n\n";

  auto table = [&](const char* title, std::map<std::string, std::map<double, Errors>>& by) {
    std::cout << "By true " << title
              << " (median signed error; abs p95 in brackets; theta over l >= 1):\n\n| " << title
              << " | paper r | paper l | paper theta | exact r | exact l | exact theta | exact not ok |\n"
                 "|---|---|---|---|---|---|---|---|\n";
    for (auto& [v, xe] : by["exact"]) {
      auto& pe = by["paper"][v];
      auto cell = [](const std::vector<double>& s, const std::vector<double>& a) {
        return fmt(bench::median(s), 2) + " (" + fmt(bench::quantile(a, 0.95), 2) + ")";
      };
      std::cout << "| " << fmt(v, 1) << " | " << cell(pe.rSigned, pe.r) << " | " << cell(pe.lSigned, pe.l) << " | "
                << fmt(bench::median(pe.theta), 3) << " | " << cell(xe.rSigned, xe.r) << " | "
                << cell(xe.lSigned, xe.l) << " | " << fmt(bench::median(xe.theta), 3) << " | " << xe.failed << " |\n";
    }
    std::cout << "\n";
  };
  table("r", byR);
  table("l", byL);
  auto pct = [](int k, int n) { return n > 0 ? fmt(100.0 * k / n, 1) + " %" : std::string("-"); };
  // A cell of n frames is a binomial sample even for exact 95 % intervals: a
  // count whose tail (at or below it, or at or above it) has a probability
  // under 1 % for them is marked, low (v) or high (^); the rest are what
  // exact intervals give. Also counted: how many cells exact intervals would
  // put outside 90 to 98 % by chance.
  auto tail = [](int k, int n, bool lower) {
    double sum = 0;
    for (int i = lower ? 0 : k; i <= (lower ? k : n); ++i)
      sum += std::exp(std::lgamma(n + 1.0) - std::lgamma(i + 1.0) - std::lgamma(n - i + 1.0) + i * std::log(0.95) +
                      (n - i) * std::log(0.05));
    return sum;
  };
  int cells = 0, cellsOutside = 0;
  double expectedOutside = 0;
  auto mark = [&](int k, int n) {
    if (n <= 0) return pct(k, n);
    ++cells;
    cellsOutside += k < 0.9 * n || k > 0.98 * n;
    const int below = static_cast<int>(std::ceil(0.9 * n)) - 1, above = static_cast<int>(std::floor(0.98 * n)) + 1;
    expectedOutside += tail(below, n, true) + (above <= n ? tail(above, n, false) : 0.0);
    const std::string flag = tail(k, n, true) < 0.01 ? " v" : (tail(k, n, false) < 0.01 ? " ^" : "");
    return pct(k, n) + flag;
  };
  auto coverageTable = [&](const char* title, std::map<double, Coverage>& by) {
    std::cout << "Coverage of the exact family's 95 % intervals by true " << title
              << " (the truth inside; goal 90 to 98 %; theta where determined and the truth moves; v / ^: a count that exact 95 % intervals "
                 "give with a probability under 1 %, low / high):\n\n| "
              << title << " | frames | r | l | theta | theta undetermined | l profiled |\n|---|---|---|---|---|---|---|\n";
    for (auto& [v, c] : by)
      std::cout << "| " << fmt(v, 1) << " | " << c.frames << " | " << mark(c.r, c.frames) << " | " << mark(c.l, c.frames)
                << " | " << mark(c.theta, c.thetaFrames) << " | " << pct(c.thetaUndetermined, c.frames) << " | "
                << pct(c.profiledL, c.frames) << " |\n";
    std::cout << "\n";
  };
  coverageTable("r", coverR);
  coverageTable("l", coverL);
  std::cout << "Cells outside 90 to 98 %: " << cellsOutside << " of " << cells << "; exact 95 % intervals would put "
            << fmt(expectedOutside, 1) << " there by chance (72 or 80 frames a cell)\n\n";
  std::cout << "Coverage over all " << coverAll.frames << " frames: r " << pct(coverAll.r, coverAll.frames) << ", l "
            << pct(coverAll.l, coverAll.frames) << ", theta " << pct(coverAll.theta, coverAll.thetaFrames)
            << " (undetermined in " << coverAll.thetaUndetermined << ")\n\n";
  std::cout << "Estimate time (thread CPU, median over frames): paper " << fmt(bench::median(times["paper"]) / 1000, 1)
            << " ms, exact " << fmt(bench::median(times["exact"]) / 1000, 1) << " ms\n";
  return 0;
}

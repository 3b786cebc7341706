// An estimate JSON against its session's truth.jsonl, as the model-loop tests
// judge it (header only: included by those tests alone).
#pragma once

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/support/test_support.h"

namespace blurmatch::test {

inline double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? NAN : v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

struct Accuracy {
  double medianR = NAN, medianL = NAN;  // px: median |r error|, |l error|
  double worstDistance = 0;             // the worst |distance error| / distance (withDistance)
  int frames = 0;                       // frames with status ok
};

// Every frame must be ok (a test failure names the one that is not); with
// `withDistance` the marker's distance from the pose against the truth's too.
inline Accuracy truthAccuracy(const std::filesystem::path& estimate, const std::filesystem::path& session,
                              bool withDistance) {
  const auto e = nlohmann::json::parse(readText(estimate));
  std::vector<nlohmann::json> truth;
  std::istringstream lines(readText(session / "truth.jsonl"));
  for (std::string line; std::getline(lines, line);)
    if (!line.empty()) truth.push_back(nlohmann::json::parse(line));
  Accuracy a;
  std::vector<double> er, el;
  for (const auto& f : e["frames"]) {
    EXPECT_EQ(f["status"], "ok") << f.dump();
    if (f["status"] != "ok") continue;
    const auto& t = truth.at(f["index"].get<size_t>());
    er.push_back(std::abs(f["psf"]["r_px"].get<double>() - t["r_px"].get<double>()));
    el.push_back(std::abs(f["psf"]["l_px"].get<double>() - t["l_px"].get<double>()));
    if (withDistance) {
      const auto tv = t["tvec"].get<std::vector<double>>(), ev = f["pose"]["tvec"].get<std::vector<double>>();
      const double dt = std::hypot(tv[0], tv[1], tv[2]), de = std::hypot(ev[0], ev[1], ev[2]);
      a.worstDistance = std::max(a.worstDistance, std::abs(de - dt) / dt);
    }
    ++a.frames;
  }
  a.medianR = median(er), a.medianL = median(el);
  return a;
}

}  // namespace blurmatch::test

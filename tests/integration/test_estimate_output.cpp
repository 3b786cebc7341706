// What `estimate` writes, read as a user would: each
// frame's timestamp and exposure, status and message, named covariance order,
// compute time, a rotation continuous across frames and as a quaternion; CSV and
// JSON on stdout; no third-party log line on the terminal; and a command line that
// names an unknown verb and shows an example in every verb's help.
#include <cctype>
#include <cmath>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "estimation/mtf.h"
#include "session/session.h"
#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

namespace fs = std::filesystem;
using test::runBlurmatch;

class EstimateOutput : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new test::TempDir("blurmatch-estimate-output");
    auto r = runBlurmatch({"simulate", "--out", (dir_->path() / "s").string(), "--jobs", "2"});
    ASSERT_EQ(r.exitCode, 0) << r.err;
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static fs::path session() { return dir_->path() / "s"; }
  static test::TempDir* dir_;
};
test::TempDir* EstimateOutput::dir_ = nullptr;

TEST_F(EstimateOutput, EachFrameSaysWhenWithWhatExposureAndHowLongItTook) {
  auto r = runBlurmatch({"estimate", session().string(), "--json", "-"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["format"], "blurmatch.estimate/1");
  EXPECT_EQ(j["cov_order"], nlohmann::json({"r_px", "l_px", "theta_rad"}));
  auto reader = session::SessionReader::open(session());
  ASSERT_TRUE(reader);
  ASSERT_EQ(j["frames"].size(), reader->frames().size());
  for (size_t i = 0; i < reader->frames().size(); ++i) {
    const auto& rec = reader->frames()[i];
    const auto& f = j["frames"][i];
    EXPECT_EQ(f["index"], rec.index);
    EXPECT_EQ(f["timestamp_ns"], *rec.timestampNs);
    EXPECT_EQ(f["exposure_us"], *rec.exposureUs);
    EXPECT_TRUE(f["message"].is_string());
    if (f["status"] != "ok") continue;
    EXPECT_GT(f["compute_us"].get<double>(), 0.0);
    EXPECT_FALSE(f.contains("time_us"));
  }
  // The console summary counts frames by status (on stderr when the JSON takes stdout).
  EXPECT_CONTAINS(r.err, " ok");
  EXPECT_CONTAINS(r.err, "estimated ");
}

// MTF50 per side and along and across the motion, with an uncertainty, and
// near what the true PSF's MTF50 is (estimation/mtf.h on truth.jsonl's r, l, theta).
TEST_F(EstimateOutput, EachOkFrameHasItsMtf50PerSideAndAlongAndAcrossTheMotion) {
  auto r = runBlurmatch({"estimate", session().string(), "--json", "-"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  auto reader = session::SessionReader::open(session());
  ASSERT_TRUE(reader);
  int checked = 0;
  for (const auto& f : j["frames"]) {
    if (f["status"] != "ok") continue;
    const auto& m = f["mtf50"];
    ASSERT_EQ(m["sides"].size(), 4u);
    const auto* t = reader->truthFor(f["index"].get<int64_t>());
    ASSERT_NE(t, nullptr);
    estimation::PsfEstimate truth;
    truth.rPx = t->rPx, truth.lPx = t->lPx, truth.thetaRad = t->thetaRad;
    for (const auto& side : m["sides"]) {
      const double v = side["cy_per_px"].get<double>(), sd = side["sd"].get<double>();
      EXPECT_GT(v, 0.0);
      EXPECT_LE(v, 0.6034);
      EXPECT_GE(sd, 0.0);
      const double expected =
          estimation::psfMtf50(estimation::PsfFamily::kExact, truth, 0, side["normal_rad"].get<double>()).cyclesPerPx;
      EXPECT_NEAR(v, expected, 4 * sd + 0.01 * expected) << f.dump();
    }
    EXPECT_LE(m["along_motion"]["cy_per_px"].get<double>(), m["across_motion"]["cy_per_px"].get<double>() + 1e-9);
    ++checked;
  }
  EXPECT_GT(checked, 5);
}

TEST_F(EstimateOutput, EachOkFrameHasItsIntervals) {
  auto r = runBlurmatch({"estimate", session().string(), "--json", "-"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  int checked = 0;
  for (const auto& f : j["frames"]) {
    if (f["status"] != "ok") continue;
    const auto& iv = f["psf"]["interval95"];
    ASSERT_TRUE(iv.is_object()) << f.dump();
    for (const char* k : {"r_px", "l_px"}) {
      ASSERT_EQ(iv[k].size(), 2u);
      EXPECT_LE(iv[k][0].get<double>(), f["psf"][k].get<double>() + 1e-9) << k;
      EXPECT_GE(iv[k][1].get<double>(), f["psf"][k].get<double>() - 1e-9) << k;
      EXPECT_GE(iv[k][0].get<double>(), 0.0) << k;
    }
    EXPECT_TRUE(iv["theta_rad"].is_null() == (iv["l_px"][0].get<double>() == 0.0)) << iv.dump();
    EXPECT_TRUE(iv["method"]["l_px"] == "profile" || iv["method"]["l_px"] == "covariance");
    ASSERT_TRUE(f["pose"]["interval95"].is_object());
    for (int i = 0; i < 3; ++i) {
      const auto& t = f["pose"]["interval95"]["tvec"][i];
      EXPECT_LT(t[0].get<double>(), f["pose"]["tvec"][i].get<double>());
      EXPECT_GT(t[1].get<double>(), f["pose"]["tvec"][i].get<double>());
    }
    ++checked;
  }
  EXPECT_GT(checked, 5);
}

TEST_F(EstimateOutput, TheRotationIsContinuousAndGivenAsAQuaternion) {
  auto r = runBlurmatch({"estimate", session().string(), "--json", "-"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  std::vector<std::array<double, 3>> rvecs;
  for (const auto& f : j["frames"]) {
    if (!f.contains("pose")) continue;
    std::array<double, 3> rv{f["pose"]["rvec"][0], f["pose"]["rvec"][1], f["pose"]["rvec"][2]};
    const double angle = std::hypot(rv[0], rv[1], rv[2]);
    // The quaternion is the same rotation: w = cos(angle / 2) up to sign, the axis along rvec.
    const auto& q = f["pose"]["quaternion_wxyz"];
    ASSERT_EQ(q.size(), 4u);
    EXPECT_NEAR(std::abs(q[0].get<double>()), std::abs(std::cos(0.5 * angle)), 1e-9);
    double norm2 = 0;
    for (int k = 0; k < 4; ++k) norm2 += q[k].get<double>() * q[k].get<double>();
    const double norm = std::sqrt(norm2);
    EXPECT_NEAR(norm, 1.0, 1e-9);
    EXPECT_GE(q[0].get<double>(), 0.0);
    rvecs.push_back(rv);
  }
  ASSERT_GE(rvecs.size(), 8u);
  // The default scene's markers all face the camera (rotations near pi): written
  // two ways by the solver, one way here. The first frame's angle is at most pi.
  EXPECT_LE(std::hypot(rvecs[0][0], rvecs[0][1], rvecs[0][2]), std::numbers::pi + 1e-12);
  for (size_t i = 1; i < rvecs.size(); ++i) {
    const double jump = std::hypot(rvecs[i][0] - rvecs[i - 1][0], rvecs[i][1] - rvecs[i - 1][1],
                                   rvecs[i][2] - rvecs[i - 1][2]);
    EXPECT_LT(jump, 1.5) << "frame " << i << ": the rvec flipped to its other form";
  }
}

TEST_F(EstimateOutput, CsvGoesToStdoutWithMessagesAndNoThirdPartyLogLines) {
  auto r = runBlurmatch({"estimate", session().string(), "--csv", "-", "--psf", "paper"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_FALSE(fs::exists("-")) << "a file named '-' was written";
  std::istringstream lines(r.out);
  std::string header;
  std::getline(lines, header);
  EXPECT_EQ(header, "index,timestamp_ns,exposure_us,status,message,marker_id,r_px,l_px,theta_rad,sd_r_px,sd_l_px,"
                    "sd_theta_rad,rvec0,rvec1,rvec2,tvec0,tvec1,tvec2,compute_us,mtf50_side0,mtf50_side1,mtf50_side2,"
                    "mtf50_side3");
  int rows = 0;
  for (std::string line; std::getline(lines, line);) ++rows;
  EXPECT_EQ(rows, 12);
  // Ceres' glog lines go through BLURMATCH_LOG (category Fit), not raw to the terminal.
  EXPECT_EQ(r.err.find("Logging before InitGoogleLogging"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("covariance_impl"), std::string::npos) << r.err;
  auto both = runBlurmatch({"estimate", session().string(), "--csv", "-", "--json", "-"});
  EXPECT_EQ(both.exitCode, 2);
  EXPECT_CONTAINS(both.err, "both want stdout");
}

TEST_F(EstimateOutput, FramesInParallelGiveTheSameFileInTheSameOrder) {
  auto one = runBlurmatch({"estimate", session().string(), "--json", "-", "--jobs", "1"});
  auto three = runBlurmatch({"estimate", session().string(), "--json", "-", "--jobs", "3"});
  ASSERT_EQ(one.exitCode, 0) << one.err;
  ASSERT_EQ(three.exitCode, 0) << three.err;
  auto a = nlohmann::json::parse(one.out), b = nlohmann::json::parse(three.out);
  ASSERT_EQ(a["frames"].size(), b["frames"].size());
  for (size_t i = 0; i < a["frames"].size(); ++i) {
    a["frames"][i].erase("compute_us");
    b["frames"][i].erase("compute_us");
    EXPECT_EQ(a["frames"][i], b["frames"][i]) << "frame " << i;
  }
  EXPECT_CONTAINS(three.err, "on 3 threads");
}

TEST(CommandLine, AnUnknownVerbIsNamedWithTheClosestOne) {
  auto r = runBlurmatch({"estimat", "S"});
  EXPECT_EQ(r.exitCode, 2);
  EXPECT_CONTAINS(r.err, "unknown verb 'estimat'; did you mean 'estimate'?");
  auto far = runBlurmatch({"frobnicate"});
  EXPECT_EQ(far.exitCode, 2);
  EXPECT_CONTAINS(far.err, "unknown verb 'frobnicate'");
  EXPECT_EQ(far.err.find("did you mean"), std::string::npos) << far.err;
}

TEST(CommandLine, EveryVerbsHelpHasAnExampleAndTheSessionIsCalledSession) {
  for (const char* verb : {"demo", "marker", "cameras", "config", "sim-camera", "capture", "run", "estimate", "info",
                           "simulate", "diagnose", "composite", "doctor"}) {
    auto r = runBlurmatch({verb, "--help"});
    EXPECT_EQ(r.exitCode, 0) << verb;
    EXPECT_CONTAINS(r.out, "Example");
    // Positionals are written the same way in every verb: upper case (SESSION, FILE).
    const size_t usage = r.out.find("Usage: ");
    ASSERT_NE(usage, std::string::npos) << verb;
    std::istringstream words(r.out.substr(usage, r.out.find('\n', usage) - usage));
    for (std::string w; words >> w;) {
      if (w == "Usage:" || w == "blurmatch" || w == verb || w.front() == '[') continue;
      std::string upper = w;
      for (char& c : upper) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
      EXPECT_EQ(w, upper) << verb << ": positional " << w;
    }
  }
}

}  // namespace
}  // namespace blurmatch

// Several cameras on one trigger, through Aravis on
// loopback: three simulated cameras fired by the one simulated trigger line,
// captured at once into a session each and rig.json, which ties their frames
// by trigger index and which `info` validates trigger by trigger.
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "config/files.h"
#include "session/rig_index.h"
#include "session/session.h"
#include "tests/integration/motion_scene.h"
#include "tests/integration/test_capture_support.h"

namespace blurmatch {
namespace {

struct ThreeCameras {
  std::vector<std::unique_ptr<test::Child>> cameras;
  std::string skip;
  ThreeCameras(const std::vector<std::string>& addresses, const std::vector<std::string>& serials) {
    for (const auto& a : addresses) {
      skip = test::prepareLoopbackAddress(a);
      if (!skip.empty()) return;
    }
    for (size_t i = 0; i < addresses.size(); ++i)
      cameras.push_back(std::make_unique<test::Child>(
          std::vector<std::string>{BLURMATCH_BINARY, "sim-camera", "--pattern", "1024x768", "--address", addresses[i],
                                   "--serial", serials[i], "--prerender-exposure", "3000"}));
    for (size_t i = 0; i < addresses.size(); ++i)
      if (!test::waitForCamera(addresses[i], 10)) skip = "camera " + serials[i] + " did not come up";
  }
};

std::string rigYaml(const std::vector<std::string>& serials, double rateHz, const std::string& thirdTrigger = "") {
  std::string y = "camera:\n  width: 1024\n  height: 768\n  exposure_us: 3000\n"
                  "trigger: {backend: sim, rate_hz: " + std::to_string(rateHz) + "}\ncameras:\n";
  for (size_t i = 0; i < serials.size(); ++i) {
    y += "  - device_id: Blurmatch-SimCam-" + serials[i] + "\n";
    if (i == 2 && !thirdTrigger.empty()) y += "    trigger: {source: " + thirdTrigger + "}\n";
  }
  return y;
}

TEST(RigCameras, ThreeCamerasOnOneTriggerAnswerEveryTriggerAt30Hz) {
  const std::vector<std::string> serials{"RIG81", "RIG82", "RIG83"};
  ThreeCameras cams({"127.0.0.81", "127.0.0.82", "127.0.0.83"}, serials);
  if (!cams.skip.empty()) GTEST_SKIP() << cams.skip;
  test::TempDir dir;
  test::writeText(dir / "rig.yaml", rigYaml(serials, 30));
  auto r = test::runBlurmatch(
      {"capture", "--rig", (dir / "rig.yaml").string(), "--frames", "300", "--out", (dir / "rig").string()});
  std::printf("%s", r.out.c_str());
  ASSERT_EQ(r.exitCode, 0) << r.out << r.err;
  auto index = session::readRigIndex(dir / "rig");
  ASSERT_TRUE(index) << index.status().message();
  ASSERT_EQ(index->cameras.size(), 3u);
  EXPECT_FALSE(index->incomplete);
  ASSERT_EQ(index->triggers.size(), 300u);
  for (size_t k = 0; k < index->triggers.size(); ++k) {
    const auto& t = index->triggers[k];
    EXPECT_EQ(t.index, static_cast<int64_t>(k));
    for (size_t c = 0; c < 3; ++c) EXPECT_TRUE(t.frames[c]) << "trigger " << k << ", camera " << c;
  }
  // Each camera's own session: 300 ok frames, one per trigger, in order.
  for (const auto& c : index->cameras) {
    auto s = session::SessionReader::open(dir / "rig" / c.session, {true});
    ASSERT_TRUE(s) << s.status().message();
    ASSERT_EQ(s->frames().size(), 300u) << c.name;
    for (size_t i = 0; i < 300; ++i) {
      EXPECT_EQ(s->frames()[i].status, "ok") << c.name << " line " << i;
      EXPECT_EQ(s->frames()[i].triggerIndex, static_cast<int64_t>(i)) << c.name << " line " << i;
    }
  }
  auto info = test::runBlurmatch({"info", (dir / "rig").string(), "--json"});
  ASSERT_EQ(info.exitCode, 0) << info.err;
  const auto j = nlohmann::json::parse(info.out);
  EXPECT_EQ(j["triggers"], 300);
  EXPECT_EQ(j["matched_in_every_camera"], 300);
  EXPECT_EQ(j["exposure_start_spread"]["triggers"], 300);
  // The simulated cameras latch the one wire's edge on the host's clock.
  EXPECT_LT(j["exposure_start_spread"]["max_us"].get<double>(), 1.0);
  // `estimate` on the rig folder: one result per camera (the pattern has no
  // marker: every frame says so).
  auto est = test::runBlurmatch({"estimate", (dir / "rig").string(), "--json", (dir / "est.json").string()});
  ASSERT_EQ(est.exitCode, 0) << est.err;
  for (const auto& c : index->cameras) {
    const auto e = nlohmann::json::parse(test::readText(dir / ("est." + c.name + ".json")));
    ASSERT_EQ(e["frames"].size(), 300u) << c.name;
    EXPECT_EQ(e["frames"][0]["status"], "no_marker");
  }
}

// A camera of the rig whose trigger input is not the line the trigger fires:
// the capture says which camera and why, the others keep their frames, and
// `info` names the triggers that camera did not answer.
TEST(RigCameras, ACameraThatDoesNotAnswerIsNamedWithItsCause) {
  const std::vector<std::string> serials{"RIG84", "RIG85", "RIG86"};
  ThreeCameras cams({"127.0.0.84", "127.0.0.85", "127.0.0.86"}, serials);
  if (!cams.skip.empty()) GTEST_SKIP() << cams.skip;
  test::TempDir dir;
  test::writeText(dir / "rig.yaml", rigYaml(serials, 30, "Software"));
  auto r = test::runBlurmatch(
      {"capture", "--rig", (dir / "rig.yaml").string(), "--duration", "1.5", "--out", (dir / "rig").string()});
  EXPECT_EQ(r.exitCode, 1) << r.out << r.err;
  EXPECT_NE(r.err.find("triggers was answered by a frame"), std::string::npos) << r.err;
  auto info = test::runBlurmatch({"info", (dir / "rig").string(), "--json"});
  ASSERT_FALSE(info.out.empty()) << info.err;
  const auto j = nlohmann::json::parse(info.out);
  ASSERT_GT(j["triggers"].get<int64_t>(), 20);
  EXPECT_EQ(j["matched_in_every_camera"], 0);
  EXPECT_EQ(j["ok_per_camera"][0], j["triggers"]);
  EXPECT_EQ(j["ok_per_camera"][1], j["triggers"]);
  EXPECT_EQ(j["ok_per_camera"][2], 0);
  ASSERT_FALSE(j["problems"].empty());
  EXPECT_NE(j["problems"][0].get<std::string>().find("Blurmatch-SimCam-RIG86: no frame"), std::string::npos)
      << j["problems"][0];
}

// A rig folder from two simulated sessions: `diagnose` and `estimate` give one
// result per camera, named after it; a rig.json whose session leads outside
// the folder is refused.
TEST(RigCameras, DiagnoseAndEstimateGiveOneResultPerCameraOfARigFolder) {
  test::TempDir dir;
  const auto rig = dir / "rig";
  for (const char* cam : {"left", "right"}) {
    auto r = test::runBlurmatch({"simulate", "--out", (rig / cam).string()});
    ASSERT_EQ(r.exitCode, 0) << r.err;
  }
  session::RigIndex index;
  index.cameras = {{"left", "Sim-left", "left"}, {"right", "Sim-right", "right"}};
  ASSERT_TRUE(session::writeRigIndex(rig, index).isOk());
  auto d = test::runBlurmatch({"diagnose", rig.string(), "--json", (dir / "d.json").string(), "--no-candidates"});
  ASSERT_EQ(d.exitCode, 0) << d.err;
  EXPECT_NE(d.out.find("camera left:"), std::string::npos) << d.out;
  for (const char* cam : {"left", "right"}) {
    const auto j = nlohmann::json::parse(test::readText(dir / (std::string("d.") + cam + ".json")));
    EXPECT_TRUE(j.contains("chi2_dof")) << cam;
  }
  auto e = test::runBlurmatch({"estimate", rig.string(), "--csv", (dir / "e.csv").string()});
  ASSERT_EQ(e.exitCode, 0) << e.err;
  EXPECT_TRUE(std::filesystem::exists(dir / "e.left.csv"));
  EXPECT_TRUE(std::filesystem::exists(dir / "e.right.csv"));
  // Hostile: a session named outside the rig folder.
  test::writeText(rig / "rig.json", R"({"format": "blurmatch.rig/1", "cameras": [{"name": "x", "device_id": "x",
      "session": "../outside"}], "triggers": []})");
  auto bad = test::runBlurmatch({"info", rig.string()});
  EXPECT_EQ(bad.exitCode, 2) << bad.out << bad.err;
  EXPECT_NE(bad.err.find("cameras[0].session"), std::string::npos) << bad.err;
}

// `run` on a rig of two cameras: both recorded as `capture`
// records a rig, and shown side by side, trigger by trigger: each live picture
// is the two cameras' frames of one trigger, each composited at its own pose.
TEST(RigCameras, RunShowsTheCamerasSideBySideTriggerByTrigger) {
  const std::vector<std::string> addresses{"127.0.0.87", "127.0.0.88"}, serials{"RIG87", "RIG88"};
  for (const auto& a : addresses)
    if (std::string skip = test::prepareLoopbackAddress(a); !skip.empty()) GTEST_SKIP() << skip;
  test::TempDir dir;
  test::writeText(dir / "scene.yaml", test::slidingMarkerScene("rig_run", "{}"));
  test::writeText(dir / "calibration.yaml",
                  "image_width: 320\nimage_height: 240\n"
                  "camera_matrix: {rows: 3, cols: 3, data: [400, 0, 159.5, 0, 400, 119.5, 0, 0, 1]}\n"
                  "distortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}\n");
  std::vector<std::unique_ptr<test::Child>> cams;
  for (size_t i = 0; i < 2; ++i)
    cams.push_back(std::make_unique<test::Child>(std::vector<std::string>{
        BLURMATCH_BINARY, "sim-camera", "--scene", (dir / "scene.yaml").string(), "--address", addresses[i],
        "--serial", serials[i], "--prerender"}));
  for (const auto& a : addresses) ASSERT_TRUE(test::waitForCamera(a, 30)) << a;
  test::writeText(dir / "rig.yaml",
                  "camera:\n  width: 320\n  height: 240\n  exposure_us: 3000\n"
                  "  calibration: " + (dir / "calibration.yaml").string() + "\n"
                  "trigger: {backend: sim, rate_hz: 10}\nmarker: {size_m: 0.10, id: 21}\n"
                  "cameras:\n  - device_id: Blurmatch-SimCam-RIG87\n  - device_id: Blurmatch-SimCam-RIG88\n");
  auto r = test::runBlurmatch({"run", "--rig", (dir / "rig.yaml").string(), "--frames", "12", "--headless", "--out",
                               (dir / "live").string()});
  ASSERT_EQ(r.exitCode, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("2 cameras side by side"), std::string::npos) << r.out;
  auto index = session::readRigIndex(dir / "live" / "session");
  ASSERT_TRUE(index) << index.status().message();
  ASSERT_EQ(index->cameras.size(), 2u);
  EXPECT_EQ(index->triggers.size(), 12u);
  // live.jsonl: per shown trigger, a line for each camera, naming it.
  std::ifstream log(dir / "live" / "live.jsonl");
  std::map<int64_t, std::vector<std::string>> byTrigger;
  int composited = 0;
  for (std::string line; std::getline(log, line);) {
    const auto j = nlohmann::json::parse(line);
    byTrigger[j["trigger"].get<int64_t>()].push_back(j["camera"].get<std::string>());
    if (j.value("composited", false)) ++composited;
  }
  ASSERT_FALSE(byTrigger.empty());
  for (const auto& [trigger, names] : byTrigger) {
    ASSERT_EQ(names.size(), 2u) << "trigger " << trigger;
    EXPECT_EQ(names[0], index->cameras[0].name);
    EXPECT_EQ(names[1], index->cameras[1].name);
  }
  EXPECT_GT(composited, 0) << "the marker scene's frames get the object";
  // Each picture is the two 320x240 views side by side.
  const int64_t shown = byTrigger.rbegin()->first;
  char file[32];
  std::snprintf(file, sizeof file, "%06lld.png", static_cast<long long>(shown));
  auto picture = readPngInfo(dir / "live" / "live" / file);
  ASSERT_TRUE(picture) << picture.status().message();
  EXPECT_EQ(picture->width, 640);
  EXPECT_EQ(picture->height, 240);
  EXPECT_EQ(picture->channels, 3);
}

// A strobe line on a rig of several cameras is one camera's: its measured
// exposures go to that camera's frames, and none to the others' (each
// simulated camera drives its own strobe output; the line reads only the one
// wired to it, rig.trigger.strobe_camera).
TEST(RigCameras, TheStrobeLineMeasuresTheCameraWiredToItAndNoOther) {
  const std::vector<std::string> addresses{"127.0.0.89", "127.0.0.90"}, serials{"RIG89", "RIG90"};
  for (const auto& a : addresses)
    if (std::string skip = test::prepareLoopbackAddress(a); !skip.empty()) GTEST_SKIP() << skip;
  std::vector<std::unique_ptr<test::Child>> cams;
  const char* exposure[2] = {"3000", "6000"};
  for (size_t i = 0; i < 2; ++i)
    cams.push_back(std::make_unique<test::Child>(std::vector<std::string>{
        BLURMATCH_BINARY, "sim-camera", "--pattern", "320x240", "--address", addresses[i], "--serial", serials[i],
        "--prerender-exposure", exposure[i]}));
  for (const auto& a : addresses) ASSERT_TRUE(test::waitForCamera(a, 10)) << a;
  test::TempDir dir;
  const std::string cameras = "cameras:\n  - {device_id: Blurmatch-SimCam-RIG89, exposure_us: 3000}\n"
                              "  - {device_id: Blurmatch-SimCam-RIG90, exposure_us: 6000}\n";
  const std::string common = "camera: {width: 320, height: 240}\n";
  // Not saying which camera is wired to the line is refused before anything is recorded.
  test::writeText(dir / "unnamed.yaml", common + cameras + "trigger: {backend: sim, rate_hz: 20, strobe_line: 5}\n");
  auto unnamed = test::runBlurmatch({"capture", "--rig", (dir / "unnamed.yaml").string(), "--frames", "5", "--out",
                                     (dir / "none").string()});
  EXPECT_EQ(unnamed.exitCode, 2) << unnamed.err;
  EXPECT_NE(unnamed.err.find("rig.trigger.strobe_camera: is empty"), std::string::npos) << unnamed.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "none"));

  test::writeText(dir / "rig.yaml", common + cameras +
                                        "trigger: {backend: sim, rate_hz: 20, strobe_line: 5, "
                                        "strobe_camera: Blurmatch-SimCam-RIG90}\n");
  auto r = test::runBlurmatch(
      {"capture", "--rig", (dir / "rig.yaml").string(), "--frames", "30", "--out", (dir / "rig").string()});
  ASSERT_EQ(r.exitCode, 0) << r.out << r.err;
  auto index = session::readRigIndex(dir / "rig");
  ASSERT_TRUE(index) << index.status().message();
  EXPECT_EQ(index->trigger["strobe_camera"], "Blurmatch-SimCam-RIG90");
  for (const auto& c : index->cameras) {
    auto s = session::SessionReader::open(dir / "rig" / c.session);
    ASSERT_TRUE(s) << s.status().message();
    const bool wired = c.deviceId == "Blurmatch-SimCam-RIG90";
    int measured = 0;
    for (const auto& f : s->frames()) {
      ASSERT_EQ(f.status, "ok") << c.name;
      if (!f.extra.contains("strobe")) continue;
      ++measured;
      EXPECT_NEAR(f.extra["strobe"]["exposure_us"].get<double>(), 6000.0, 0.01) << c.name << " frame " << f.index;
    }
    EXPECT_EQ(measured, wired ? 30 : 0) << c.name;
    EXPECT_EQ(s->info().extra["stream_stats"]["strobes"]["matched"].get<int64_t>(), wired ? 30 : 0) << c.name;
  }
}

}  // namespace
}  // namespace blurmatch

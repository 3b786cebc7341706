// Loading the YAML configuration: defaults, merging, and errors that name file, line and key.
#include "config/config.h"

#include <set>
#include <sstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

using ::testing::HasSubstr;

// The key paths of a YAML text in block style ("trigger.rate_hz"), by indentation.
std::set<std::string> keyPathsOf(const std::string& yaml) {
  std::set<std::string> paths;
  std::vector<std::pair<size_t, std::string>> stack;  // (indent, key)
  std::istringstream in(yaml);
  std::string line;
  while (std::getline(in, line)) {
    size_t indent = line.find_first_not_of(' ');
    if (indent == std::string::npos || line[indent] == '#') continue;
    size_t colon = line.find(':', indent);
    if (colon == std::string::npos) continue;
    while (!stack.empty() && stack.back().first >= indent) stack.pop_back();
    std::string key = line.substr(indent, colon - indent);
    std::string path;
    for (const auto& [i, k] : stack) path += k + ".";
    paths.insert(path + key);
    stack.emplace_back(indent, key);
  }
  return paths;
}

TEST(ConfigDefaults, AreValidAsEmbedded) {
  RigConfig rig = defaultRigConfig();
  CameraConfig camera = defaultCameraConfig();
  ModelConfig model = defaultModelConfig();
  ValidationResult r = validate(rig);
  EXPECT_EQ(r.state, ValidationState::kValid) << (r.messages.empty() ? "" : r.messages[0].toString());
  EXPECT_EQ(validate(camera).state, ValidationState::kValid);
  EXPECT_EQ(validate(model).state, ValidationState::kValid);
  EXPECT_EQ(model.edgeDirections, 64);
  EXPECT_TRUE(model.effects.empty());
  // The rig's camera section starts from the camera defaults, triggered by the rig.
  CameraConfig triggered = camera;
  triggered.trigger.enabled = true;
  EXPECT_EQ(rig.camera, triggered);
}

// Each default file names every key of its document (nothing is left to a C++ initialiser).
TEST(ConfigDefaults, NameEveryKey) {
  const auto dir = test::sourceDir() / "config" / "defaults";
  auto camera = loadCameraConfig(dir / "camera.yaml");
  ASSERT_TRUE(camera) << camera.status().toString();
  for (const auto& key : keyPathsOf(toYaml(*camera)))
    if (key != "trigger") EXPECT_GT(camera->origin.lineOf(key), 0) << "camera.yaml lacks " << key;
  auto model = loadModelConfig(dir / "model.yaml");
  ASSERT_TRUE(model) << model.status().toString();
  for (const auto& key : keyPathsOf(toYaml(*model))) EXPECT_GT(model->origin.lineOf(key), 0) << key;
  auto rig = loadRigConfig(dir / "rig.yaml");
  ASSERT_TRUE(rig) << rig.status().toString();
  for (const auto& key : keyPathsOf(toYaml(*rig))) {
    if (key.rfind("camera.", 0) == 0 || key == "trigger" || key == "marker" || key == "output") continue;
    EXPECT_GT(rig->origin.lineOf(key), 0) << "rig.yaml lacks " << key;
  }
  // The files in the tree are the ones compiled in.
  EXPECT_EQ(*camera, defaultCameraConfig());
  EXPECT_EQ(*rig, defaultRigConfig());
  EXPECT_EQ(*model, defaultModelConfig());
}

TEST(ConfigLoad, UserFileOverridesDefaultsKeyByKey) {
  auto rig = loadRigConfigFromString(
      "camera:\n"
      "  exposure_us: 500\n"
      "  trigger:\n"
      "    source: Line2\n"
      "trigger:\n"
      "  rate_hz: 60\n",
      "rig.yaml");
  ASSERT_TRUE(rig) << rig.status().toString();
  RigConfig expected = defaultRigConfig();
  expected.camera.exposureUs = 500;
  expected.camera.trigger.source = "Line2";
  expected.trigger.rateHz = 60;
  EXPECT_EQ(*rig, expected);
  EXPECT_EQ(rig->origin.lineOf("camera.exposure_us"), 2);
  EXPECT_EQ(rig->origin.lineOf("trigger.rate_hz"), 6);
  EXPECT_EQ(rig->origin.lineOf("marker.id"), 0);
}

TEST(ConfigLoad, EmptyFileGivesTheDefaults) {
  auto model = loadModelConfigFromString("", "model.yaml");
  ASSERT_TRUE(model);
  EXPECT_EQ(*model, defaultModelConfig());
  auto onlyComment = loadCameraConfigFromString("# nothing\n", "camera.yaml");
  ASSERT_TRUE(onlyComment);
  EXPECT_EQ(*onlyComment, defaultCameraConfig());
}

TEST(ConfigLoad, UnknownKeyNamesPathLineAndSuggestion) {
  auto rig = loadRigConfigFromString(
      "marker:\n"
      "  id: 3\n"
      "trigger:\n"
      "  backend: sim\n"
      "  rate_hz: 30\n"
      "\n"
      "  lien: 4\n",
      "rig.yaml");
  ASSERT_FALSE(rig);
  EXPECT_EQ(rig.status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(rig.status().message(), "rig.yaml line 7: unknown key trigger.lien (did you mean line?)");
}

TEST(ConfigLoad, UnknownTopLevelKeyAndNoWildSuggestion) {
  auto cam = loadCameraConfigFromString("width: 640\nzzzzzz: 1\n", "camera.yaml");
  ASSERT_FALSE(cam);
  EXPECT_EQ(cam.status().message(), "camera.yaml line 2: unknown key zzzzzz");
}

TEST(ConfigLoad, EveryErrorIsReportedOnePerLine) {
  auto cam = loadCameraConfigFromString("widht: 640\nheight: tall\npixel_format: Mono9\n", "camera.yaml");
  ASSERT_FALSE(cam);
  const std::string m = cam.status().message();
  EXPECT_THAT(m, HasSubstr("camera.yaml line 1: unknown key widht (did you mean width?)"));
  EXPECT_THAT(m, HasSubstr("camera.yaml line 2: height: expected an integer, got tall"));
  EXPECT_THAT(m, HasSubstr("camera.yaml line 3: pixel_format: \"Mono9\" is not one of Mono8, Mono10, Mono12, Mono16"));
  EXPECT_EQ(std::count(m.begin(), m.end(), '\n'), 2);
  // In the order of the file.
  EXPECT_LT(m.find("line 1"), m.find("line 2"));
  EXPECT_LT(m.find("line 2"), m.find("line 3"));
}

TEST(ConfigLoad, WrongTypesNameTheKey) {
  struct Case {
    std::string yaml;
    std::string expected;
  };
  const std::vector<Case> cases = {
      {"trigger:\n  rate_hz: fast\n", "rig.yaml line 2: trigger.rate_hz: expected a number, got fast"},
      {"trigger:\n  line: 1.5\n", "rig.yaml line 2: trigger.line: expected an integer, got 1.5"},
      {"trigger:\n  line: \"4\"\n", "rig.yaml line 2: trigger.line: expected an integer, got the string \"4\""},
      {"trigger: 5\n", "rig.yaml line 1: trigger: expected a mapping of keys, got 5"},
      {"marker:\n  size_m: [1, 2]\n", "rig.yaml line 2: marker.size_m: expected a number, got a sequence"},
      {"marker:\n  size_m: .nan\n", "rig.yaml line 2: marker.size_m: expected a number, got .nan"},
      {"output:\n  directory: {a: 1}\n", "rig.yaml line 2: output.directory: expected a string, got a mapping"},
      {"trigger:\n  strobe_line: x\n", "rig.yaml line 2: trigger.strobe_line: expected an integer or ~ for none, got x"},
      {"camera:\n  width: 99999999999\n", "rig.yaml line 2: camera.width: expected an integer, got 99999999999"},
      {"- a\n- b\n", "rig.yaml line 1: the top level: expected a mapping of keys, got a sequence"},
  };
  for (const auto& c : cases) {
    auto rig = loadRigConfigFromString(c.yaml, "rig.yaml");
    ASSERT_FALSE(rig) << c.yaml;
    EXPECT_EQ(rig.status().message(), c.expected) << c.yaml;
  }
}

TEST(ConfigLoad, BadEnumValuesNameTheKeyAndTheChoices) {
  auto rig = loadRigConfigFromString("trigger:\n  backend: gpoid\n", "rig.yaml");
  ASSERT_FALSE(rig);
  EXPECT_EQ(rig.status().message(),
            "rig.yaml line 2: trigger.backend: \"gpoid\" is not one of gpiod, sim, none (did you mean gpiod?)");
  auto cam = loadCameraConfigFromString("trigger:\n  mode: maybe\n", "camera.yaml");
  ASSERT_FALSE(cam);
  EXPECT_EQ(cam.status().message(), "camera.yaml line 2: trigger.mode: \"maybe\" is not one of on, off");
  auto model = loadModelConfigFromString("psf_family: Exact\nmotion: exposure\n", "model.yaml");
  ASSERT_FALSE(model);
  EXPECT_EQ(model.status().message(),
            "model.yaml line 1: psf_family: \"Exact\" is not one of exact, paper (did you mean exact?)");
}

TEST(ConfigLoad, DuplicateKeysAndSyntaxErrorsAreReported) {
  auto dup = loadModelConfigFromString("edge_directions: 32\nedge_directions: 48\n", "model.yaml");
  ASSERT_FALSE(dup);
  EXPECT_EQ(dup.status().message(), "model.yaml line 2: key \"edge_directions\" appears twice in one mapping (first at line 1)");
  auto syntax = loadModelConfigFromString("effects: [a, b\nmotion: frame\n", "model.yaml");
  ASSERT_FALSE(syntax);
  EXPECT_THAT(syntax.status().message(), HasSubstr("model.yaml line"));
  EXPECT_THAT(syntax.status().message(), HasSubstr("YAML syntax error"));
}

TEST(ConfigLoad, MissingFileIsNotFound) {
  auto rig = loadRigConfig("/nonexistent/rig.yaml");
  ASSERT_FALSE(rig);
  EXPECT_EQ(rig.status().code(), StatusCode::kNotFound);
  EXPECT_THAT(rig.status().message(), HasSubstr("/nonexistent/rig.yaml"));
}

TEST(ConfigLoad, NullsForOptionalValues) {
  auto rig = loadRigConfigFromString("trigger:\n  strobe_line: 5\n", "rig.yaml");
  ASSERT_TRUE(rig);
  EXPECT_EQ(rig->trigger.strobeLine, 5);
  auto none = loadRigConfigFromString("camera:\n  device_id: ~\n  calibration:\ntrigger:\n  strobe_line: ~\n", "rig.yaml");
  ASSERT_TRUE(none) << none.status().toString();
  EXPECT_FALSE(none->trigger.strobeLine.has_value());
  EXPECT_EQ(none->camera.deviceId, "");
  auto badNull = loadRigConfigFromString("output:\n  directory: ~\n", "rig.yaml");
  ASSERT_FALSE(badNull);
  EXPECT_EQ(badNull.status().message(), "rig.yaml line 2: output.directory: expected a string, got nothing (null)");
}

TEST(ConfigLoad, RelativeCalibrationIsTakenFromTheFilesFolder) {
  test::TempDir dir;
  test::writeText(dir / "calib.yaml", "%YAML:1.0\n");
  test::writeText(dir / "rig.yaml", "camera:\n  calibration: calib.yaml\n");
  auto rig = loadRigConfig(dir / "rig.yaml");
  ASSERT_TRUE(rig) << rig.status().toString();
  EXPECT_EQ(rig->camera.calibration, (dir.path() / "calib.yaml").string());
  EXPECT_EQ(validate(*rig).state, ValidationState::kValid);
}

TEST(ConfigYaml, RoundTripGivesTheSameConfig) {
  RigConfig rig = defaultRigConfig();
  rig.camera.deviceId = "Aravis-Fake-\"GV01\"\\x";
  rig.camera.pixelFormat = PixelFormat::kMono12;
  rig.camera.exposureUs = 1234.5678;
  rig.camera.gainDb = 0.1;
  rig.camera.trigger.enabled = true;
  rig.camera.trigger.activation = TriggerActivation::kFallingEdge;
  rig.trigger.backend = TriggerBackend::kGpiod;
  rig.trigger.chip = "gpiochip0";
  rig.trigger.rateHz = 1.0 / 3.0;
  rig.trigger.strobeLine = 22;
  rig.marker.sizeM = 0.0731;
  rig.marker.id = 93;
  rig.output.directory = "/data/sessions with space";
  auto back = loadRigConfigFromString(toYaml(rig), "roundtrip.yaml");
  ASSERT_TRUE(back) << back.status().toString() << "\n" << toYaml(rig);
  EXPECT_EQ(*back, rig) << toYaml(rig);
  EXPECT_EQ(toYaml(*back), toYaml(rig));

  ModelConfig model = defaultModelConfig();
  model.psfFamily = PsfFamily::kPaper;
  model.effects = {"gaussian_blur", "response_curve"};
  model.motion = MotionModel::kExposure;
  model.profileHalfLengthPx = 7.25;
  auto modelBack = loadModelConfigFromString(toYaml(model), "m.yaml");
  ASSERT_TRUE(modelBack) << modelBack.status().toString();
  EXPECT_EQ(*modelBack, model);

  CameraConfig camera = defaultCameraConfig();
  camera.pixelFormat = PixelFormat::kMono16;
  camera.packetSize = 8192;
  auto cameraBack = loadCameraConfigFromString(toYaml(camera), "c.yaml");
  ASSERT_TRUE(cameraBack) << cameraBack.status().toString();
  EXPECT_EQ(*cameraBack, camera);
}

TEST(ConfigLoad, AMultiCameraRigWritesAndReadsBackEveryCamera) {
  auto rig = loadRigConfigFromString(
      "camera: {width: 640}\ncameras:\n  - {device_id: A, exposure_us: 2500}\n  - {device_id: B}\n", "rig.yaml");
  ASSERT_TRUE(rig) << rig.status().message();
  auto again = loadRigConfigFromString(toYaml(*rig), "written");
  ASSERT_TRUE(again) << again.status().message() << "\n" << toYaml(*rig);
  ASSERT_EQ(again->cameras.size(), 2u);
  EXPECT_EQ(again->cameras[0].deviceId, "A");
  EXPECT_EQ(again->cameras[0].exposureUs, 2500);
  EXPECT_EQ(again->cameras[1].width, 640);
  for (size_t i = 0; i < 2; ++i) {
    CameraConfig a = again->cameras[i], b = rig->cameras[i];
    a.origin = b.origin = ConfigOrigin{};
    EXPECT_EQ(a, b) << "camera " << i;
  }
}

}  // namespace
}  // namespace blurmatch

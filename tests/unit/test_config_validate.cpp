// Validation negotiates: Valid, Adjusted (in place, saying what and why), Invalid (key path and range).
#include "config/config.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace blurmatch {
namespace {

using ::testing::HasSubstr;

RigConfig loadRig(const std::string& yaml) {
  auto rig = loadRigConfigFromString(yaml, "rig.yaml");
  EXPECT_TRUE(rig) << rig.status().toString();
  return rig ? *rig : defaultRigConfig();
}

TEST(ConfigValidate, OutOfRangeNamesKeyPathAndRange) {
  auto cam = loadCameraConfigFromString("exposure_us: -5\n", "camera.yaml");
  ASSERT_TRUE(cam);
  ValidationResult r = validate(*cam);
  EXPECT_EQ(r.state, ValidationState::kInvalid);
  ASSERT_EQ(r.messages.size(), 1u);
  EXPECT_EQ(r.messages[0].keyPath, "camera.exposure_us");
  EXPECT_EQ(r.messages[0].text, "-5 is out of range [1, 10000000]");
  EXPECT_EQ(r.messages[0].line, 1);
  EXPECT_EQ(r.messages[0].toString(), "camera.yaml line 1: camera.exposure_us: -5 is out of range [1, 10000000]");
  EXPECT_FALSE(r.toStatus().isOk());
  EXPECT_EQ(r.toStatus().code(), StatusCode::kInvalidArgument);
}

TEST(ConfigValidate, RigKeysAreQualified) {
  RigConfig rig = loadRig("marker:\n  id: 256\n  size_m: 0\noutput:\n  png_compression: 10\n");
  ValidationResult r = validate(rig);
  EXPECT_EQ(r.state, ValidationState::kInvalid);
  std::string all = r.toStatus().message();
  EXPECT_THAT(all, HasSubstr("rig.yaml line 2: rig.marker.id: 256 is out of range [0, 255]"));
  EXPECT_THAT(all, HasSubstr("rig.yaml line 3: rig.marker.size_m: 0 is out of range [0.001, 10]"));
  EXPECT_THAT(all, HasSubstr("rig.yaml line 5: rig.output.png_compression: 10 is out of range [0, 9]"));
}

TEST(ConfigValidate, PulseLongerThanThePeriodIsAdjusted) {
  RigConfig rig = loadRig("trigger:\n  rate_hz: 30\n  pulse_width_us: 2000000\n");
  ValidationResult r = validate(rig);
  EXPECT_EQ(r.state, ValidationState::kAdjusted);
  ASSERT_EQ(r.messages.size(), 1u);
  EXPECT_EQ(r.messages[0].toString(),
            "rig.yaml line 3: rig.trigger.pulse_width_us: 2000000 us exceeds the trigger period at 30 Hz "
            "(33333 us), using 16667 us");
  EXPECT_DOUBLE_EQ(rig.trigger.pulseWidthUs, 16667);
  EXPECT_TRUE(r.toStatus().isOk());
  // Once adjusted, the configuration is valid as it stands.
  EXPECT_EQ(validate(rig).state, ValidationState::kValid);
}

TEST(ConfigValidate, FreeRunFrameRateFollowsTheExposure) {
  auto cam = loadCameraConfigFromString("exposure_us: 50000\nframe_rate_hz: 30\n", "camera.yaml");
  ASSERT_TRUE(cam);
  ValidationResult r = validate(*cam);
  EXPECT_EQ(r.state, ValidationState::kAdjusted);
  ASSERT_EQ(r.messages.size(), 1u);
  EXPECT_EQ(r.messages[0].keyPath, "camera.frame_rate_hz");
  EXPECT_THAT(r.messages[0].text, HasSubstr("using 20 Hz"));
  EXPECT_DOUBLE_EQ(cam->frameRateHz, 20);
}

TEST(ConfigValidate, TriggeredRigTurnsTheCameraTriggerOnAndSetsItsRate) {
  RigConfig rig = loadRig("camera:\n  frame_rate_hz: 10\n  trigger: {mode: off}\ntrigger:\n  backend: gpiod\n  rate_hz: 50\n");
  ValidationResult r = validate(rig);
  EXPECT_EQ(r.state, ValidationState::kAdjusted);
  ASSERT_EQ(r.messages.size(), 2u);
  EXPECT_EQ(r.messages[0].keyPath, "rig.camera.trigger.mode");
  EXPECT_EQ(r.messages[1].keyPath, "rig.camera.frame_rate_hz");
  EXPECT_EQ(r.messages[1].line, 2);
  EXPECT_TRUE(rig.camera.trigger.enabled);
  EXPECT_DOUBLE_EQ(rig.camera.frameRateHz, 50);
}

TEST(ConfigValidate, NoTriggerBackendMeansFreeRunUnlessTheFileSaysOtherwise) {
  RigConfig rig = loadRig("trigger:\n  backend: none\n");
  ValidationResult r = validate(rig);
  EXPECT_EQ(r.state, ValidationState::kAdjusted);
  ASSERT_EQ(r.messages.size(), 1u);
  EXPECT_EQ(r.messages[0].keyPath, "rig.camera.trigger.mode");
  EXPECT_FALSE(rig.camera.trigger.enabled);

  RigConfig external = loadRig("camera:\n  trigger:\n    mode: on\ntrigger:\n  backend: none\n");
  EXPECT_EQ(validate(external).state, ValidationState::kValid);
  EXPECT_TRUE(external.camera.trigger.enabled);
}

TEST(ConfigValidate, ExposureThatDoesNotFitTheTriggerPeriodIsInvalid) {
  RigConfig rig = loadRig("camera:\n  exposure_us: 40000\n  trigger:\n    mode: on\ntrigger:\n  rate_hz: 30\n");
  ValidationResult r = validate(rig);
  EXPECT_EQ(r.state, ValidationState::kInvalid);
  EXPECT_THAT(r.toStatus().message(),
              HasSubstr("rig.yaml line 2: rig.camera.exposure_us: 40000 us does not fit in the trigger period at 30 Hz "
                        "(33333 us)"));
}

TEST(ConfigValidate, GpioLinesAndSources) {
  RigConfig rig = loadRig(
      "camera:\n  trigger:\n    mode: on\n    source: Line9\n"
      "trigger:\n  backend: gpiod\n  chip: \"\"\n  line: 4\n  strobe_line: 4\n");
  ValidationResult r = validate(rig);
  EXPECT_EQ(r.state, ValidationState::kInvalid);
  const std::string all = r.toStatus().message();
  EXPECT_THAT(all, HasSubstr("rig.camera.trigger.source: \"Line9\" is not one of Line0 .. Line7, Software"));
  EXPECT_THAT(all, HasSubstr("rig.trigger.chip: is empty"));
  EXPECT_THAT(all, HasSubstr("rig.yaml line 9: rig.trigger.strobe_line: 4 is the trigger's output line"));
}

// One strobe line is one camera's output: a rig of several must say whose.
TEST(ConfigValidate, AStrobeLineOnARigOfSeveralCamerasNamesItsCamera) {
  auto check = [](const std::string& yaml) {
    RigConfig rig = loadRig(yaml);
    return validate(rig);
  };
  const std::string two = "cameras:\n  - device_id: CamA\n  - device_id: CamB\n";
  ValidationResult unnamed = check(two + "trigger:\n  strobe_line: 5\n");
  EXPECT_EQ(unnamed.state, ValidationState::kInvalid);
  EXPECT_THAT(unnamed.toStatus().message(),
              HasSubstr("rig.trigger.strobe_camera: is empty; the strobe line reads one camera's exposure-active "
                        "output: name the camera wired to it (one of CamA, CamB)"));
  EXPECT_THAT(check(two + "trigger:\n  strobe_line: 5\n  strobe_camera: CamC\n").toStatus().message(),
              HasSubstr("rig.trigger.strobe_camera: CamC is not a camera of the rig (cameras: CamA, CamB)"));
  EXPECT_THAT(check(two + "trigger:\n  strobe_camera: CamB\n").toStatus().message(),
              HasSubstr("rig.trigger.strobe_camera: CamB is named but strobe_line is not set"));
  ValidationResult named = check(two + "trigger:\n  strobe_line: 5\n  strobe_camera: CamB\n");
  EXPECT_NE(named.state, ValidationState::kInvalid) << named.toStatus().message();
  // A rig of one camera needs no name; a wrong one is refused.
  EXPECT_NE(check("camera:\n  device_id: CamA\ntrigger:\n  strobe_line: 5\n").state, ValidationState::kInvalid);
  EXPECT_THAT(check("camera:\n  device_id: CamA\ntrigger:\n  strobe_line: 5\n  strobe_camera: CamB\n").toStatus().message(),
              HasSubstr("rig.trigger.strobe_camera: CamB is not the rig's camera (CamA)"));
}

TEST(ConfigValidate, PacketSizeZeroMeansNegotiated) {
  CameraConfig cam = defaultCameraConfig();
  cam.packetSize = 0;
  EXPECT_EQ(validate(cam).state, ValidationState::kValid);
  cam.packetSize = 100;
  ValidationResult r = validate(cam);
  ASSERT_EQ(r.state, ValidationState::kInvalid);
  EXPECT_EQ(r.messages[0].toString(),
            "camera.packet_size: 100 is out of range [576, 9000] (or 0 to let Aravis negotiate)");
}

TEST(ConfigValidate, MissingCalibrationFileIsInvalid) {
  CameraConfig cam = defaultCameraConfig();
  cam.calibration = "/nonexistent/calib.yaml";
  ValidationResult r = validate(cam);
  ASSERT_EQ(r.state, ValidationState::kInvalid);
  EXPECT_EQ(r.messages[0].keyPath, "camera.calibration");
}

TEST(ConfigValidate, ModelEffects) {
  auto model = loadModelConfigFromString(
      "effects: [gaussian_blur, defocus, gaussian_blur, vignetting]\n", "model.yaml");
  ASSERT_TRUE(model);
  ValidationResult r = validate(*model);
  EXPECT_EQ(r.state, ValidationState::kAdjusted);
  EXPECT_EQ(model->effects, (std::vector<std::string>{"gaussian_blur", "vignetting"}));
  ASSERT_EQ(r.messages.size(), 2u);
  EXPECT_THAT(r.messages[0].text, HasSubstr("defocus is part of the base model"));

  auto unknown = loadModelConfigFromString("edge_directions: 4\neffects:\n  - vignetting\n  - gausian_blur\n",
                                           "model.yaml");
  ASSERT_TRUE(unknown);
  ValidationResult u = validate(*unknown);
  EXPECT_EQ(u.state, ValidationState::kInvalid);
  const std::string all = u.toStatus().message();
  EXPECT_THAT(all, HasSubstr("model.yaml line 1: model.edge_directions: 4 is out of range [8, 1024]"));
  EXPECT_THAT(all, HasSubstr("model.yaml line 2: model.effects[1]: \"gausian_blur\" is not an effect"));
  EXPECT_THAT(all, HasSubstr("(did you mean gaussian_blur?)"));
}

// A multi-camera rig: each entry of cameras: over the shared camera: block,
// each checked against the trigger with its own key path and line.
TEST(ConfigValidate, EachCameraOfARigIsReadOverTheSharedBlockAndCheckedOnItsOwn) {
  RigConfig rig = loadRig(
      "camera:\n  width: 640\n  exposure_us: 3000\ntrigger: {backend: sim, rate_hz: 30}\ncameras:\n"
      "  - {device_id: Blurmatch-SimCam-A}\n  - {device_id: Blurmatch-SimCam-B, exposure_us: 50000}\n"
      "  - {device_id: Blurmatch-SimCam-A}\n");
  ASSERT_EQ(rig.cameras.size(), 3u);
  EXPECT_EQ(rig.cameras[0].width, 640);
  EXPECT_EQ(rig.cameras[1].width, 640) << "the shared block's value";
  EXPECT_EQ(rig.cameras[1].exposureUs, 50000);
  ValidationResult r = validate(rig);
  EXPECT_EQ(r.state, ValidationState::kInvalid);
  const std::string all = r.toStatus().message();
  EXPECT_THAT(all, HasSubstr("rig.yaml line 7: rig.cameras[1].exposure_us: 50000 us does not fit in the trigger period"));
  EXPECT_THAT(all, HasSubstr("rig.cameras[2].device_id: Blurmatch-SimCam-A is listed twice"));
  EXPECT_TRUE(rig.cameras[0].trigger.enabled) << "the rig's trigger turns each camera's trigger on";
}

TEST(ConfigValidate, AnUnknownKeyInACameraOfTheListNamesItsEntryAndLine) {
  auto rig = loadRigConfigFromString("cameras:\n  - device_id: X\n    widht: 640\n", "rig.yaml");
  ASSERT_FALSE(rig);
  EXPECT_THAT(rig.status().message(), HasSubstr("rig.yaml line 3: unknown key cameras[0].widht (did you mean width?)"));
  auto notList = loadRigConfigFromString("cameras: {device_id: X}\n", "rig.yaml");
  ASSERT_FALSE(notList);
  EXPECT_THAT(notList.status().message(), HasSubstr("a list of mappings"));
}

}  // namespace
}  // namespace blurmatch

// The batch manifest: items from scene grids and session globs, and every
// problem reported with the manifest's line.
#include "batch/manifest.h"

#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/support/test_support.h"

namespace blurmatch::batch {
namespace {

using test::TempDir;

const char* kScene =
    "name: small\n"
    "seed: 1\n"
    "camera: {width: 320, height: 240}\n"
    "noise: {enabled: true, read_noise_e: 5.0}\n"
    "frames:\n"
    "  - {r_px: 1.0, l_px: 0.5}\n"
    "  - {r_px: 2.0, l_px: 1.5}\n";

ManifestContext contextIn(const std::filesystem::path& dir) {
  ManifestContext c;
  c.name = (dir / "m.yaml").string();
  c.baseDir = dir;
  c.defaultSceneYaml = kScene;
  return c;
}

TEST(BatchManifest, GridMakesOneItemPerCombinationWithTheKeysSet) {
  TempDir dir;
  auto plan = parseManifest(
      "steps: [estimate, truth]\n"
      "scenes:\n"
      "  - scene: default\n"
      "    name: sweep\n"
      "    set: {noise.read_noise_e: 3.0}\n"
      "    grid: {\"frames[*].r_px\": [0.5, 1.5, 2.5], seed: [7, 8]}\n",
      contextIn(dir.path()));
  ASSERT_TRUE(plan) << plan.status().message();
  ASSERT_EQ(plan->items.size(), 6u);
  EXPECT_EQ(plan->items[0].id, "sweep-000");
  EXPECT_EQ(plan->items[5].id, "sweep-005");
  // The last key varies fastest: item 1 is r 0.5 with seed 8; item 2 is r 1.5 with seed 7.
  EXPECT_CONTAINS(plan->items[1].sceneYaml, "seed: 8");
  EXPECT_CONTAINS(plan->items[2].sceneYaml, "seed: 7");
  EXPECT_CONTAINS(plan->items[2].sceneYaml, "r_px: 1.5");
  EXPECT_EQ(plan->items[2].sceneYaml.find("r_px: 1.0"), std::string::npos) << plan->items[2].sceneYaml;
  EXPECT_EQ(plan->items[2].sceneYaml.find("r_px: 2.0"), std::string::npos) << plan->items[2].sceneYaml;
  EXPECT_CONTAINS(plan->items[2].sceneYaml, "read_noise_e: 3.0");
  EXPECT_CONTAINS(plan->items[2].source, "m.yaml line 3");
  EXPECT_CONTAINS(plan->items[2].source, "frames[*].r_px=1.5");
  const std::vector<std::string> steps = {"simulate", "estimate", "truth"};
  EXPECT_EQ(plan->items[0].steps, steps);
  EXPECT_EQ(plan->items[0].rig, "sim");
  EXPECT_EQ(plan->items[0].camera, "sweep");
}

TEST(BatchManifest, SetSceneKeyMakesMappingsAndChecksIndices) {
  auto a = setSceneKey(kScene, "effects.response_curve.gamma", "2.2");
  ASSERT_TRUE(a) << a.status().message();
  EXPECT_CONTAINS(*a, "gamma: 2.2");
  auto b = setSceneKey(kScene, "frames[1].l_px", "4");
  ASSERT_TRUE(b) << b.status().message();
  EXPECT_CONTAINS(*b, "l_px: 4");
  EXPECT_CONTAINS(*b, "l_px: 0.5");
  auto c = setSceneKey(kScene, "frames[5].l_px", "4");
  ASSERT_FALSE(c);
  EXPECT_CONTAINS(c.status().message(), "index 5 beyond the list's 2 entries");
  auto d = setSceneKey(kScene, "seed.x", "4");
  ASSERT_FALSE(d);
  EXPECT_CONTAINS(d.status().message(), "not a mapping");
  auto e = setSceneKey(kScene, "frames[x].l_px", "4");
  ASSERT_FALSE(e);
  EXPECT_CONTAINS(e.status().message(), "an index is a number or *");
}

TEST(BatchManifest, ErrorsNameTheLineOfEachProblem) {
  TempDir dir;
  auto plan = parseManifest(
      "steps: [estimate]\n"          // 1
      "estmate: {psf: exact}\n"      // 2: unknown key
      "scenes:\n"                    // 3
      "  - scene: default\n"         // 4
      "    steps: [estimate, fly]\n"  // 5 (reported at the entry's line)
      "  - scene: default\n"         // 6
      "    grid: {seed: 3}\n",       // 7: not a list
      contextIn(dir.path()));
  ASSERT_FALSE(plan);
  const std::string m = plan.status().message();
  EXPECT_CONTAINS(m, "m.yaml line 2: unknown key estmate (did you mean estimate?)");
  EXPECT_CONTAINS(m, "line 4: scenes[0]: unknown step 'fly'");
  EXPECT_CONTAINS(m, "line 7: scenes[1].grid.seed: expected a non-empty list of values");
  EXPECT_EQ(plan.status().exitCode(), 2);
}

TEST(BatchManifest, TypeErrorsAndDuplicateKeysAreRefusedWithTheirLine) {
  TempDir dir;
  auto a = parseManifest("steps: [estimate]\nestimate: {directions: many}\nscenes: [{scene: default}]\n",
                         contextIn(dir.path()));
  ASSERT_FALSE(a);
  EXPECT_CONTAINS(a.status().message(), "line 2");
  EXPECT_CONTAINS(a.status().message(), "estimate.directions");
  auto b = parseManifest("steps: [estimate]\nsteps: [diagnose]\nscenes: [{scene: default}]\n", contextIn(dir.path()));
  ASSERT_FALSE(b);
  EXPECT_CONTAINS(b.status().message(), "line 2");
  auto c = parseManifest("scenes:\n  - scene: default\n  - scene: default\n", contextIn(dir.path()));
  ASSERT_FALSE(c);
  EXPECT_CONTAINS(c.status().message(), "line 3: item id 'default-000' is also");
  auto d = parseManifest("steps: [truth]\nscenes: [{scene: default}]\n", contextIn(dir.path()));
  ASSERT_FALSE(d);
  EXPECT_CONTAINS(d.status().message(), "step 'truth' needs step 'estimate'");
  auto e = parseManifest("steps: [estimate, truth]\nsessions: [{path: x}]\n", contextIn(dir.path()));
  ASSERT_FALSE(e);
  EXPECT_CONTAINS(e.status().message(), "step 'truth' needs a simulated scene");
}

// Found by fuzz_batch_manifest: a scene entry that is a scalar or a list (not a
// mapping) threw yaml-cpp's BadSubscript out of the reader ("internal error").
TEST(BatchManifest, ASceneEntryThatIsNoMappingIsNamedWithItsLine) {
  TempDir dir;
  for (const char* entry : {"model.yaml", "[scene, default]"}) {
    SCOPED_TRACE(entry);
    auto plan = parseManifest(std::string("steps: [estimate]\nscenes:\n  - scene: default\n  - ") + entry + "\n",
                              contextIn(dir.path()));
    ASSERT_FALSE(plan);
    EXPECT_EQ(plan.status().code(), StatusCode::kInvalidArgument);
    EXPECT_CONTAINS(plan.status().message(), "line 4");
    EXPECT_CONTAINS(plan.status().message(), "scenes[1]: expected a mapping");
  }
}

// Found by fuzz_batch_manifest after the entries gained `plugins:`: a session
// entry that is no mapping threw BadSubscript where its plugins were looked up.
TEST(BatchManifest, ASessionEntryThatIsNoMappingIsNamedWithItsLine) {
  TempDir dir;
  for (const char* entry : {"path:\"rig", "[s1, s2]"}) {
    SCOPED_TRACE(entry);
    auto plan = parseManifest(std::string("steps: [estimate]\nplugins: []\nsessions:\n  - ") + entry + "\n",
                              contextIn(dir.path()));
    ASSERT_FALSE(plan);
    EXPECT_EQ(plan.status().code(), StatusCode::kInvalidArgument);
    EXPECT_CONTAINS(plan.status().message(), "line 4");
    EXPECT_CONTAINS(plan.status().message(), "sessions[0]: expected a mapping");
  }
}

// A kilobyte of manifest made a million grid points, each a scene's text kept in
// memory (gigabytes, minutes) for a plan.json that `batch` could not read back:
// the items are counted against the plan's limit as they are made, and a grid far
// beyond it is refused from its first point's size.
TEST(BatchManifest, AGridBeyondWhatThePlanHoldsIsRefusedWithItsLine) {
  TempDir dir;
  std::string values;
  for (int i = 0; i < 100; ++i) values += (i ? ", " : "") + std::to_string(i + 1);
  auto plan = parseManifest("steps: [estimate]\nscenes:\n  - scene: default\n    grid: {seed: [" + values +
                                "], \"frames[*].r_px\": [" + values + "], \"noise.read_noise_e\": [" + values + "]}\n",
                            contextIn(dir.path()));
  ASSERT_FALSE(plan);
  EXPECT_EQ(plan.status().code(), StatusCode::kInvalidArgument);
  EXPECT_CONTAINS(plan.status().message(), "line 3: scenes[0].grid: its 1000000 points make a plan.json of about");
  EXPECT_CONTAINS(plan.status().message(), "over the 64 MiB");
  // Beside it, one of 2,000 points (about a MiB) is made in full.
  auto fits = parseManifest("scenes:\n  - scene: default\n    grid: {seed: [" + values +
                                "], \"frames[*].r_px\": [0.5, 1, 1.5, 2, 2.5, 3, 3.5, 4, 4.5, 5, 5.5, 6, 6.5, 7, "
                                "7.5, 8, 8.5, 9, 9.5, 10]}\n",
                            contextIn(dir.path()));
  ASSERT_TRUE(fits) << fits.status().message();
  EXPECT_EQ(fits->items.size(), 2000u);
}

// Found by fuzz_batch_manifest: bytes that are not UTF-8 in an item (here its
// camera, and a grid label) threw nlohmann's type_error where the item became
// JSON (plan.json), out of the reader.
TEST(BatchManifest, TextThatIsNotUtf8IsRefusedWithItsLine) {
  TempDir dir;
  auto camera = parseManifest("scenes:\n  - scene: default\n  - {scene: default, name: b, camera: \"cam\xff\"}\n",
                              contextIn(dir.path()));
  ASSERT_FALSE(camera);
  EXPECT_CONTAINS(camera.status().message(), "line 3: the item's camera is not UTF-8 text");
  auto label = parseManifest("scenes:\n  - {scene: default, set: {\"frames[0].r_\xa4\xc6\": 1}}\n", contextIn(dir.path()));
  ASSERT_FALSE(label);
  EXPECT_CONTAINS(label.status().message(), "is not UTF-8 text");
  auto options = parseManifest("estimate: {psf: \"\xdb\"}\nscenes: [{scene: default}]\n", contextIn(dir.path()));
  ASSERT_FALSE(options);
  EXPECT_CONTAINS(options.status().message(), "line 2: the item's options");
}

TEST(BatchManifest, SessionGlobsExpandAndANonSessionIsNamed) {
  TempDir dir;
  for (const char* s : {"data/rig2/2026-12-01", "data/rig2/2026-12-02"}) {
    test::writeText(dir / s / "session.json", "{\"format\": \"blurmatch.session/1\", \"source\": \"aravis:Cam-7\"}");
    test::writeText(dir / s / "frames.jsonl", "");
  }
  test::writeText(dir / "model.yaml", "x: 1\n");
  auto plan = parseManifest("models: {rig2: model.yaml}\nsessions:\n  - path: data/rig2/2026-*\n", contextIn(dir.path()));
  ASSERT_TRUE(plan) << plan.status().message();
  ASSERT_EQ(plan->items.size(), 2u);
  EXPECT_EQ(plan->items[0].rig, "rig2");
  EXPECT_EQ(plan->items[0].camera, "Cam-7");
  EXPECT_EQ(plan->items[0].id.rfind("2026-12-01-", 0), 0u) << plan->items[0].id;
  EXPECT_NE(plan->items[0].id, plan->items[1].id);
  EXPECT_EQ(plan->items[0].model, (dir.path() / "model.yaml").string());
  EXPECT_EQ(plan->items[0].steps, std::vector<std::string>{"estimate"});

  auto none = parseManifest("sessions:\n  - path: data/rig9/*\n", contextIn(dir.path()));
  ASSERT_FALSE(none);
  EXPECT_CONTAINS(none.status().message(), "line 2: sessions[0]: 'data/rig9/*' matches no session or rig folder");
  std::filesystem::create_directories(dir / "empty");
  auto notSession = parseManifest("sessions:\n  - path: empty\n", contextIn(dir.path()));
  ASSERT_FALSE(notSession);
  EXPECT_CONTAINS(notSession.status().message(), "holds neither session.json nor rig.json");
  auto noModel = parseManifest("models: {rig2: nothere.yaml}\nsessions:\n  - path: data/rig2/*\n", contextIn(dir.path()));
  ASSERT_FALSE(noModel);
  EXPECT_CONTAINS(noModel.status().message(), "line 1: models.rig2: no such file");
}

TEST(BatchManifest, ARigFolderGivesOneItemPerCamera) {
  TempDir dir;
  for (const char* cam : {"camA", "camB"}) {
    test::writeText(dir / "rig" / cam / "session.json", "{}");
    test::writeText(dir / "rig" / cam / "frames.jsonl", "");
  }
  test::writeText(dir / "rig" / "rig.json",
                  "{\"format\": \"blurmatch.rig/1\", \"cameras\": [{\"name\": \"camA\", \"device_id\": \"A\", "
                  "\"session\": \"camA\"}, {\"name\": \"camB\", \"device_id\": \"B\", \"session\": \"camB\"}], "
                  "\"trigger\": {}, \"triggers\": []}");
  auto plan = parseManifest("sessions: [{path: rig, steps: [estimate, diagnose]}]\n", contextIn(dir.path()));
  ASSERT_TRUE(plan) << plan.status().message();
  ASSERT_EQ(plan->items.size(), 2u);
  EXPECT_EQ(plan->items[0].rig, "rig");
  EXPECT_EQ(plan->items[0].camera, "camA");
  EXPECT_EQ(plan->items[1].camera, "camB");
  EXPECT_EQ(plan->items[1].session, (dir.path() / "rig" / "camB").string());
  EXPECT_EQ(plan->items[0].id.rfind("rig.camA-", 0), 0u) << plan->items[0].id;
  EXPECT_EQ(plan->items[0].steps, (std::vector<std::string>{"estimate", "diagnose"}));
}

TEST(BatchManifest, OptionsBecomeTheVerbsArguments) {
  TempDir dir;
  auto plan = parseManifest(
      "steps: [estimate, diagnose, composite]\n"
      "estimate: {psf: paper, directions: 32}\n"
      "diagnose: {effects: +response_curve, candidates: off, report: on}\n"
      "composite: {object: cube}\n"
      "scenes: [{scene: default}]\n",
      contextIn(dir.path()));
  ASSERT_TRUE(plan) << plan.status().message();
  const auto& a = plan->items[0].args;
  // No --jobs: the engine gives each step its threads (max(1, cores / workers)).
  EXPECT_EQ(a["estimate"], nlohmann::json({"--psf", "paper", "--directions", "32"}));
  EXPECT_EQ(a["diagnose"], nlohmann::json({"--effects", "+response_curve", "--no-candidates", "--report", "diagnosis"}));
  EXPECT_EQ(a["composite"], nlohmann::json({"--object", "cube", "--cpu"}));
}

}  // namespace
}  // namespace blurmatch::batch

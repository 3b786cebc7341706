// A batch item's content hash, its record and when it is done; the trend
// report's arithmetic.
#include "batch/item.h"

#include <cmath>
#include <string>

#include <gtest/gtest.h>

#include "batch/sha256.h"
#include "batch/summary.h"
#include "tests/support/test_support.h"

namespace blurmatch::batch {
namespace {

using test::TempDir;

TEST(BatchSha256, KnownVectors) {
  EXPECT_EQ(sha256Hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(sha256Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(sha256Hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  // Fed in pieces across the 64-byte blocks: the same digest.
  std::string million(1000000, 'a');
  Sha256 h;
  for (size_t i = 0; i < million.size(); i += 777) h.update(std::string_view(million).substr(i, 777));
  EXPECT_EQ(h.hexDigest(), "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

Item sessionItem(const std::filesystem::path& session) {
  Item item;
  item.id = "s1-00000000";
  item.kind = "session";
  item.session = session.string();
  item.rig = "rig";
  item.camera = "cam";
  item.steps = {"estimate"};
  item.args = {{"estimate", {"--jobs", "1"}}};
  return item;
}

TEST(BatchHash, ChangesWithEachInputAndNothingElse) {
  TempDir dir;
  test::writeText(dir / "s" / "session.json", "{\"a\": 1}");
  test::writeText(dir / "s" / "frames.jsonl", "{\"index\": 0}\n");
  test::writeText(dir / "s" / "frames" / "000000.png", "not read");
  Item item = sessionItem(dir / "s");
  auto h0 = inputsHash(item);
  ASSERT_TRUE(h0) << h0.status().message();
  EXPECT_EQ(h0->size(), 64u);
  EXPECT_EQ(*inputsHash(item), *h0);  // the same inputs, the same hash

  test::writeText(dir / "s" / "frames.jsonl", "{\"index\": 0}\n{\"index\": 1}\n");
  const std::string h1 = *inputsHash(item);
  EXPECT_NE(h1, *h0);
  test::writeText(dir / "s" / "session.json", "{\"a\": 2}");
  const std::string h2 = *inputsHash(item);
  EXPECT_NE(h2, h1);
  Item other = item;
  other.args = {{"estimate", {"--psf", "paper", "--jobs", "1"}}};
  EXPECT_NE(*inputsHash(other), h2);
  test::writeText(dir / "model.yaml", "gamma: 2\n");
  other = item;
  other.model = (dir / "model.yaml").string();
  const std::string hm = *inputsHash(other);
  EXPECT_NE(hm, h2);
  test::writeText(dir / "model.yaml", "gamma: 3\n");
  EXPECT_NE(*inputsHash(other), hm);

  std::filesystem::remove(dir / "s" / "frames.jsonl");
  auto missing = inputsHash(item);
  ASSERT_FALSE(missing);
  EXPECT_NE(missing.status().message().find("frames.jsonl"), std::string::npos) << missing.status().message();
}

void writeRecord(const std::filesystem::path& batchDir, const ItemRecord& r) {
  const auto d = itemDir(batchDir, r.id);
  std::filesystem::create_directories(d);
  test::writeText(d / kItemFile, toJson(r).dump());
}

TEST(BatchState, DoneOnlyWithTheSameHashAndWholeOutputs) {
  TempDir dir;
  test::writeText(dir / "s" / "session.json", "{}");
  test::writeText(dir / "s" / "frames.jsonl", "");
  const Item item = sessionItem(dir / "s");
  const std::string hash = *inputsHash(item);
  std::string why;
  EXPECT_EQ(itemState(dir.path(), item, hash, &why), ItemState::kTodo);
  EXPECT_EQ(why, "never run");

  ItemRecord r;
  r.id = item.id;
  r.status = "ok";
  r.inputsHash = hash;
  r.outputs = {{"estimate.json", 5}};
  writeRecord(dir.path(), r);
  // The record names an output that is not there: not done.
  EXPECT_EQ(itemState(dir.path(), item, hash, &why), ItemState::kTodo);
  EXPECT_NE(why.find("estimate.json"), std::string::npos) << why;
  test::writeText(itemDir(dir.path(), item.id) / "estimate.json", "12345");
  EXPECT_EQ(itemState(dir.path(), item, hash), ItemState::kDone);
  // Cut short (another size than recorded): not done.
  test::writeText(itemDir(dir.path(), item.id) / "estimate.json", "123");
  EXPECT_EQ(itemState(dir.path(), item, hash), ItemState::kTodo);
  test::writeText(itemDir(dir.path(), item.id) / "estimate.json", "12345");
  EXPECT_EQ(itemState(dir.path(), item, "0000", &why), ItemState::kTodo);
  EXPECT_EQ(why, "its inputs changed");

  r.status = "failed";
  r.failure = "input";
  r.message = "session.json: camera.width: missing";
  writeRecord(dir.path(), r);
  EXPECT_EQ(itemState(dir.path(), item, hash), ItemState::kFailedOnInput);
  r.failure = "work";
  writeRecord(dir.path(), r);
  EXPECT_EQ(itemState(dir.path(), item, hash), ItemState::kFailed);

  // A record that is not one (cut, another format) leaves the item to do.
  test::writeText(itemDir(dir.path(), item.id) / kItemFile, "{\"format\": \"blurmatch.batch-item/1\", \"id\"");
  EXPECT_EQ(itemState(dir.path(), item, hash, &why), ItemState::kTodo);
  EXPECT_NE(why.find("item.json"), std::string::npos) << why;
}

TEST(BatchState, RecordRoundTrips) {
  ItemRecord r;
  r.id = "x-1";
  r.status = "failed";
  r.failure = "work";
  r.failedStep = "diagnose";
  r.exitCode = 137;
  r.message = "killed by signal 9";
  r.inputsHash = "ab";
  r.attempt = "slurm:12_3";
  r.seconds = 1.5;
  r.finishedNs = 42;
  r.outputs = {{"a/b.json", 7}};
  auto back = itemRecordFromJson(toJson(r), "item.json");
  ASSERT_TRUE(back) << back.status().message();
  EXPECT_EQ(back->failedStep, "diagnose");
  EXPECT_EQ(back->exitCode, 137);
  EXPECT_EQ(back->attempt, "slurm:12_3");
  ASSERT_EQ(back->outputs.size(), 1u);
  EXPECT_EQ(back->outputs[0].bytes, 7);
  nlohmann::json j = toJson(r);
  j["status"] = "maybe";
  EXPECT_FALSE(itemRecordFromJson(j, "item.json"));
}

TEST(BatchPlan, RoundTripsThroughItsFile) {
  TempDir dir;
  Plan p;
  p.manifest = "m.yaml";
  Item a;
  a.id = "sweep-000";
  a.kind = "scene";
  a.sceneYaml = "name: x\n";
  a.rig = "sim";
  a.camera = "x";
  a.steps = {"simulate", "estimate"};
  p.items.push_back(a);
  ASSERT_TRUE(writePlan(dir.path(), p));
  auto back = readPlan(dir.path());
  ASSERT_TRUE(back) << back.status().message();
  ASSERT_EQ(back->items.size(), 1u);
  EXPECT_EQ(back->items[0].sceneYaml, "name: x\n");
  EXPECT_EQ(*inputsHash(back->items[0]), *inputsHash(a));
  test::writeText(dir / kPlanFile, "{\"format\": \"blurmatch.batch-plan/1\", \"manifest\": \"m\", \"items\": [{\"id\": \"../x\"}]}");
  auto bad = readPlan(dir.path());
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.status().message().find("items[0]"), std::string::npos) << bad.status().message();
}

TEST(BatchTrend, SlopeAndChangePoints) {
  std::vector<double> days, drift, step;
  for (int d = 0; d < 30; ++d) {
    days.push_back(d);
    // r growing 0.05 px a day with a little noise of its own (fixed, alternating)
    drift.push_back(1.0 + 0.05 * d + (d % 2 ? 0.004 : -0.004));
    step.push_back(d < 17 ? 1.0 + (d % 3) * 0.003 : 2.2 + (d % 3) * 0.003);
  }
  const Trend t = fitTrend(days, drift);
  EXPECT_EQ(t.points, 30);
  EXPECT_NEAR(t.perDay, 0.05, 0.001);
  // A steady drift is a trend, not a change.
  EXPECT_TRUE(changePoints(days, drift, 0.05).empty());
  // A step is one change, at the first session after it.
  EXPECT_EQ(changePoints(days, step, 0.05), std::vector<size_t>{17});
  std::vector<double> withGap = step;
  withGap[3] = NAN;
  EXPECT_EQ(changePoints(days, withGap, 0.05), std::vector<size_t>{17});
}

}  // namespace
}  // namespace blurmatch::batch

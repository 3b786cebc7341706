// The bounded readers of config/: strict JSON and YAML, files that must be regular
// and small enough, paths that must stay inside their folder; and docs/input-limits.md
// saying the limits config/limits.h holds.
#include <sys/stat.h>

#include <chrono>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include "config/files.h"
#include "config/limits.h"
#include "config/strict_parse.h"
#include "session/camera_model_file.h"
#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

namespace fs = std::filesystem;
using test::TempDir;
using test::writeText;

std::string nested(int depth) { return std::string(depth, '[') + std::string(depth, ']'); }

TEST(StrictJson, ParsesWhatNlohmannParses) {
  auto j = parseJsonStrict(R"({"a": {"b": [1, 2.5, "x", null, true]}, "c": -1e300})", "t.json");
  ASSERT_TRUE(j) << j.status().toString();
  EXPECT_EQ((*j)["a"]["b"][1], 2.5);
  EXPECT_EQ((*j)["c"], -1e300);
}

TEST(StrictJson, DuplicateKeysAreNamedWithTheirPath) {
  auto j = parseJsonStrict(R"({"camera": {"fx": 1, "fy": 2, "fx": 3}})", "s.json");
  ASSERT_FALSE(j);
  EXPECT_EQ(j.status().message(), "s.json: key \"camera.fx\" appears twice in one object");
  // The same key in two objects is no duplicate.
  EXPECT_TRUE(parseJsonStrict(R"({"a": {"x": 1}, "b": {"x": 2}, "c": [{"x": 1}, {"x": 2}]})", "s.json"));
}

TEST(StrictJson, NestingIsCappedAndNeverOverflowsTheStack) {
  EXPECT_TRUE(parseJsonStrict(nested(limits::kMaxNesting), "n.json"));
  auto deeper = parseJsonStrict(nested(limits::kMaxNesting + 1), "n.json");
  ASSERT_FALSE(deeper);
  EXPECT_EQ(deeper.status().message(), "n.json: nested deeper than 64 levels");
  EXPECT_FALSE(parseJsonStrict(nested(1'000'000), "n.json"));
}

TEST(StrictJson, NumbersBeyondADoubleNameTheirField) {
  auto j = parseJsonStrict(R"({"camera": {"width": 8, "fx": 1e400}})", "s.json");
  ASSERT_FALSE(j);
  EXPECT_EQ(j.status().message(), "s.json: camera.fx: the number 1e400 is outside a double's range");
  auto top = parseJsonStrict("-1e999", "v.json");
  ASSERT_FALSE(top);
  EXPECT_EQ(top.status().message(), "v.json: the number -1e999 is outside a double's range");
}

TEST(StrictJson, SyntaxErrorsSayWhere) {
  auto j = parseJsonStrict("{\"a\": tru}", "s.json");
  ASSERT_FALSE(j);
  EXPECT_CONTAINS(j.status().message(), "s.json: not JSON: ");
  EXPECT_CONTAINS(j.status().message(), "column");
}

// `[{}, {}, ...]` of 4 MiB: nlohmann's callback parser scanned the open array's
// every element each time an object ended (1.4 million objects: 10^12 steps, a
// run that did not end in minutes). Parsed here in one pass: with room enough
// it is read whole, and by default its DOM (27 bytes a byte) is over the budget.
std::string repeated(const std::string& unit, size_t bytes) {
  std::string text = "[";
  while (text.size() + unit.size() + 1 < bytes) text += unit + ",";
  text.back() = ']';
  return text;
}

TEST(StrictJson, MillionsOfEmptyObjectsAreParsedInOnePass) {
  const std::string text = repeated("{}", 4 * limits::kMiB);
  const size_t count = (text.size() + 1) / 3;
  ASSERT_GT(count, 1'390'000u);
  JsonBudget room(int64_t(1) << 40);
  auto j = parseJsonStrict(text, "session.json", &room);
  ASSERT_TRUE(j) << j.status().toString();
  ASSERT_TRUE(j->is_array());
  EXPECT_EQ(j->size(), count);
  EXPECT_TRUE(j->back().is_object() && j->back().empty());
  // What the DOM took: 16 bytes for each value where it is held, 64 for each map.
  EXPECT_EQ((int64_t(1) << 40) - room.left(), int64_t(count) * 80 + 48);

  // jsonMemoryBytes counts a parsed value as the budget did.
  EXPECT_EQ(jsonMemoryBytes(*j), (int64_t(1) << 40) - room.left());
  auto mixed = parseJsonStrict(R"({"a": [1, "a string longer than fifteen", {"b": null}], "a key longer than 15 bytes": {}})", "m.json", &room);
  const int64_t before = room.left();
  ASSERT_TRUE(parseJsonStrict(mixed->dump(), "m.json", &room));
  EXPECT_EQ(jsonMemoryBytes(*mixed), before - room.left());

  auto refused = parseJsonStrict(text, "session.json");
  ASSERT_FALSE(refused);
  EXPECT_CONTAINS(refused.status().message(), "session.json: its JSON values would take more than 64 MiB of memory");
  EXPECT_CONTAINS(refused.status().message(), "docs/input-limits.md");
}

// The budget is the memory nlohmann's DOM takes at its peak: what blurmatch
// writes is under it, and so is a file of numbers (16 bytes each, and while their
// array grows its old buffer with its new); a file of empty arrays, objects or
// strings (tens of times its text) is not.
TEST(StrictJson, TheMemoryBudgetHoldsWhatWritersWriteAndNotWhatIsTensOfTimesTheText) {
  const size_t size = 4 * limits::kMiB;
  EXPECT_TRUE(parseJsonStrict(repeated("0", size), "zeros.json"));
  EXPECT_FALSE(parseJsonStrict(repeated("[]", size), "arrays.json"));
  EXPECT_TRUE(parseJsonStrict(repeated(R"({"index": 12, "r_px": 1.5, "tvec": [0, 0, 1], "effects": {}})", size),
                              "truth.json"));
  EXPECT_FALSE(parseJsonStrict(repeated("{}", size), "objects.json"));
  EXPECT_FALSE(parseJsonStrict(repeated("\"\"", size), "strings.json"));
  // Small files are never refused for it (1 MiB of room beyond the rule).
  EXPECT_TRUE(parseJsonStrict(repeated("{}", 16 * 1024), "small.json"));
  // One budget shared by several texts: the second finds what the first left.
  JsonBudget shared = JsonBudget::forText(10);
  EXPECT_TRUE(parseJsonStrict(repeated("{}", 16000), "a.jsonl line 1", &shared));
  EXPECT_TRUE(parseJsonStrict(repeated("{}", 16000), "a.jsonl line 2", &shared));
  EXPECT_FALSE(parseJsonStrict(repeated("{}", 16000), "a.jsonl line 3", &shared));
}

TEST(StrictJson, DuplicateKeysInManyObjectsAreStillFound) {
  std::string text = repeated(R"({"a": 1, "b": 2})", 1 * limits::kMiB);
  text.insert(text.size() - 1, R"(, {"x": {"y": 1, "y": 2}})");
  auto j = parseJsonStrict(text, "d.json");
  ASSERT_FALSE(j);
  EXPECT_EQ(j.status().message(), "d.json: key \"x.y\" appears twice in one object");
}

TEST(StrictJson, EveryLineEndAndAByteOrderMarkAreRead) {
  for (const std::string& text : {std::string("{\"a\": 1,\n\"b\": [2]}\n"), std::string("{\"a\": 1,\r\n\"b\": [2]}\r\n"),
                                  std::string("{\"a\": 1,\r\"b\": [2]}\r"), std::string("\xEF\xBB\xBF{\"a\": 1, \"b\": [2]}")}) {
    auto j = parseJsonStrict(text, "s.json");
    ASSERT_TRUE(j) << j.status().toString();
    EXPECT_EQ(*j, nlohmann::json::parse(R"({"a": 1, "b": [2]})"));
  }
  auto wide = parseJsonStrict(std::string("\xFF\xFE{\0}\0", 6), "w.json");
  ASSERT_FALSE(wide);
  EXPECT_CONTAINS(wide.status().message(), "w.json: UTF-16 text");
}

TEST(StrictYaml, EveryLineEndIsALineBreak) {
  // yaml-cpp alone takes a CR for part of a value: "- a\r- b" was one item, "a\r- b".
  const std::string lf = "a: 1\nb:\n  - x\n  - y\nc: {d: 2}\n";
  auto expected = loadYamlStrict(lf, "lf.yaml");
  ASSERT_TRUE(expected) << expected.status().toString();
  auto same = [](const YAML::Node& x, const YAML::Node& y) {
    YAML::Emitter ex, ey;
    ex << x;
    ey << y;
    return std::string(ex.c_str()) == std::string(ey.c_str());
  };
  for (const std::string& ending : {"\r\n", "\r"}) {
    std::string text = lf;
    for (size_t at = text.find('\n'); at != std::string::npos; at = text.find('\n', at + ending.size()))
      text.replace(at, 1, ending);
    auto node = loadYamlStrict(text, "cr.yaml");
    ASSERT_TRUE(node) << node.status().toString();
    EXPECT_TRUE(same(*node, *expected));
    EXPECT_EQ((*node)["b"].size(), 2u);
  }
  auto seq = loadYamlStrict("- a\r- b\r", "s.yaml");
  ASSERT_TRUE(seq);
  ASSERT_EQ(seq->size(), 2u);
  EXPECT_EQ((*seq)[1].as<std::string>(), "b");
  // Lines are counted by every convention: the duplicate is on line 3.
  auto dup = loadYamlStrict("a: 1\rb: 2\ra: 3\r", "d.yaml");
  ASSERT_FALSE(dup);
  EXPECT_EQ(dup.status().message(), "d.yaml line 3: key \"a\" appears twice in one mapping (first at line 1)");
  auto bom = loadYamlStrict("\xEF\xBB\xBF" "a: 1\r\nb: 2\r\n", "bom.yaml");
  ASSERT_TRUE(bom) << bom.status().toString();
  EXPECT_EQ((*bom)["a"].as<int>(), 1);
  auto wide = loadYamlStrict(std::string("\xFF\xFE" "a\0:\0 \0" "1\0", 10), "w.yaml");
  ASSERT_FALSE(wide);
  EXPECT_CONTAINS(wide.status().message(), "w.yaml: UTF-16 or UTF-32 text");
}

TEST(LineEnds, EveryConventionBecomesLf) {
  EXPECT_EQ(withLfLineEnds("a\r\nb\rc\n\r\n\rd"), "a\nb\nc\n\n\nd");
  EXPECT_EQ(withLfLineEnds("\xEF\xBB\xBFv 1 2 3\r"), "v 1 2 3\n");
  EXPECT_EQ(withLfLineEnds("x\xEF\xBB\xBF"), "x\xEF\xBB\xBF");  // only at the start
  EXPECT_EQ(withLfLineEnds(""), "");
}

TEST(StrictYaml, DuplicateKeysSecondDocumentsAndNestingAreRefusedWithTheirLine) {
  Status dup = checkYamlText("a: 1\nb:\n  c: 2\n  c: 3\n", "f.yaml");
  EXPECT_EQ(dup.message(), "f.yaml line 4: key \"c\" appears twice in one mapping (first at line 3)");
  EXPECT_TRUE(checkYamlText("a: {x: 1}\nb: {x: 2}\nc: [x, x]\n", "f.yaml"));
  EXPECT_EQ(checkYamlText("a: 1\n---\na: 2\n", "f.yaml").message(),
            "f.yaml line 2: a second YAML document (after ---): a file holds exactly one");
  EXPECT_TRUE(checkYamlText("---\na: 1\n", "f.yaml")) << "one document, with its marker";
  EXPECT_TRUE(checkYamlText("a: " + nested(limits::kMaxNesting - 1) + "\n", "f.yaml"));
  EXPECT_EQ(checkYamlText("a: " + nested(200000) + "\n", "f.yaml").message(), "f.yaml line 1: nested deeper than 64 levels");
}

TEST(StrictYaml, AliasesAreCountedExpandedBeforeAnythingIsExpanded) {
  // A few aliases are fine (a user's `<<: *defaults`).
  EXPECT_TRUE(checkYamlText("base: &b {x: 1, y: 2}\none: *b\ntwo: *b\n", "f.yaml"));
  // Ten levels of ten aliases: 10^10 nodes from a few hundred bytes.
  std::string bomb = "a0: &a0 [x, x, x, x, x, x, x, x, x, x]\n";
  for (int i = 1; i < 10; ++i) {
    bomb += "a" + std::to_string(i) + ": &a" + std::to_string(i) + " [";
    for (int k = 0; k < 10; ++k) bomb += (k ? ", *a" : "*a") + std::to_string(i - 1);
    bomb += "]\n";
  }
  const auto start = std::chrono::steady_clock::now();
  Status s = checkYamlText(bomb, "bomb.yaml");
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(2));
  EXPECT_CONTAINS(s.message(), "bomb.yaml line 5: its aliases (*name) expand to more than 100000 nodes");
  EXPECT_FALSE(loadYamlStrict(bomb, "bomb.yaml"));
  // Without aliases, the whole file's budget: a million nodes.
  std::string big = "list: [";
  for (int i = 0; i < 1'000'001; ++i) big += i ? ",x" : "x";
  big += "]\n";
  EXPECT_CONTAINS(checkYamlText(big, "big.yaml").message(), "big.yaml line 1: expands to more than 1000000 nodes");
}

// Found by fuzz_scene (a long run): six levels of ten aliases, a million nodes
// within the file's budget, took over 10 s to build under the sanitizers. The
// aliases' own budget refuses it at once.
TEST(StrictYaml, AMillionNodesOfAliasesAreRefusedAtOnce) {
  const std::string corpus = test::readText(test::sourceDir() / "fuzz/corpus/scene/regression_alias_million");
  ASSERT_FALSE(corpus.empty());
  const auto start = std::chrono::steady_clock::now();
  const Status s = checkYamlText(corpus, "scene.yaml");
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(1));
  EXPECT_CONTAINS(s.message(), "aliases (*name) expand to more than 100000 nodes");
}

// Found by fuzz_scene: a node that holds an alias of itself is a cycle yaml-cpp
// builds and a walk of it never ends (the stack overflowed).
TEST(StrictYaml, AnAliasInsideItsOwnAnchorIsRefused) {
  Status s = checkYamlText("name: x\na0: &a0 [x, *a0]\n", "cycle.yaml");
  EXPECT_EQ(s.message(), "cycle.yaml line 2: an alias (*name) inside the node its anchor (&name) names: a cycle");
  EXPECT_FALSE(checkYamlText("m: &m {a: {b: *m}}\n", "cycle.yaml"));
  const std::string corpus = test::readText(test::sourceDir() / "fuzz/corpus/scene/regression_alias_cycle");
  ASSERT_FALSE(corpus.empty());
  EXPECT_FALSE(checkYamlText(corpus, "cycle.yaml"));
}

TEST(StrictYaml, LoadsWhatYamlCppLoads) {
  auto node = loadYamlStrict("camera: {width: 640}\nlist: [1, 2]\n", "f.yaml");
  ASSERT_TRUE(node) << node.status().toString();
  EXPECT_EQ((*node)["camera"]["width"].as<int>(), 640);
  auto bad = loadYamlStrict("a: [1, 2\n", "f.yaml");
  ASSERT_FALSE(bad);
  EXPECT_CONTAINS(bad.status().message(), "f.yaml line");
  EXPECT_CONTAINS(bad.status().message(), "YAML syntax error");
}

TEST(BoundedFiles, OnlyRegularFilesWithinTheirLimitAreRead) {
  TempDir tmp;
  writeText(tmp / "small.txt", "12345");
  auto ok = readFile(tmp / "small.txt", 5);
  ASSERT_TRUE(ok);
  EXPECT_EQ(*ok, "12345");
  auto big = readFile(tmp / "small.txt", 4);
  ASSERT_FALSE(big);
  EXPECT_EQ(big.status().code(), StatusCode::kInvalidArgument);
  EXPECT_CONTAINS(big.status().message(), "small.txt: is 5 bytes; the limit for this kind of file is 4 bytes");
  ASSERT_EQ(::mkfifo((tmp / "fifo").c_str(), 0600), 0);
  auto fifo = readFile(tmp / "fifo", 100);  // returns at once: nobody writes to it
  ASSERT_FALSE(fifo);
  EXPECT_CONTAINS(fifo.status().message(), "fifo: not a regular file (a FIFO)");
  auto dev = readFile("/dev/zero", 100);
  ASSERT_FALSE(dev);
  EXPECT_CONTAINS(dev.status().message(), "/dev/zero: not a regular file (a character device)");
  auto folder = readFile(tmp.path(), 100);
  ASSERT_FALSE(folder);
  EXPECT_CONTAINS(folder.status().message(), "not a regular file (a folder)");
  EXPECT_EQ(readFile(tmp / "none", 100).status().code(), StatusCode::kNotFound);
}

TEST(BoundedFiles, PathsStayInsideTheirFolder) {
  TempDir tmp;
  const fs::path root = tmp / "session";
  fs::create_directories(root / "frames");
  fs::create_directories(tmp / "outside");
  writeText(root / "frames/a.png", "x");
  writeText(tmp / "outside/secret.png", "s");
  auto inside = resolveInside(root, "frames/a.png", "line 1");
  ASSERT_TRUE(inside);
  EXPECT_EQ(*inside, root / "frames/a.png");
  EXPECT_TRUE(resolveInside(root, "frames/missing.png", "line 1")) << "missing files are the caller's NotFound";
  EXPECT_CONTAINS(resolveInside(root, "../outside/secret.png", "line 2").status().message(),
                  "line 2: \"../outside/secret.png\" leaves the session folder");
  EXPECT_CONTAINS(resolveInside(root, "frames/../../outside/secret.png", "line 2").status().message(),
                  "leaves the session folder");
  EXPECT_CONTAINS(resolveInside(root, "/etc/passwd", "line 3").status().message(), "is an absolute path");
  EXPECT_CONTAINS(resolveInside(root, std::string("frames/a.png\0.txt", 16), "line 4").status().message(),
                  "line 4: the path contains a NUL byte");
  EXPECT_FALSE(resolveInside(root, "", "line 5"));
  fs::create_symlink(tmp / "outside/secret.png", root / "frames/link.png");
  EXPECT_CONTAINS(resolveInside(root, "frames/link.png", "line 6").status().message(), "outside the session folder");
  fs::create_symlink("a.png", root / "frames/inner.png");
  EXPECT_TRUE(resolveInside(root, "frames/inner.png", "line 7")) << "a link inside the session is followed";
  fs::create_directory_symlink(tmp / "outside", root / "elsewhere");
  EXPECT_CONTAINS(resolveInside(root, "elsewhere/secret.png", "line 8").status().message(), "outside the session folder");
}

// Found by fuzz_camera_model and fuzz_scene: bytes that are not UTF-8 in a value
// the message quotes were thrown by nlohmann's dump(); they are shown replaced.
TEST(FuzzRegressions, InvalidUtf8InAQuotedValueIsAMessage) {
  auto model = session::parseCameraModel("format: blurmatch.camera_model/1\nmodel: [defocus, \"\xff\xfe\"]\n", "m.yaml");
  ASSERT_FALSE(model);
  EXPECT_CONTAINS(model.status().message(), "m.yaml");
  const std::string corpus = test::readText(test::sourceDir() / "fuzz/corpus/camera_model/regression_invalid_utf8");
  ASSERT_FALSE(corpus.empty());
  EXPECT_FALSE(session::parseCameraModel(corpus, "m.yaml"));
}

// docs/input-limits.md states the limits of config/limits.h.
TEST(InputLimitsDoc, StatesTheLimitsTheCodeHolds) {
  const std::string doc = test::readText(test::sourceDir() / "docs/input-limits.md");
  ASSERT_FALSE(doc.empty());
  auto mib = [](size_t bytes) { return std::to_string(bytes / limits::kMiB) + " MiB"; };
  EXPECT_CONTAINS(doc, "| `session.json` | " + mib(limits::kSessionJsonBytes) + " |");
  EXPECT_CONTAINS(doc, mib(limits::kJsonLinesBytes) + " each");
  EXPECT_CONTAINS(doc, "one line at most " + mib(limits::kJsonLineBytes));
  EXPECT_CONTAINS(doc, "camera model YAML | " + mib(limits::kYamlBytes) + " |");
  EXPECT_CONTAINS(doc, "`composite --model` | " + mib(limits::kReportJsonBytes) + " |");
  EXPECT_CONTAINS(doc, "| an OBJ model | " + mib(limits::kObjBytes) + ", at most " +
                           std::to_string(limits::kMaxObjTriangles) + " triangles");
  EXPECT_CONTAINS(doc, mib(limits::kPngBytes) + " of file; 1 to " + std::to_string(limits::kMaxImageSide) +
                           " pixels a side and at most " + std::to_string(limits::kMaxImagePixels >> 20) + " Mpx");
  EXPECT_CONTAINS(doc, std::to_string(limits::kMaxNesting) + " levels");
  EXPECT_CONTAINS(doc, "1,000,000 nodes");
  EXPECT_EQ(limits::kMaxYamlNodes, 1'000'000);
  EXPECT_CONTAINS(doc, "more than 100,000 nodes");
  EXPECT_EQ(limits::kMaxYamlAliasNodes, 100'000);
  EXPECT_CONTAINS(doc, std::to_string(limits::kRenderMemoryBytes >> 30) + " GiB planned a frame");
  EXPECT_CONTAINS(doc, "| a JSON document's memory | " + std::to_string(limits::kJsonMemoryPerByte) +
                           " bytes for each byte of its file, and " +
                           std::to_string(limits::kJsonMemoryFloorBytes >> 20) + " MiB more");
  EXPECT_CONTAINS(doc, "beyond their known fields | " + std::to_string(limits::kJsonLinesKeptPerByte) +
                           " bytes for each byte of the file, and " +
                           std::to_string(limits::kJsonMemoryFloorBytes >> 20) + " MiB more");
}

}  // namespace
}  // namespace blurmatch

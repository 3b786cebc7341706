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

#define EXPECT_CONTAINS(haystack, needle) \
  EXPECT_NE(std::string(haystack).find(needle), std::string::npos) << "in: " << (haystack)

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
}

}  // namespace
}  // namespace blurmatch

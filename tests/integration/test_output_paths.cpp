// Where outputs may land: never outside the place the user named, never on or
// inside an input of the same run, never through a name read from a file,
// never over a device or through a link, and checked to the last byte. Each
// case runs the real executable in a sandbox folder that a watcher snapshots
// before and after (every entry's type, size, inode and modification time), so
// a test fails on any file written, replaced or removed outside what the case
// allows, wherever the verb put it.
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <unistd.h>

#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "tests/support/scenes.h"
#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

namespace fs = std::filesystem;
using test::CommandResult;
using test::readText;
using test::TempDir;
using test::writeText;

const std::string kScene = test::smallScene("outputs", 11, 2);

// Everything under a folder, by path: what each entry is, as lstat sees it.
using Snapshot = std::map<std::string, std::string>;

Snapshot snapshot(const fs::path& root) {
  Snapshot s;
  std::error_code ec;
  for (fs::recursive_directory_iterator it(root, fs::directory_options::none, ec), end; !ec && it != end;
       it.increment(ec)) {
    struct stat st {};
    if (::lstat(it->path().c_str(), &st) != 0) continue;
    s[fs::relative(it->path(), root).string()] =
        std::to_string(st.st_mode) + ":" + std::to_string(st.st_ino) + ":" + std::to_string(st.st_size) + ":" +
        std::to_string(st.st_mtim.tv_sec) + "." + std::to_string(st.st_mtim.tv_nsec) +
        (S_ISCHR(st.st_mode) ? ":dev" + std::to_string(st.st_rdev) : "");
  }
  return s;
}

// The entries created, changed or removed between two snapshots.
std::set<std::string> changes(const Snapshot& before, const Snapshot& after) {
  std::set<std::string> out;
  for (const auto& [p, v] : after)
    if (auto it = before.find(p); it == before.end() || it->second != v) out.insert(p);
  for (const auto& [p, v] : before)
    if (!after.count(p)) out.insert(p);
  return out;
}

std::string list(const std::set<std::string>& s) {
  std::string out;
  for (const auto& p : s) out += (out.empty() ? "" : ", ") + p;
  return out.empty() ? "(nothing)" : out;
}

class OutputPaths : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    base_ = new TempDir("blurmatch-outputs");
    test::simulateSession(base_->path() / "scene.yaml", kScene, base_->path() / "session");
  }
  static void TearDownTestSuite() {
    delete base_;
    base_ = nullptr;
  }
  // A fresh copy of the session inside the sandbox.
  fs::path session(const std::string& name = "s") {
    const fs::path dir = sandbox() / name;
    if (!fs::exists(dir)) fs::copy(base_->path() / "session", dir, fs::copy_options::recursive);
    return dir;
  }
  fs::path sandbox() const { return tmp_.path(); }
  // Runs blurmatch in the sandbox (as its working folder) under a shell, so a
  // case can redirect or close standard output; returns what changed there.
  CommandResult shell(const std::string& command, std::set<std::string>* changed) {
    const Snapshot before = snapshot(sandbox());
    auto r = test::runProgram({"sh", "-c", "cd '" + sandbox().string() + "' && " + command});
    if (changed) *changed = changes(before, snapshot(sandbox()));
    return r;
  }
  std::string bin() const { return std::string("'") + BLURMATCH_BINARY + "'"; }
  // A rig folder holding two copies of the session, with rig.json naming them.
  fs::path rig(const std::string& name0, const std::string& name1) {
    const fs::path dir = sandbox() / "rig";
    fs::create_directories(dir);
    for (const char* cam : {"c0", "c1"})
      if (!fs::exists(dir / cam)) fs::copy(base_->path() / "session", dir / cam, fs::copy_options::recursive);
    writeText(dir / "rig.json", R"({"format": "blurmatch.rig/1", "cameras": [
      {"name": ")" + name0 + R"(", "device_id": "a", "session": "c0"},
      {"name": ")" + name1 + R"(", "device_id": "b", "session": "c1"}]})");
    return dir;
  }
  static TempDir* base_;
  TempDir tmp_{"blurmatch-outputs-case"};
};
TempDir* OutputPaths::base_ = nullptr;

TEST_F(OutputPaths, RigCameraNamesThatArePathsAreRefusedAndWriteNothing) {
  rig("c0", "c1");
  for (const std::string& bad : {std::string("../escaped"), sandbox().string() + "/abs", std::string("a/b"),
                                 std::string(".."), std::string("\\u001b[31mred")}) {
    rig(bad, "c1");
    std::set<std::string> changed;
    auto e = shell(bin() + " estimate rig --json res.json", &changed);
    EXPECT_EQ(e.exitCode, 2) << bad << ": " << e.err;
    EXPECT_CONTAINS(e.err, "cameras[0].name");
    EXPECT_TRUE(changed.empty()) << bad << ": " << list(changed);
    auto d = shell(bin() + " diagnose rig --report rep", &changed);
    EXPECT_EQ(d.exitCode, 2) << bad << ": " << d.err;
    EXPECT_TRUE(changed.empty()) << bad << ": " << list(changed);
  }
  EXPECT_FALSE(fs::exists(sandbox().parent_path() / "escaped"));
}

TEST_F(OutputPaths, TwoRigCamerasWithOneNameAreRefused) {
  rig("same", "same");
  std::set<std::string> changed;
  auto e = shell(bin() + " estimate rig --json res.json", &changed);
  EXPECT_EQ(e.exitCode, 2) << e.err;
  EXPECT_CONTAINS(e.err, "cameras[1].name: the same as cameras[0].name");
  EXPECT_TRUE(changed.empty()) << list(changed);
  // Named apart, each camera gets its own file.
  rig("left", "right");
  auto ok = shell(bin() + " estimate rig --json res.json", &changed);
  EXPECT_EQ(ok.exitCode, 0) << ok.err;
  EXPECT_EQ(changed, (std::set<std::string>{"res.left.json", "res.right.json"}));
}

TEST_F(OutputPaths, OutputsOnOrInsideTheRunsOwnInputsAreRefused) {
  session();
  const std::vector<std::string> cases = {
      bin() + " composite s --object cube --cpu --out s",
      bin() + " composite s --object cube --cpu --out s/frames",
      bin() + " estimate s --json s/session.json",
      bin() + " estimate s --csv s/frames.jsonl",
      "cd s && " + bin() + " estimate . --csv frames.jsonl",
      bin() + " estimate s --json s/new.json",
      bin() + " diagnose s --save-model s/frames.jsonl",
      bin() + " diagnose s --report s/report",
      bin() + " simulate --replay s --out s",
      bin() + " simulate --replay s/truth.jsonl --out s/inner",
  };
  for (const std::string& c : cases) {
    std::set<std::string> changed;
    auto r = shell(c, &changed);
    EXPECT_EQ(r.exitCode, 2) << c << ": " << r.err;
    EXPECT_CONTAINS(r.err, "an input of this run");
    EXPECT_TRUE(changed.empty()) << c << ": " << list(changed);
  }
  auto info = test::runBlurmatch({"info", session().string()});
  EXPECT_EQ(info.exitCode, 0) << info.out << info.err;
}

TEST_F(OutputPaths, TwoOutputsOfOneRunNeverShareAPath) {
  session();
  std::set<std::string> changed;
  auto r = shell(bin() + " estimate s --json out.txt --csv out.txt", &changed);
  EXPECT_EQ(r.exitCode, 2) << r.err;
  EXPECT_CONTAINS(r.err, "is also the path of --json");
  EXPECT_TRUE(changed.empty()) << list(changed);
  r = shell(bin() + " estimate s --json - --csv -", &changed);
  EXPECT_EQ(r.exitCode, 2) << r.err;
  EXPECT_CONTAINS(r.err, "both want stdout");
  r = shell(bin() + " diagnose s --report rep --json rep/index.html", &changed);
  EXPECT_EQ(r.exitCode, 2) << r.err;
  EXPECT_TRUE(changed.empty()) << list(changed);
}

TEST_F(OutputPaths, OnlyARegularFileIsReplacedNeverADeviceOrALink) {
  session();
  // A link to a file outside: refused, and neither the link nor its target change.
  writeText(sandbox() / "target.json", "keep me\n");
  fs::create_symlink(sandbox() / "target.json", sandbox() / "link.json");
  std::set<std::string> changed;
  auto r = shell(bin() + " estimate s --json link.json", &changed);
  EXPECT_EQ(r.exitCode, 2) << r.err;
  EXPECT_CONTAINS(r.err, "a symbolic link");
  EXPECT_TRUE(changed.empty()) << list(changed);
  EXPECT_EQ(readText(sandbox() / "target.json"), "keep me\n");
  // A FIFO and a folder.
  ASSERT_EQ(::mkfifo((sandbox() / "fifo").c_str(), 0644), 0);
  fs::create_directories(sandbox() / "folder");
  for (const char* target : {"fifo", "folder"}) {
    r = shell(bin() + " estimate s --json " + target, &changed);
    EXPECT_EQ(r.exitCode, 2) << target << ": " << r.err;
    EXPECT_TRUE(changed.empty()) << target << ": " << list(changed);
  }
  // A character device of our own (the same device as /dev/null), where we may
  // make one: written in place as `> node` would, never replaced by a file.
  if (::mknod((sandbox() / "node").c_str(), S_IFCHR | 0666, makedev(1, 3)) == 0) {
    r = shell(bin() + " estimate s --json node", &changed);
    EXPECT_EQ(r.exitCode, 0) << r.err;
    struct stat st {};
    ASSERT_EQ(::lstat((sandbox() / "node").c_str(), &st), 0);
    EXPECT_TRUE(S_ISCHR(st.st_mode));
    for (const auto& p : changed) EXPECT_EQ(p, "node");  // its times, at most
  }
  // The same through the writer to a full device: the run fails, nothing replaced.
  if (fs::exists("/dev/full")) {
    r = shell(bin() + " estimate s --json /dev/full", &changed);
    EXPECT_EQ(r.exitCode, 1) << r.err;
    EXPECT_CONTAINS(r.err, "/dev/full: write failed");
  }
  // A name of standard output is pointed at "-", which works.
  r = shell(bin() + " estimate s --json /dev/stdout", &changed);
  EXPECT_EQ(r.exitCode, 2) << r.err;
  EXPECT_CONTAINS(r.err, "give - for standard output");
  r = shell(bin() + " estimate s --json - > out.json", &changed);
  EXPECT_EQ(r.exitCode, 0) << r.err;
  EXPECT_EQ(changed, std::set<std::string>{"out.json"});
  EXPECT_CONTAINS(readText(sandbox() / "out.json"), "blurmatch.estimate/1");
}

TEST_F(OutputPaths, AnOutputThatCannotBeWrittenToTheEndFailsTheRun) {
  session();
  // Standard output closed, or a full disk: the estimates did not get out, and the exit code says so.
  auto closed = shell(bin() + " estimate s --json - >&-", nullptr);
  EXPECT_EQ(closed.exitCode, 1) << closed.err;
  EXPECT_CONTAINS(closed.err, "standard output");
  if (fs::exists("/dev/full")) {
    auto full = shell(bin() + " estimate s --csv - > /dev/full", nullptr);
    EXPECT_EQ(full.exitCode, 1) << full.err;
    EXPECT_CONTAINS(full.err, "standard output");
    // The summary a verb prints to standard output is checked too.
    auto summary = shell(bin() + " estimate s > /dev/full", nullptr);
    EXPECT_EQ(summary.exitCode, 1) << summary.err;
  }
}

TEST_F(OutputPaths, SimulateNeedsAFolderAndOverwritesOnlyWhatASessionHolds) {
  session();
  const fs::path scene = sandbox() / "scene.yaml";
  writeText(scene, kScene);
  std::set<std::string> changed;
  // An empty --out, run inside a session: refused, the session untouched.
  auto r = shell("cd s && " + bin() + " simulate --scene ../scene.yaml --out ''", &changed);
  EXPECT_EQ(r.exitCode, 2) << r.err;
  EXPECT_CONTAINS(r.err, "an empty path");
  EXPECT_TRUE(changed.empty()) << list(changed);
  // --overwrite never removes a file a session writer did not write.
  writeText(sandbox() / "s/frames/notes.txt", "the operator's notes\n");
  const Snapshot before = snapshot(sandbox());
  r = shell(bin() + " simulate --scene scene.yaml --out s --overwrite", &changed);
  EXPECT_EQ(r.exitCode, 2) << r.err;
  EXPECT_CONTAINS(r.err, "notes.txt");
  EXPECT_TRUE(changed.empty()) << list(changed);
  EXPECT_EQ(readText(sandbox() / "s/frames/notes.txt"), "the operator's notes\n");
  // A file beside frames/ stays; the session's own files are replaced.
  fs::rename(sandbox() / "s/frames/notes.txt", sandbox() / "s/notes.txt");
  r = shell(bin() + " simulate --scene scene.yaml --out s --overwrite", &changed);
  EXPECT_EQ(r.exitCode, 0) << r.err;
  EXPECT_EQ(readText(sandbox() / "s/notes.txt"), "the operator's notes\n");
  for (const auto& p : changed) EXPECT_TRUE(p == "s" || p.rfind("s/", 0) == 0) << p;
  EXPECT_EQ(test::runBlurmatch({"info", (sandbox() / "s").string()}).exitCode, 0);
}

TEST_F(OutputPaths, CompositeNeverFollowsALinkInsideItsOutputFolder) {
  session();
  fs::create_directories(sandbox() / "elsewhere");
  fs::create_directories(sandbox() / "out");
  fs::create_directory_symlink(sandbox() / "elsewhere", sandbox() / "out/frames");
  std::set<std::string> changed;
  auto r = shell(bin() + " composite s --object cube --cpu --out out", &changed);
  EXPECT_NE(r.exitCode, 0) << r.err;
  EXPECT_CONTAINS(r.err, "symbolic link");
  EXPECT_TRUE(fs::is_empty(sandbox() / "elsewhere"));
  for (const auto& p : changed) EXPECT_TRUE(p == "out" || p.rfind("out/", 0) == 0) << p;
}

}  // namespace
}  // namespace blurmatch

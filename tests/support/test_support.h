// Helpers shared by the tests: temporary folders, running the blurmatch binary.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

// A message contains a phrase (the text is printed when it does not).
#define EXPECT_CONTAINS(haystack, needle) \
  EXPECT_NE(std::string(haystack).find(needle), std::string::npos) << "in: " << (haystack)

namespace blurmatch::test {

// A fresh empty folder under the system's temp dir, removed when the object dies
// (kept if BLURMATCH_KEEP_TEST_FILES is set, for looking at what a test wrote).
class TempDir {
 public:
  explicit TempDir(const std::string& prefix = "blurmatch-test");
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

struct CommandResult {
  int exitCode = -1;  // the process's exit status; 128 + N if killed by signal N
  std::string out;    // stdout
  std::string err;    // stderr
};

// Runs the built blurmatch executable with `args` (no shell), capturing output.
CommandResult runBlurmatch(const std::vector<std::string>& args);

// Runs any program (argv[0] searched in PATH), capturing output.
CommandResult runProgram(const std::vector<std::string>& argv);

// The repository root and the shared/ folder beside it.
std::filesystem::path sourceDir();
std::filesystem::path sharedDir();

// Writes text to a file (creating folders), for test inputs.
void writeText(const std::filesystem::path& path, const std::string& text);
std::string readText(const std::filesystem::path& path);

}  // namespace blurmatch::test

// A user's plugin built out of tree, as the plugin tests build it (header
// only: included by those tests alone): blurmatch installed into a prefix, the
// plugin's folder copied out and built against the installed package.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "tests/support/test_support.h"

namespace blurmatch::test {

// Runs a program that must succeed (exit 0): a failure is the test's, with its output.
inline CommandResult mustRun(const std::vector<std::string>& argv) {
  auto r = runProgram(argv);
  EXPECT_EQ(r.exitCode, 0) << argv[0] << " " << (argv.size() > 1 ? argv[1] : "") << "\n" << r.out << r.err;
  return r;
}

// This build of blurmatch installed into `prefix` (`cmake --install`), as a user installs it.
inline void installBlurmatch(const std::filesystem::path& prefix) {
  mustRun({"cmake", "--install", BLURMATCH_BUILD_DIR, "--prefix", prefix.string()});
}

// The plugin folder `folder` copied to DIR/src and built in DIR/build against
// the package installed in `prefix`; the path of the library `so` it builds.
inline std::string buildPlugin(const std::filesystem::path& folder, const std::filesystem::path& dir,
                               const std::filesystem::path& prefix, const std::string& so) {
  namespace fs = std::filesystem;
  const fs::path src = dir / "src", build = dir / "build";
  fs::create_directories(dir);
  fs::copy(folder, src, fs::copy_options::recursive);
  mustRun({"cmake", "-S", src.string(), "-B", build.string(), "-DCMAKE_BUILD_TYPE=Release",
           "-DCMAKE_PREFIX_PATH=" + prefix.string()});
  mustRun({"cmake", "--build", build.string()});
  return (build / so).string();
}

}  // namespace blurmatch::test

// Child processes for the batch: spawned without a shell, their output to a file.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "config/status.h"

namespace blurmatch::batch {

// A started process (posix_spawn): argv[0] is run as given (an absolute path, or
// searched in PATH when `searchPath`), stdin from /dev/null, stdout and stderr
// appended to `logPath` ("" discards them), in `cwd` ("" keeps ours).
struct Child {
  int pid = -1;
};
Expected<Child> spawnChild(const std::vector<std::string>& argv, const std::filesystem::path& logPath,
                           const std::filesystem::path& cwd = {}, bool searchPath = false);

// The exit code of a finished child: its status, or 128 + N when signal N ended it.
int exitCodeOf(int waitStatus);

// Waits for the child; its exit code.
int waitChild(const Child& child);

// Runs argv to the end with stdout captured (stderr too when `withStderr`):
// the exit code and the text. For short tools (sbatch, squeue, scontrol).
struct Captured {
  int exitCode = -1;
  std::string out;
};
Expected<Captured> runCapture(const std::vector<std::string>& argv, bool withStderr = true);

}  // namespace blurmatch::batch

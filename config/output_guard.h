// Where a run may write: one rule for every output path, applied in one place.
//
// A verb's run registers what it reads (the readers do it: a session folder, a
// rig's cameras, every file read through readFile) and claims what the user
// asked it to write (`--json F`, `--out DIR`, `--report DIR`, ...). Every write
// then goes through checkWrite (writeFileAtomic, the PNG writers and the session
// writer call it), which refuses
//   - a path on or inside an input of the same run (a session's own frames,
//     its session.json, the model it was given);
// and the claims refuse, besides,
//   - an empty path, and /dev/stdout and its kin (use "-" for standard output);
//   - two outputs of one run on the same path (two cameras named alike).
// writeFileAtomic itself replaces only a regular file (never a device, a FIFO
// or a folder, never through a symbolic link; a character device such as
// /dev/null is written in place), with or without the guard.
//
// The guard is on for the command line (runCommandLine makes a Run); library
// callers and unit tests have it off unless they make a Run themselves.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>

#include "config/status.h"

namespace blurmatch::output_guard {

// What a file system entry is, from lstat's st_mode, as messages name it: "a
// folder", "a symbolic link", "a FIFO", "a character device", "a block
// device", "a socket", "not a plain file".
const char* fileKind(unsigned mode);

// A run of a verb, for its lifetime: the guard on, with no inputs or outputs
// yet; at its end, the state before it comes back (a verb that runs other verbs
// in process, as `demo` does, gives each its own run).
class Run {
 public:
  Run();
  ~Run();
  Run(const Run&) = delete;
  Run& operator=(const Run&) = delete;

 private:
  struct Saved;
  Saved* saved_;
};
bool active();

// An input of this run, a file or a folder (resolved; a path that does not
// exist is ignored). Cheap to call again for the same path. A path inside an
// output this run claimed is not an input: a run may read back what it wrote.
void addInput(const std::filesystem::path& path);

// A file the run will write at `path`, as the user named it; `what` names the
// option ("--json"). "-" is standard output and is returned as "-". Refused
// (InvalidArgument naming `what` and the path): empty; a name for standard
// output (/dev/stdout, /dev/fd/N: use "-"); an existing folder, block device,
// FIFO, socket or symbolic link (a character device such as /dev/null is
// written in place, never replaced); on or inside an input; the same path as
// another output of this run, or a path inside an output folder of the run.
Expected<std::filesystem::path> claimFile(const std::string& path, const std::string& what);
// A folder the run will write into (made by the caller). Refused: empty; an
// existing file or symbolic link; the same as, or inside, an input; the same as
// another output of this run, or inside one, or holding one.
Expected<std::filesystem::path> claimFolder(const std::string& path, const std::string& what);

// Called before every write (and by create_directories' callers): refuses a
// path on or inside an input of the run. OK when the guard is off.
Status checkWrite(const std::filesystem::path& path);

// A name read from an input file (a camera's name in a rig, a scene's name)
// that becomes part of a file or folder name: 1 to 64 characters of letters,
// digits, '.', '-' and '_', not starting with '.'. InvalidArgument naming
// `what` otherwise: never a path, never `..`, never a control character.
Status checkFileName(std::string_view name, const std::string& what);

}  // namespace blurmatch::output_guard

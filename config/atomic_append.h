// A file written in pieces that no reader ever sees half-written: the pieces
// go to a temporary beside the path, and commit() renames it over the path, as
// writeFileAtomic does for a file made in one piece. For outputs that grow
// with the input (an estimate of a 20,000-frame session), so that the whole
// text need never be held in memory.
#pragma once

#include <filesystem>
#include <memory>
#include <string_view>

#include "config/files.h"
#include "config/status.h"

namespace blurmatch {

class AtomicAppendFile {
 public:
  // The checks of writeFileAtomic, before the first byte: the output guard's
  // rule, and only a regular file replaced (a folder, FIFO, socket, block
  // device or symbolic link is InvalidArgument). A character device
  // (/dev/null, /dev/full) is written in place, piece by piece, and "-" is
  // standard output (each piece checked to its last byte). The temporary is
  // removed if the writer is destroyed before commit(), if an append fails,
  // or if a signal that installTemporaryCleanup handles ends the process.
  static Expected<std::unique_ptr<AtomicAppendFile>> open(const std::filesystem::path& path,
                                                          Durability durability = Durability::kSync);
  ~AtomicAppendFile();
  AtomicAppendFile(const AtomicAppendFile&) = delete;
  AtomicAppendFile& operator=(const AtomicAppendFile&) = delete;

  // Appends `text`. After a failure (named with the path) every later call
  // fails too, and nothing is left at the path's temporary.
  Status append(std::string_view text);
  // Syncs (kSync) and renames the temporary over the path; a device or
  // standard output is closed or flushed. Nothing may be appended after.
  Status commit();

  struct Impl;

 private:
  explicit AtomicAppendFile(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace blurmatch

#include "config/output_guard.h"

#include <sys/stat.h>

#include <mutex>
#include <vector>

namespace blurmatch::output_guard {
namespace fs = std::filesystem;

namespace {

struct Output {
  fs::path lexical;   // absolute, lexically normal: as the user named it
  fs::path resolved;  // symbolic links resolved
  bool folder = false;
  std::string what;
};

struct State {
  std::mutex mutex;
  bool active = false;
  std::vector<fs::path> inputs;  // resolved
  std::vector<Output> outputs;
  bool stdoutClaimed = false;
  std::string stdoutWhat;
};

State& state() {
  static State s;
  return s;
}

fs::path lexicalAbsolute(const fs::path& p) {
  std::error_code ec;
  fs::path a = fs::absolute(p, ec);
  if (ec) a = p;
  a = a.lexically_normal();
  if (a.filename().empty() && a.has_parent_path() && a != a.root_path()) a = a.parent_path();  // "dir/" is "dir"
  return a;
}

fs::path resolve(const fs::path& p) {
  std::error_code ec;
  fs::path a = lexicalAbsolute(p);
  fs::path r = fs::weakly_canonical(a, ec);
  return ec ? a : r;
}

// True when `p` is `root` or lies beneath it (both absolute and normal).
bool within(const fs::path& p, const fs::path& root) {
  auto pi = p.begin(), ri = root.begin();
  for (; ri != root.end(); ++ri, ++pi) {
    if (ri->empty()) continue;  // a trailing separator
    if (pi == p.end() || *pi != *ri) return false;
  }
  return true;
}

}  // namespace

const char* fileKind(unsigned mode) {
  return S_ISDIR(mode)    ? "a folder"
         : S_ISLNK(mode)  ? "a symbolic link"
         : S_ISFIFO(mode) ? "a FIFO"
         : S_ISCHR(mode)  ? "a character device"
         : S_ISBLK(mode)  ? "a block device"
         : S_ISSOCK(mode) ? "a socket"
                          : "not a plain file";
}

namespace {

bool namesAStream(const fs::path& lexical) {
  const std::string s = lexical.string();
  for (const char* prefix : {"/dev/stdout", "/dev/stderr", "/dev/stdin", "/dev/fd/", "/dev/tty", "/proc/self/fd/"})
    if (s.rfind(prefix, 0) == 0) return true;
  return false;
}

Status refused(const std::string& what, const std::string& path, const std::string& why) {
  return invalidArgument(what + " " + path + ": " + why);
}

// The input that `resolved` is on or inside, if any (the caller holds the lock).
const fs::path* inputHolding(const State& s, const fs::path& resolved) {
  for (const fs::path& in : s.inputs)
    if (within(resolved, in)) return &in;
  return nullptr;
}

Status refuseInsideInput(const fs::path& in, const fs::path& resolved, const std::string& subject) {
  if (resolved == in) return invalidArgument(subject + ": is an input of this run; outputs never replace their inputs");
  return invalidArgument(subject + ": is inside " + in.string() +
                         ", an input of this run; outputs never go into their inputs (choose another path)");
}

}  // namespace

struct Run::Saved {
  bool active = false;
  std::vector<fs::path> inputs;
  std::vector<Output> outputs;
  bool stdoutClaimed = false;
  std::string stdoutWhat;
};

Run::Run() : saved_(new Saved) {
  State& s = state();
  std::lock_guard<std::mutex> lock(s.mutex);
  saved_->active = s.active;
  saved_->inputs = std::move(s.inputs);
  saved_->outputs = std::move(s.outputs);
  saved_->stdoutClaimed = s.stdoutClaimed;
  saved_->stdoutWhat = std::move(s.stdoutWhat);
  s.inputs.clear();
  s.outputs.clear();
  s.stdoutClaimed = false;
  s.stdoutWhat.clear();
  s.active = true;
}

Run::~Run() {
  State& s = state();
  std::lock_guard<std::mutex> lock(s.mutex);
  s.active = saved_->active;
  s.inputs = std::move(saved_->inputs);
  s.outputs = std::move(saved_->outputs);
  s.stdoutClaimed = saved_->stdoutClaimed;
  s.stdoutWhat = std::move(saved_->stdoutWhat);
  delete saved_;
}

bool active() {
  State& s = state();
  std::lock_guard<std::mutex> lock(s.mutex);
  return s.active;
}

void addInput(const fs::path& path) {
  State& s = state();
  {
    std::lock_guard<std::mutex> lock(s.mutex);
    if (!s.active) return;
  }
  std::error_code ec;
  if (path.empty() || !fs::exists(path, ec)) return;
  const fs::path r = resolve(path);
  std::lock_guard<std::mutex> lock(s.mutex);
  for (const Output& o : s.outputs)
    if (o.folder ? within(r, o.resolved) : r == o.resolved) return;  // reading back what this run wrote
  for (const fs::path& in : s.inputs)
    if (within(r, in)) return;
  s.inputs.push_back(r);
}

Expected<fs::path> claimFile(const std::string& path, const std::string& what) {
  if (path.empty()) return invalidArgument(what + ": an empty path (give a file name, or - for standard output)");
  State& s = state();
  if (path == "-") {
    std::lock_guard<std::mutex> lock(s.mutex);
    if (s.stdoutClaimed)
      return invalidArgument(what + " - and " + s.stdoutWhat + " - both want stdout: give one of them a file");
    s.stdoutClaimed = true;
    s.stdoutWhat = what;
    return fs::path("-");
  }
  const fs::path lexical = lexicalAbsolute(path);
  if (namesAStream(lexical))
    return refused(what, path, "names a standard stream or a terminal; give - for standard output");
  struct stat st {};
  // A regular file is replaced; a character device (/dev/null) is written in place.
  if (::lstat(path.c_str(), &st) == 0 && !S_ISREG(st.st_mode) && !S_ISCHR(st.st_mode))
    return refused(what, path, std::string("exists and is ") + fileKind(st.st_mode) + "; only a regular file is replaced");
  if (path.back() == '/' || lexical.filename() == "." || lexical.filename() == "..")
    return refused(what, path, "names a folder, not a file");
  const fs::path r = resolve(path);
  std::lock_guard<std::mutex> lock(s.mutex);
  if (const fs::path* in = inputHolding(s, r)) return refuseInsideInput(*in, r, what + " " + path);
  for (const Output& o : s.outputs) {
    if (!o.folder && o.resolved == r) return refused(what, path, "is also the path of " + o.what + "; give each output its own");
    if (o.folder && within(r, o.resolved))
      return refused(what, path, "lies inside " + o.resolved.string() + ", the folder " + o.what +
                                     " fills; give each output a place of its own");
  }
  s.outputs.push_back({lexical, r, false, what});
  return fs::path(path);
}

Expected<fs::path> claimFolder(const std::string& path, const std::string& what) {
  if (path.empty()) return invalidArgument(what + ": an empty path (give a folder)");
  struct stat st {};
  if (::lstat(path.c_str(), &st) == 0) {
    if (S_ISLNK(st.st_mode)) {
      std::error_code ec;
      if (!fs::is_directory(path, ec)) return refused(what, path, "is a symbolic link to something that is not a folder");
    } else if (!S_ISDIR(st.st_mode)) {
      return refused(what, path, std::string("exists and is ") + fileKind(st.st_mode) + ", not a folder");
    }
  }
  const fs::path lexical = lexicalAbsolute(path);
  const fs::path r = resolve(path);
  State& s = state();
  std::lock_guard<std::mutex> lock(s.mutex);
  if (const fs::path* in = inputHolding(s, r)) return refuseInsideInput(*in, r, what + " " + path);
  for (const Output& o : s.outputs)
    if (o.folder ? (within(r, o.resolved) || within(o.resolved, r)) : within(o.resolved, r))
      return refused(what, path, "overlaps " + o.resolved.string() + ", the output of " + o.what + "; give each its own place");
  s.outputs.push_back({lexical, r, true, what});
  return fs::path(path);
}

Status checkWrite(const fs::path& path) {
  State& s = state();
  {
    std::lock_guard<std::mutex> lock(s.mutex);
    if (!s.active) return Status::ok();
  }
  const fs::path lexical = lexicalAbsolute(path);
  const fs::path r = resolve(path);
  std::vector<fs::path> below;  // folders between a claimed output folder and the file
  {
    std::lock_guard<std::mutex> lock(s.mutex);
    if (const fs::path* in = inputHolding(s, r)) return refuseInsideInput(*in, r, path.string());
    for (const Output& o : s.outputs) {
      if (!o.folder || !within(lexical, o.lexical)) continue;
      fs::path p = o.lexical;
      auto it = lexical.begin();
      for (auto oi = o.lexical.begin(); oi != o.lexical.end(); ++oi) ++it;
      for (; it != lexical.end(); ++it) {
        p /= *it;
        if (p != lexical) below.push_back(p);
      }
      break;
    }
  }
  // A folder the run made inside its output folder is never a link to elsewhere.
  for (const fs::path& p : below) {
    struct stat st {};
    if (::lstat(p.c_str(), &st) == 0 && S_ISLNK(st.st_mode))
      return invalidArgument(path.string() + ": " + p.string() +
                             " is a symbolic link inside the output folder; not followed (remove it)");
  }
  return Status::ok();
}

Status checkFileName(std::string_view name, const std::string& what) {
  auto bad = [&](const std::string& why) { return invalidArgument(what + ": " + why); };
  if (name.empty()) return bad("is empty");
  if (name.size() > 64) return bad("is " + std::to_string(name.size()) + " characters long; at most 64");
  if (name.front() == '.') return bad("starts with '.'; a name becomes a file name and may not");
  for (char c : name) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' ||
                    c == '-' || c == '_';
    if (!ok)
      return bad("holds a character other than letters, digits, '.', '-' and '_' (it becomes a file name: no "
                 "'/', spaces or control characters)");
  }
  return Status::ok();
}

}  // namespace blurmatch::output_guard

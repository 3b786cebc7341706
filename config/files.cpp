#include "config/files.h"

#include <fcntl.h>
#include <png.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <csetjmp>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <memory>
#include <random>
#include <vector>

#include "config/limits.h"
#include "config/atomic_append.h"
#include "config/output_guard.h"

namespace blurmatch {
namespace fs = std::filesystem;

namespace {

std::string errnoText() { return std::strerror(errno); }

fs::path temporaryBeside(const fs::path& path) {
  static thread_local std::mt19937_64 rng(std::random_device{}());
  // The pid keeps a forked child (which inherits the generator's state) from
  // picking its parent's next name.
  char suffix[48];
  std::snprintf(suffix, sizeof(suffix), ".tmp%d-%08llx", static_cast<int>(::getpid()),
                static_cast<unsigned long long>(rng() & 0xffffffffULL));
  fs::path tmp = path;
  tmp += suffix;
  return tmp;
}

// Closes, fsyncs and renames `tmp` to `path`; removes `tmp` on any failure.
Status commitTemporary(int fd, const fs::path& tmp, const fs::path& path, Durability durability) {
  if (durability == Durability::kSync && ::fsync(fd) != 0) {
    Status s = ioError(path.string() + ": fsync failed: " + errnoText());
    ::close(fd);
    ::unlink(tmp.c_str());
    return s;
  }
  if (::close(fd) != 0) {
    Status s = ioError(path.string() + ": close failed: " + errnoText());
    ::unlink(tmp.c_str());
    return s;
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    Status s = ioError(path.string() + ": rename failed: " + errnoText());
    ::unlink(tmp.c_str());
    return s;
  }
  if (durability == Durability::kSync) {
    // The rename itself survives a power cut only once the folder is synced.
    fs::path parent = path.parent_path().empty() ? fs::path(".") : path.parent_path();
    int dirFd = ::open(parent.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (dirFd >= 0) {
      int rc = ::fsync(dirFd);
      ::close(dirFd);
      if (rc != 0) return ioError(parent.string() + ": fsync of the folder failed: " + errnoText());
    }
  }
  return Status::ok();
}

Status writeAll(int fd, const void* data, size_t size, const fs::path& path) {
  const char* p = static_cast<const char*>(data);
  while (size > 0) {
    ssize_t n = ::write(fd, p, size);
    if (n < 0) {
      if (errno == EINTR) continue;
      return ioError(path.string() + ": write failed: " + errnoText());
    }
    p += n;
    size -= static_cast<size_t>(n);
  }
  return Status::ok();
}

struct PngMemoryWriter {
  std::vector<unsigned char> bytes;
};

void pngWriteToVector(png_structp png, png_bytep data, png_size_t length) {
  auto* w = static_cast<PngMemoryWriter*>(png_get_io_ptr(png));
  try {
    w->bytes.insert(w->bytes.end(), data, data + length);
  } catch (const std::bad_alloc&) {
    png_error(png, "out of memory");  // no C++ exception through libpng's C frames: its longjmp instead
  }
}
void pngFlushNothing(png_structp) {}

struct PngError {
  std::string message;
};
void pngErrorHandler(png_structp png, png_const_charp msg) {
  auto* err = static_cast<PngError*>(png_get_error_ptr(png));
  if (err) err->message = msg ? msg : "unknown libpng error";
  png_longjmp(png, 1);
}
void pngWarningHandler(png_structp, png_const_charp) {}

struct FileCloser {
  void operator()(FILE* f) const {
    if (f) std::fclose(f);
  }
};

}  // namespace

namespace {

// The temporaries being written, for the signal handler that removes them: a
// fixed table (no allocation in the handler), each slot free (0), being filled
// (2) or holding a path (1).
constexpr int kTemporarySlots = 64;
struct TemporarySlot {
  std::atomic<int> state{0};
  char path[4096];
};
TemporarySlot gTemporaries[kTemporarySlots];

}  // namespace

// (Outside the unnamed namespace: AtomicAppendFile::Impl holds one.)
namespace files_detail {

class TemporaryRegistration {
 public:
  explicit TemporaryRegistration(const fs::path& tmp) {
    const std::string& p = tmp.native();
    if (p.size() >= sizeof(TemporarySlot::path)) return;
    for (int i = 0; i < kTemporarySlots; ++i) {
      int expected = 0;
      if (gTemporaries[i].state.compare_exchange_strong(expected, 2)) {
        std::memcpy(gTemporaries[i].path, p.c_str(), p.size() + 1);
        gTemporaries[i].state.store(1);
        slot_ = i;
        return;
      }
    }
  }
  ~TemporaryRegistration() {
    if (slot_ >= 0) gTemporaries[slot_].state.store(0);
  }
  TemporaryRegistration(const TemporaryRegistration&) = delete;
  TemporaryRegistration& operator=(const TemporaryRegistration&) = delete;

 private:
  int slot_ = -1;
};

}  // namespace files_detail

namespace {

using files_detail::TemporaryRegistration;

extern "C" void removeTemporariesAndDie(int sig) {
  for (TemporarySlot& t : gTemporaries)
    if (t.state.load() == 1) ::unlink(t.path);
  // SA_RESETHAND put the default action back: the signal ends the process as it would have.
  ::raise(sig);
}

// Only a regular file is replaced: never a device (as root, renaming over
// /dev/null would replace the system's), a FIFO, a folder or a symbolic link.
Status checkReplaceable(const fs::path& path) {
  struct stat st {};
  if (::lstat(path.c_str(), &st) != 0) return Status::ok();  // nothing there yet
  if (S_ISREG(st.st_mode)) return Status::ok();
  const std::string kind = S_ISLNK(st.st_mode) ? "a symbolic link (not followed: name the file itself)"
                                               : output_guard::fileKind(st.st_mode);
  return invalidArgument(path.string() + ": exists and is " + kind + "; only a regular file is replaced" +
                         (path.string().rfind("/dev/", 0) == 0 || path.string().rfind("/proc/", 0) == 0
                              ? " (give - for standard output)"
                              : ""));
}

}  // namespace

namespace {

bool isCharacterDevice(const fs::path& path) {
  struct stat st {};
  return ::lstat(path.c_str(), &st) == 0 && S_ISCHR(st.st_mode);
}

// A character device (/dev/null, a terminal) is written in place, never
// replaced: what `> /dev/null` does, checked to the last byte (/dev/full fails).
Status writeToDevice(const fs::path& path, std::string_view contents) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CLOEXEC | O_NOFOLLOW | O_NOCTTY);
  if (fd < 0) return ioError(path.string() + ": cannot open the device: " + errnoText());
  Status s = writeAll(fd, contents.data(), contents.size(), path);
  if (::close(fd) != 0 && s.isOk()) s = ioError(path.string() + ": close failed: " + errnoText());
  return s;
}

}  // namespace

struct AtomicAppendFile::Impl {
  enum class Kind { kTemporary, kDevice, kStdout } kind = Kind::kTemporary;
  fs::path path, tmp;
  Durability durability = Durability::kSync;
  int fd = -1;
  std::unique_ptr<files_detail::TemporaryRegistration> registration;
  Status failed = Status::ok();
  bool committed = false;

  // After a failure: the descriptor closed and the temporary gone.
  void abandon() {
    if (fd >= 0 && kind != Kind::kStdout) ::close(fd);
    fd = -1;
    if (kind == Kind::kTemporary && !tmp.empty()) ::unlink(tmp.c_str());
    registration.reset();
  }
};

AtomicAppendFile::AtomicAppendFile(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

AtomicAppendFile::~AtomicAppendFile() {
  if (impl_ && !impl_->committed) impl_->abandon();
}

Expected<std::unique_ptr<AtomicAppendFile>> AtomicAppendFile::open(const fs::path& path, Durability durability) {
  auto impl = std::make_unique<Impl>();
  impl->path = path;
  impl->durability = durability;
  if (path == "-") {
    impl->kind = Impl::Kind::kStdout;
    impl->fd = STDOUT_FILENO;
    std::cout.flush();
    std::fflush(stdout);
    if (!std::cout) return ioError("standard output: an earlier write failed (closed, or the disk is full)");
  } else {
    BM_RETURN_IF_ERROR(output_guard::checkWrite(path));
    if (isCharacterDevice(path)) {
      impl->kind = Impl::Kind::kDevice;
      impl->fd = ::open(path.c_str(), O_WRONLY | O_CLOEXEC | O_NOFOLLOW | O_NOCTTY);
      if (impl->fd < 0) return ioError(path.string() + ": cannot open the device: " + errnoText());
    } else {
      BM_RETURN_IF_ERROR(checkReplaceable(path));
      impl->tmp = temporaryBeside(path);
      impl->registration = std::make_unique<files_detail::TemporaryRegistration>(impl->tmp);
      impl->fd = ::open(impl->tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC | O_NOFOLLOW, 0644);
      if (impl->fd < 0) return ioError(path.string() + ": cannot create: " + errnoText());
    }
  }
  return std::unique_ptr<AtomicAppendFile>(new AtomicAppendFile(std::move(impl)));
}

Status AtomicAppendFile::append(std::string_view text) {
  Impl& m = *impl_;
  if (!m.failed.isOk()) return m.failed;
  if (m.committed) return internalError(m.path.string() + ": appended to after it was committed");
  const fs::path& name = m.kind == Impl::Kind::kStdout ? fs::path("standard output") : m.path;
  if (Status s = writeAll(m.fd, text.data(), text.size(), name); !s.isOk()) {
    m.failed = s;
    m.abandon();
    return s;
  }
  return Status::ok();
}

Status AtomicAppendFile::commit() {
  Impl& m = *impl_;
  if (!m.failed.isOk()) return m.failed;
  if (m.committed) return Status::ok();
  m.committed = true;
  Status s = Status::ok();
  switch (m.kind) {
    case Impl::Kind::kStdout:
      break;
    case Impl::Kind::kDevice:
      if (::close(m.fd) != 0) s = ioError(m.path.string() + ": close failed: " + errnoText());
      break;
    case Impl::Kind::kTemporary:
      s = commitTemporary(m.fd, m.tmp, m.path, m.durability);  // removes the temporary if it fails
      break;
  }
  m.fd = -1;
  m.registration.reset();
  if (!s.isOk()) m.failed = s;
  return s;
}

Status checkWritable(const fs::path& path) {
  BM_RETURN_IF_ERROR(output_guard::checkWrite(path));
  return checkReplaceable(path);
}

void installTemporaryCleanup(int onlySignal) {
  struct sigaction sa {};
  sa.sa_handler = removeTemporariesAndDie;
  sa.sa_flags = SA_RESETHAND | SA_NODEFER;
  sigemptyset(&sa.sa_mask);
  for (int sig : {SIGINT, SIGTERM, SIGHUP, SIGQUIT, SIGXFSZ}) {
    if (onlySignal != 0 && sig != onlySignal) continue;
    // A signal the caller ignores stays ignored (nohup's SIGHUP; SIGXFSZ ignored, so that a
    // write past the file size limit fails with EFBIG and is reported as a full disk is).
    struct sigaction old {};
    if (::sigaction(sig, nullptr, &old) == 0 && old.sa_handler == SIG_IGN) continue;
    ::sigaction(sig, &sa, nullptr);
  }
}

Status writeStdout(std::string_view contents) {
  std::cout.flush();
  std::fflush(stdout);
  if (!std::cout) return ioError("standard output: an earlier write failed (closed, or the disk is full)");
  return writeAll(STDOUT_FILENO, contents.data(), contents.size(), "standard output");
}

Status writeFileAtomic(const fs::path& path, std::string_view contents, Durability durability) {
  BM_RETURN_IF_ERROR(output_guard::checkWrite(path));
  if (isCharacterDevice(path)) return writeToDevice(path, contents);
  BM_RETURN_IF_ERROR(checkReplaceable(path));
  fs::path tmp = temporaryBeside(path);
  TemporaryRegistration registration(tmp);
  int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC | O_NOFOLLOW, 0644);
  if (fd < 0) return ioError(path.string() + ": cannot create: " + errnoText());
  if (Status s = writeAll(fd, contents.data(), contents.size(), path); !s) {
    ::close(fd);
    ::unlink(tmp.c_str());
    return s;
  }
  return commitTemporary(fd, tmp, path, durability);
}

namespace {

// Opens `path` for reading without blocking (a FIFO would block a plain open) and
// refuses anything but a regular file. Returns the descriptor and the file's size.
Expected<std::pair<int, int64_t>> openRegular(const fs::path& path) {
  int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK | O_NOCTTY);
  if (fd < 0) {
    if (errno == ENOENT) return notFound(path.string() + ": no such file");
    if (errno == ENXIO) return invalidArgument(path.string() + ": not a regular file (a FIFO or socket)");
    return ioError(path.string() + ": cannot open for reading: " + errnoText());
  }
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    Status s = ioError(path.string() + ": cannot stat: " + errnoText());
    ::close(fd);
    return s;
  }
  if (!S_ISREG(st.st_mode)) {
    ::close(fd);
    return invalidArgument(path.string() + ": not a regular file (" + output_guard::fileKind(st.st_mode) + ")");
  }
  // Regular files never block; reads go on normally.
  ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) & ~O_NONBLOCK);
  return std::make_pair(fd, static_cast<int64_t>(st.st_size));
}

std::string describeBytes(uint64_t bytes) {
  char text[48];
  if (bytes >= (uint64_t(1) << 20))
    std::snprintf(text, sizeof(text), "%.1f MiB", double(bytes) / double(uint64_t(1) << 20));
  else
    std::snprintf(text, sizeof(text), "%llu bytes", static_cast<unsigned long long>(bytes));
  return text;
}

}  // namespace

Expected<std::string> readFile(const fs::path& path, size_t maxBytes) {
  output_guard::addInput(path);
  BM_ASSIGN_OR_RETURN(auto opened, openRegular(path));
  const int fd = opened.first;
  auto tooLarge = [&](uint64_t size) {
    return invalidArgument(path.string() + ": " + (size > maxBytes ? "is " + describeBytes(size) : "grew while read") +
                           "; the limit for this kind of file is " + describeBytes(maxBytes) +
                           " (docs/input-limits.md)");
  };
  if (static_cast<uint64_t>(opened.second) > maxBytes) {
    ::close(fd);
    return tooLarge(static_cast<uint64_t>(opened.second));
  }
  std::string contents;
  contents.reserve(static_cast<size_t>(opened.second));
  char buffer[65536];
  while (true) {
    ssize_t n = ::read(fd, buffer, sizeof(buffer));
    if (n < 0) {
      if (errno == EINTR) continue;
      Status s = ioError(path.string() + ": read failed: " + errnoText());
      ::close(fd);
      return s;
    }
    if (n == 0) break;
    if (contents.size() + static_cast<size_t>(n) > maxBytes) {
      ::close(fd);
      return tooLarge(contents.size() + static_cast<size_t>(n));
    }
    contents.append(buffer, static_cast<size_t>(n));
  }
  ::close(fd);
  return contents;
}

Expected<fs::path> resolveInside(const fs::path& root, std::string_view relative, const std::string& what) {
  if (relative.empty()) return invalidArgument(what + ": empty path");
  if (relative.find('\0') != std::string_view::npos)
    return invalidArgument(what + ": the path contains a NUL byte");
  const fs::path rel{std::string(relative)};
  if (rel.is_absolute() || relative.front() == '/')
    return invalidArgument(what + ": \"" + std::string(relative) +
                           "\" is an absolute path; paths in a session are relative to its folder");
  for (const auto& part : rel)
    if (part == "..")
      return invalidArgument(what + ": \"" + std::string(relative) +
                             "\" leaves the session folder (\"..\"); paths in a session stay inside it");
  fs::path full = root / rel;
  std::error_code ec;
  // Nothing there at all (not even a dangling link): the caller's open says so.
  if (!fs::exists(fs::symlink_status(full, ec))) return full;
  const fs::path realRoot = fs::weakly_canonical(root, ec);
  if (ec) return ioError(root.string() + ": cannot resolve: " + ec.message());
  const fs::path real = fs::weakly_canonical(full, ec);
  if (ec) return ioError(full.string() + ": cannot resolve: " + ec.message());
  auto r = realRoot.begin(), p = real.begin();
  for (; r != realRoot.end() && !r->empty(); ++r, ++p)
    if (p == real.end() || *p != *r)
      return invalidArgument(what + ": \"" + std::string(relative) + "\" is a link to " + real.string() +
                             ", outside the session folder; paths in a session stay inside it");
  return full;
}

Expected<PngInfo> readPngInfo(const fs::path& path) {
  BM_ASSIGN_OR_RETURN(auto opened, openRegular(path));
  std::unique_ptr<FILE, FileCloser> f(::fdopen(opened.first, "rb"));
  if (!f) {
    ::close(opened.first);
    return ioError(path.string() + ": cannot open: " + errnoText());
  }
  if (static_cast<uint64_t>(opened.second) > limits::kPngBytes)
    return invalidArgument(path.string() + ": is " + describeBytes(static_cast<uint64_t>(opened.second)) +
                           "; the limit for a frame's PNG is " + describeBytes(limits::kPngBytes));
  unsigned char header[33];
  size_t n = std::fread(header, 1, sizeof(header), f.get());
  static const unsigned char kSig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (n < sizeof(header) || std::memcmp(header, kSig, 8) != 0 || std::memcmp(header + 12, "IHDR", 4) != 0)
    return invalidArgument(path.string() + ": not a PNG file");
  auto be32 = [&](int off) {
    return (uint32_t(header[off]) << 24) | (uint32_t(header[off + 1]) << 16) | (uint32_t(header[off + 2]) << 8) |
           uint32_t(header[off + 3]);
  };
  const uint32_t width = be32(16), height = be32(20);
  if (width == 0 || height == 0 || width > uint32_t(limits::kMaxImageSide) || height > uint32_t(limits::kMaxImageSide) ||
      int64_t(width) * int64_t(height) > limits::kMaxImagePixels)
    return invalidArgument(path.string() + ": the PNG header says " + std::to_string(width) + "x" +
                           std::to_string(height) + "; frames are 1 to " + std::to_string(limits::kMaxImageSide) +
                           " pixels a side and at most " + std::to_string(limits::kMaxImagePixels >> 20) +
                           " Mpx (docs/input-limits.md)");
  PngInfo info;
  info.width = static_cast<int>(width);
  info.height = static_cast<int>(height);
  info.bitDepth = header[24];
  switch (header[25]) {
    case 0: info.channels = 1; break;
    case 2: info.channels = 3; break;
    case 3: info.channels = 3; break;  // palette, expands to RGB
    case 4: info.channels = 2; break;
    case 6: info.channels = 4; break;
    default: return invalidArgument(path.string() + ": PNG colour type " + std::to_string(header[25]) + " is invalid");
  }
  return info;
}

namespace {
Expected<cv::Mat> readPngDecoded(const fs::path& path, bool colour);
}  // namespace

Expected<cv::Mat> readPngGray(const fs::path& path) { return readPngDecoded(path, false); }
Expected<cv::Mat> readPngBgr(const fs::path& path) { return readPngDecoded(path, true); }

namespace {
// Grey (CV_8UC1 / CV_16UC1) or 8-bit RGB read as BGR (CV_8UC3).
Expected<cv::Mat> readPngDecoded(const fs::path& path, bool colour) {
  BM_ASSIGN_OR_RETURN(PngInfo info, readPngInfo(path));
  if (!colour && info.channels != 1)
    return invalidArgument(path.string() + ": PNG has " + std::to_string(info.channels) +
                           " channels; frames must be grayscale");
  if (colour && (info.channels != 3 || info.bitDepth != 8))
    return invalidArgument(path.string() + ": PNG has " + std::to_string(info.channels) + " channels of " +
                           std::to_string(info.bitDepth) + " bits; an RGB8 frame is 3 channels of 8 bits");
  BM_ASSIGN_OR_RETURN(auto opened, openRegular(path));
  std::unique_ptr<FILE, FileCloser> f(::fdopen(opened.first, "rb"));
  if (!f) {
    ::close(opened.first);
    return ioError(path.string() + ": cannot open: " + errnoText());
  }

  PngError err;
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &err, pngErrorHandler, pngWarningHandler);
  if (!png) return internalError("png_create_read_struct failed");
  png_infop pinfo = png_create_info_struct(png);
  cv::Mat image;
  std::vector<png_bytep> rows;
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_read_struct(&png, &pinfo, nullptr);
    return invalidArgument(path.string() + ": corrupt PNG: " + err.message);
  }
  png_init_io(png, f.get());
  png_set_user_limits(png, static_cast<png_uint_32>(limits::kMaxImageSide), static_cast<png_uint_32>(limits::kMaxImageSide));
  png_read_info(png, pinfo);
  if (png_get_image_width(png, pinfo) != static_cast<png_uint_32>(info.width) ||
      png_get_image_height(png, pinfo) != static_cast<png_uint_32>(info.height)) {
    png_destroy_read_struct(&png, &pinfo, nullptr);
    return invalidArgument(path.string() + ": the PNG changed while it was read");
  }
  int depth = png_get_bit_depth(png, pinfo);
  const int colourType = png_get_color_type(png, pinfo);
  if (colour ? colourType != PNG_COLOR_TYPE_RGB || depth != 8 : colourType != PNG_COLOR_TYPE_GRAY) {
    png_destroy_read_struct(&png, &pinfo, nullptr);
    return invalidArgument(path.string() + (colour ? ": not an 8-bit RGB PNG (a palette or other colour type)"
                                                   : ": the PNG changed while it was read"));
  }
  if (depth < 8) png_set_expand_gray_1_2_4_to_8(png);
  if (depth == 16) png_set_swap(png);  // to host (little-endian) order
  if (colour) png_set_bgr(png);
  png_read_update_info(png, pinfo);
  try {
    image.create(info.height, info.width, colour ? CV_8UC3 : depth == 16 ? CV_16UC1 : CV_8UC1);
    rows.resize(static_cast<size_t>(info.height));
  } catch (...) {
    png_destroy_read_struct(&png, &pinfo, nullptr);
    throw;  // the caller names the frame (SessionReader::loadImage)
  }
  for (int y = 0; y < info.height; ++y) rows[static_cast<size_t>(y)] = image.ptr<png_byte>(y);
  png_read_image(png, rows.data());
  png_read_end(png, nullptr);
  png_destroy_read_struct(&png, &pinfo, nullptr);
  return image;
}
}  // namespace

namespace {

// CV_8UC1, CV_16UC1 (grey) or CV_8UC3 (BGR), checked by the callers.
Status writePng(const fs::path& path, const cv::Mat& image, const PngWriteOptions& options) {
  PngMemoryWriter writer;
  writer.bytes.reserve(image.total() * image.elemSize() / 2 + 1024);
  PngError err;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &err, pngErrorHandler, pngWarningHandler);
  if (!png) return internalError("png_create_write_struct failed");
  png_infop pinfo = png_create_info_struct(png);
  std::vector<png_bytep> rows;
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &pinfo);
    return ioError(path.string() + ": PNG encoding failed: " + err.message);
  }
  png_set_write_fn(png, &writer, pngWriteToVector, pngFlushNothing);
  int depth = image.depth() == CV_16U ? 16 : 8;
  const bool colour = image.channels() == 3;
  png_set_IHDR(png, pinfo, static_cast<png_uint_32>(image.cols), static_cast<png_uint_32>(image.rows), depth,
               colour ? PNG_COLOR_TYPE_RGB : PNG_COLOR_TYPE_GRAY, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_set_compression_level(png, options.compressionLevel);
  if (options.compressionLevel <= 2) png_set_filter(png, 0, PNG_FILTER_SUB);
  if (options.dotsPerInch > 0) {
    auto ppm = static_cast<png_uint_32>(options.dotsPerInch / 0.0254 + 0.5);
    png_set_pHYs(png, pinfo, ppm, ppm, PNG_RESOLUTION_METER);
  }
  png_write_info(png, pinfo);
  if (depth == 16) png_set_swap(png);
  if (colour) png_set_bgr(png);
  try {
    rows.resize(static_cast<size_t>(image.rows));
  } catch (...) {
    png_destroy_write_struct(&png, &pinfo);
    throw;
  }
  for (int y = 0; y < image.rows; ++y) rows[static_cast<size_t>(y)] = const_cast<png_bytep>(image.ptr<png_byte>(y));
  png_write_image(png, rows.data());
  png_write_end(png, pinfo);
  png_destroy_write_struct(&png, &pinfo);
  return writeFileAtomic(path, std::string_view(reinterpret_cast<const char*>(writer.bytes.data()), writer.bytes.size()),
                         options.durability);
}

}  // namespace

Status writePngGray(const fs::path& path, const cv::Mat& image, const PngWriteOptions& options) {
  if (image.empty() || (image.type() != CV_8UC1 && image.type() != CV_16UC1))
    return invalidArgument(path.string() + ": only 8-bit or 16-bit single-channel images are written as PNG");
  return writePng(path, image, options);
}

Status writePngBgr(const fs::path& path, const cv::Mat& image, const PngWriteOptions& options) {
  if (image.empty() || image.type() != CV_8UC3)
    return invalidArgument(path.string() + ": a colour PNG is written from an 8-bit BGR image");
  return writePng(path, image, options);
}

}  // namespace blurmatch

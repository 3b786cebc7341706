// Shared by the libFuzzer harnesses: one scratch folder per process, where an
// input is written as the file a reader expects (the readers take paths: the
// harness goes through the same open, size and type checks a user's file does).
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

namespace blurmatch::fuzz {

inline const std::filesystem::path& scratch() {
  static const std::filesystem::path dir = [] {
    const char* base = std::getenv("TMPDIR");
    std::filesystem::path d = std::filesystem::path(base && *base ? base : "/tmp") /
                              ("blurmatch-fuzz-" + std::to_string(::getpid()));
    std::filesystem::create_directories(d / "frames");
    return d;
  }();
  return dir;
}

inline void writeBytes(const std::filesystem::path& path, std::string_view bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

inline std::string_view asText(const uint8_t* data, size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

}  // namespace blurmatch::fuzz

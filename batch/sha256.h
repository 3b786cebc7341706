// SHA-256 (FIPS 180-4): the content hash a batch item's inputs are known by.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>

namespace blurmatch::batch {

class Sha256 {
 public:
  Sha256();
  void update(std::string_view bytes);
  // The digest as 64 lowercase hex digits; the object is spent afterwards.
  std::string hexDigest();

 private:
  void block(const uint8_t* p);
  std::array<uint32_t, 8> h_;
  std::array<uint8_t, 64> buf_{};
  size_t used_ = 0;
  uint64_t bytes_ = 0;
};

std::string sha256Hex(std::string_view bytes);

}  // namespace blurmatch::batch

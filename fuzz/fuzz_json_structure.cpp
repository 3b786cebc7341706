// Structure-aware fuzzing of the strict JSON parser (config/strict_parse.h): the
// input is not the JSON text but a program that builds it, so that every input is
// (nearly) JSON and the fuzzer spends its time on shapes rather than on syntax:
// containers deep, wide and empty, many members, keys given twice, numbers beyond
// a double, long strings, every line end and a byte order mark. The text is then
// parsed by parseJsonStrict and by nlohmann's own parser, and the two must agree:
// where the strict parser reads a value it is nlohmann's; where it refuses, it says
// why in one of the words it has, and refuses only what nlohmann cannot read or
// what it must refuse (a key twice, nesting, memory). A disagreement aborts.
#include <cstdlib>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "config/strict_parse.h"
#include "fuzz/fuzz_support.h"

namespace {

constexpr size_t kMaxText = 4 << 10;  // the built text, at most (wide runs stop there): fast runs

class Builder {
 public:
  Builder(const uint8_t* data, size_t size) : data_(data), size_(size) {}

  std::string build() {
    while (pos_ < size_ && out_.size() < kMaxText) step(next());
    while (!open_.empty()) close();
    if (out_.empty() || !hasValue_) out_ += "null";
    return out_;
  }

 private:
  struct Open {
    bool object = false;
    int members = 0;
    std::string lastKey;
  };

  uint8_t next() { return pos_ < size_ ? data_[pos_++] : 0; }

  // Where a value may go: a comma and, in an object, a key before it.
  bool beginValue(bool duplicateKey = false) {
    if (open_.empty()) {
      if (hasValue_) return false;  // one value at the top
      hasValue_ = true;
      return true;
    }
    Open& o = open_.back();
    if (o.members++ > 0) out_ += ',';
    if (o.object) {
      std::string key = duplicateKey && !o.lastKey.empty() ? o.lastKey : "k" + std::to_string(keys_++);
      out_ += '"' + key + "\":";
      o.lastKey = key;
    }
    return true;
  }
  void close() {
    out_ += open_.back().object ? '}' : ']';
    open_.pop_back();
  }
  void openContainer(bool object, bool duplicateKey = false) {
    if (!beginValue(duplicateKey)) return;
    out_ += object ? '{' : '[';
    open_.push_back({object, 0, {}});
  }
  void scalar(const std::string& text, bool duplicateKey = false) {
    if (beginValue(duplicateKey)) out_ += text;
  }
  std::string number() {
    switch (next() % 6) {
      case 0: return std::to_string(int(next()) - 128);
      case 1: return std::to_string(next()) + "." + std::to_string(next()) + "e" + std::to_string(int(next() % 64) - 32);
      case 2: return "1e" + std::to_string(300 + next());  // beyond a double from 1e309
      case 3: return "-" + std::to_string(uint64_t(next()) << 56);
      case 4: return "18446744073709551615";
      default: return "0";
    }
  }
  std::string string() {
    std::string s = "\"";
    const int n = next() % 24;
    for (int i = 0; i < n; ++i) {
      const uint8_t c = next();
      if (c == '"' || c == '\\') s += "\\\"";
      else if (c < 0x20) s += "\\n";
      else s += char(c);  // bytes above 0x7f: UTF-8 or not
    }
    return s + '"';
  }
  void step(uint8_t op) {
    switch (op % 14) {
      case 0: openContainer(false); break;
      case 1: openContainer(true); break;
      case 2:
        if (!open_.empty()) close();
        break;
      case 3:
      case 4: {  // a wide run of empty containers
        const size_t n = (size_t(next()) + 1) * (size_t(next() % 16) + 1) * 4;
        for (size_t i = 0; i < n && out_.size() < kMaxText; ++i) scalar(op % 14 == 3 ? "{}" : "[]");
        break;
      }
      case 5: scalar(number()); break;
      case 6: scalar(string()); break;
      case 7: {  // deep: arrays and objects nested, closed again
        const int depth = next() % 100;
        const uint8_t kinds = next();
        for (int i = 0; i < depth; ++i) openContainer((kinds >> (i % 8)) & 1);
        for (int i = 0; i < depth && !open_.empty(); ++i) close();
        break;
      }
      case 8: scalar(std::to_string(next()), /*duplicateKey=*/true); break;
      case 9: scalar(next() % 3 == 0 ? "true" : next() % 2 ? "false" : "null"); break;
      case 10: {  // a wide run of numbers or of one-member objects
        const size_t n = (size_t(next()) + 1) * 16;
        const bool objects = next() & 1;
        for (size_t i = 0; i < n && out_.size() < kMaxText; ++i) scalar(objects ? "{\"a\":1}" : "7");
        break;
      }
      case 11: {  // whitespace: every line end
        static const char* const kSpace[] = {"\n", "\r\n", "\r", " ", "\t"};
        out_ += kSpace[next() % 5];
        break;
      }
      case 12: scalar("\"" + std::string((size_t(next()) + 1) * 16, 'x') + "\""); break;
      default:
        if (out_.empty()) out_ += "\xEF\xBB\xBF";  // a byte order mark, only at the start
        else scalar(number());
        break;
    }
  }

  const uint8_t* data_;
  size_t size_;
  size_t pos_ = 0;
  std::string out_;
  std::vector<Open> open_;
  bool hasValue_ = false;
  int keys_ = 0;
};

bool contains(const std::string& text, const char* word) { return text.find(word) != std::string::npos; }

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using nlohmann::json;
  const std::string text = Builder(data, size).build();
  auto strict = blurmatch::parseJsonStrict(text, "fuzz.json");
  json reference;
  bool referenceReads = true;
  try {
    reference = json::parse(text);
  } catch (const json::exception&) {
    referenceReads = false;
  }
  if (strict) {
    if (!referenceReads || *strict != reference) std::abort();  // read what nlohmann does not, or differently
    return 0;
  }
  const std::string why = strict.status().message();
  if (why.rfind("fuzz.json: ", 0) != 0) std::abort();  // every message names the file
  const bool known = contains(why, ": not JSON: ") || contains(why, "appears twice in one object") ||
                     contains(why, "nested deeper than") || contains(why, "is outside a double's range") ||
                     contains(why, "would take more than");
  if (!known) std::abort();
  // Refused for its syntax: nlohmann cannot read it either.
  if (contains(why, ": not JSON: ") && referenceReads) std::abort();
  return 0;
}

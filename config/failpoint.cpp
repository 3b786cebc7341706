#include "config/failpoint.h"

#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <iostream>
#include <new>
#include <stdexcept>
#include <string>
#include <deque>

namespace blurmatch {
namespace {

struct Point {
  std::string site;
  int64_t nth = 0;  // 0: every call
  bool badAlloc = true;
  std::atomic<int64_t> calls{0};
};

std::deque<Point>* parsePoints(const char* text) {
  auto* points = new std::deque<Point>();  // lives as long as the process (a deque: atomics do not move)
  std::string spec(text);
  size_t start = 0;
  while (start <= spec.size()) {
    const size_t end = std::min(spec.find(';', start), spec.size());
    std::string item = spec.substr(start, end - start);
    start = end + 1;
    if (item.empty()) continue;
    Point& p = points->emplace_back();
    if (const size_t eq = item.find('='); eq != std::string::npos) {
      const std::string kind = item.substr(eq + 1);
      item.resize(eq);
      if (kind == "error") {
        p.badAlloc = false;
      } else if (kind != "bad_alloc") {
        std::cerr << "blurmatch: BLURMATCH_FAILPOINTS: unknown kind '" << kind << "' (bad_alloc or error)\n";
        std::exit(2);
      }
    }
    if (const size_t at = item.find('@'); at != std::string::npos) {
      char* rest = nullptr;
      p.nth = std::strtoll(item.c_str() + at + 1, &rest, 10);
      if (p.nth < 1 || *rest != '\0') {
        std::cerr << "blurmatch: BLURMATCH_FAILPOINTS: '" << item << "': the count after @ is a number from 1\n";
        std::exit(2);
      }
      item.resize(at);
    }
    p.site = item;
  }
  return points;
}

std::deque<Point>* points() {
  static std::deque<Point>* const table = [] {
    const char* text = std::getenv("BLURMATCH_FAILPOINTS");
    return text && *text ? parsePoints(text) : nullptr;
  }();
  return table;
}

}  // namespace

void failpoint(std::string_view site) {
  std::deque<Point>* table = points();
  if (!table) return;
  for (Point& p : *table) {
    if (p.site != site) continue;
    const int64_t call = p.calls.fetch_add(1, std::memory_order_relaxed) + 1;
    if (p.nth != 0 && call != p.nth) continue;
    if (p.badAlloc) throw std::bad_alloc();
    throw std::runtime_error("failure injected at " + std::string(site) + " (BLURMATCH_FAILPOINTS)");
  }
}

}  // namespace blurmatch

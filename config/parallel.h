// The one way blurmatch spreads work over threads: each
// index once, on up to `threads` threads of which the caller is one, returning
// when all are done. Used by the session fit (frames, and blocks of a frame's
// pixels), the diagnosis (estimates, residual analysis), `estimate --jobs` and
// hw_sim's renders.
//
//   parallelFor(frames.size(), threads, [&](size_t i) { fit(frames[i]); });
//   parallelFor(n, threads, work, [&](size_t finished) { progress(finished, n); });
//
// Indices are taken in increasing order as threads free up (the work is
// balanced, not split in fixed shares); f must be safe to call concurrently
// for different indices. An exception thrown by f (std::bad_alloc, an OpenCV
// error) never ends the program: no index is started after it, the threads are
// joined, and the first one is rethrown on the caller, where the verb turns it
// into a Status (callers that want a value per index catch inside f, as
// statusFromExceptions in config/status.h does).
#pragma once

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <exception>
#include <mutex>
#include <system_error>
#include <thread>
#include <vector>

namespace blurmatch {

// `onCaller(finished)` is called on the calling thread after each index it
// completes, with the number completed by all threads so far (progress lines
// are drawn from one thread).
template <typename F, typename P>
void parallelFor(size_t n, int threads, F&& f, P&& onCaller) {
  std::atomic<size_t> next{0}, finished{0};
  std::atomic<bool> failed{false};
  std::exception_ptr first;
  std::mutex firstMutex;
  auto work = [&](bool caller) {
    try {
      for (size_t i; !failed && (i = next++) < n;) {
        f(i);
        const size_t done = ++finished;
        if (caller) onCaller(done);
      }
    } catch (...) {
      std::lock_guard<std::mutex> lock(firstMutex);
      if (!first) first = std::current_exception();
      failed = true;
    }
  };
  const size_t helpers = static_cast<size_t>(std::max(1, threads)) - 1;
  std::vector<std::thread> pool;
  pool.reserve(std::min(helpers, n));
  for (size_t t = 0; t < helpers && t + 1 < n; ++t) {
    // A thread the system will not create (its limit on threads or memory) is
    // one helper fewer: the caller and the helpers made do the work.
    try {
      pool.emplace_back(work, false);
    } catch (const std::system_error&) {
      break;
    }
  }
  work(true);
  for (auto& t : pool) t.join();
  if (first) std::rethrow_exception(first);
}

template <typename F>
void parallelFor(size_t n, int threads, F&& f) {
  parallelFor(n, threads, std::forward<F>(f), [](size_t) {});
}

}  // namespace blurmatch

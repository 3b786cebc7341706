// Fault injection for tests: makes a named point of the code throw, so that a
// test can prove the exception is turned into a Status where it arises (issue
// 20, item 3) instead of ending the verb. After FreeBSD's fail(9) and TiKV's
// fail-rs, reduced to what the tests need.
//
//   BLURMATCH_FAILPOINTS="estimate.frame@3"              the 3rd call throws std::bad_alloc
//   BLURMATCH_FAILPOINTS="session.load_image=error"      every call throws a std::runtime_error
//   BLURMATCH_FAILPOINTS="a@2=bad_alloc;b=error"         several, separated by ';'
//
// A site is `area.what`, e.g. `session.load_image`; `@N` counts the calls of
// that site in this process from 1 (with several threads, which frame is the
// N-th is the scheduler's choice: tests that need one frame use --jobs 1).
// Kinds: bad_alloc (the default, as a failed allocation anywhere would throw)
// and error (a std::runtime_error, as OpenCV, nlohmann and yaml-cpp throw).
//
// Without the variable, failpoint() is one test of a static pointer. The sites are
// listed in docs/input-limits.md ("Exceptions where they arise").
#pragma once

#include <string_view>

namespace blurmatch {

// Throws if BLURMATCH_FAILPOINTS (read once, at the first call) names `site`
// for this call; returns otherwise.
void failpoint(std::string_view site);

}  // namespace blurmatch

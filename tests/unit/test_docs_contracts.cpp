// docs/marker.md and docs/session-format.md are the project's copies of the
// contracts shared with outside tools; where the workplace's copy of those contracts
// lies beside the checkout (a clone alone does not carry it), every line of the
// shared text stands in the project's copy, so the copy cannot drift.
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

void expectEveryLineCopied(const std::string& name) {
  const auto shared = test::sharedDir() / "specs" / name;
  if (!std::ifstream(shared)) GTEST_SKIP() << shared << " is not beside this checkout";
  const std::string copy = test::readText(test::sourceDir() / "docs" / name);
  ASSERT_FALSE(copy.empty()) << "docs/" << name;
  std::istringstream lines(test::readText(shared));
  int n = 0;
  for (std::string line; std::getline(lines, line);) {
    ++n;
    if (line.empty()) continue;
    // The one reference that names the file beside it points at the project's copy.
    if (line.find("marker.md beside this file") != std::string::npos) {
      EXPECT_NE(copy.find("follows `docs/marker.md`"), std::string::npos);
      continue;
    }
    EXPECT_NE(copy.find(line), std::string::npos) << name << " line " << n << " is not in docs/" << name << ": " << line;
  }
}

TEST(DocsContracts, TheMarkerPageCopiesTheSharedContract) { expectEveryLineCopied("marker.md"); }
TEST(DocsContracts, TheSessionFormatPageCopiesTheSharedContract) { expectEveryLineCopied("session-format.md"); }

}  // namespace
}  // namespace blurmatch

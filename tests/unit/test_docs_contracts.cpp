// docs/marker.md, docs/session-format.md and docs/effects.md are the project's
// copies of the contracts shared with outside tools; where the workplace's copy
// of those contracts lies beside the checkout (a clone alone does not carry it),
// the shared text stands in the project's copy, so the copy cannot drift: every
// line of it (marker, session format), or every paragraph and every table cell
// (effects: the copy adds to the contract's tables, a column and words).
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "tests/support/markdown_tables.h"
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

// Every paragraph of the shared page in the copy (wrapped as it may be, the
// title aside); every row of its tables in the copy's table of the same
// section, each cell within the copy's cell of the same row and column (rows
// matched by their first cell, backticks aside).
void expectEveryParagraphAndCellCopied(const std::string& name) {
  const auto shared = test::sharedDir() / "specs" / name;
  if (!std::ifstream(shared)) GTEST_SKIP() << shared << " is not beside this checkout";
  const std::string sharedText = test::readText(shared);
  const std::string copy = test::readText(test::sourceDir() / "docs" / name);
  ASSERT_FALSE(copy.empty()) << "docs/" << name;
  std::string copyParagraphs;
  for (const auto& p : test::markdownParagraphs(copy)) copyParagraphs += p + "\n";
  for (const auto& p : test::markdownParagraphs(sharedText)) {
    if (p.rfind("# ", 0) == 0) continue;  // the title
    EXPECT_NE(copyParagraphs.find(p), std::string::npos) << name << ": a paragraph is not in docs/" << name << ": " << p;
  }
  const auto copyTables = test::markdownTables(copy);
  for (const auto& st : test::markdownTables(sharedText)) {
    const test::MarkdownTable* ct = nullptr;
    for (const auto& t : copyTables)
      if (t.section == st.section) ct = &t;
    ASSERT_NE(ct, nullptr) << name << ": no table under \"## " << st.section << "\" in docs/" << name;
    for (const auto& row : st.rows) {
      ASSERT_FALSE(row.empty());
      const std::string key = test::withoutBackticks(row[0]);
      const std::vector<std::string>* match = nullptr;
      for (const auto& r : ct->rows)
        if (!r.empty() && test::withoutBackticks(r[0]) == key) match = &r;
      ASSERT_NE(match, nullptr) << name << ": row \"" << key << "\" of \"" << st.section << "\" is not in docs/" << name;
      for (size_t c = 1; c < st.header.size() && c < row.size(); ++c) {
        ASSERT_GE(ct->column(st.header[c]), 0) << name << ": docs/" << name << " lacks the column \"" << st.header[c]
                                               << "\" under \"" << st.section << "\"";
        EXPECT_NE(ct->cell(*match, st.header[c]).find(row[c]), std::string::npos)
            << name << ": " << key << ", " << st.header[c] << ": \"" << row[c] << "\" is not in docs/" << name
            << "'s cell \"" << ct->cell(*match, st.header[c]) << "\"";
      }
    }
  }
}

TEST(DocsContracts, TheMarkerPageCopiesTheSharedContract) { expectEveryLineCopied("marker.md"); }
TEST(DocsContracts, TheSessionFormatPageCopiesTheSharedContract) { expectEveryLineCopied("session-format.md"); }
TEST(DocsContracts, TheEffectsPageCopiesTheSharedContract) { expectEveryParagraphAndCellCopied("effects.md"); }

}  // namespace
}  // namespace blurmatch

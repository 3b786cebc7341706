// Reading a Markdown page the way the docs tests compare it: its tables (cell
// by cell, under the "## " section they sit in) and its paragraphs (whitespace
// made single spaces, so a paragraph wrapped differently is the same text).
#pragma once

#include <cctype>
#include <sstream>
#include <string>
#include <vector>

namespace blurmatch::test {

struct MarkdownTable {
  std::string section;  // the "## " heading above the table ("" before the first)
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;  // each as many cells as the header, or as the line had

  // The column named `name`, or -1.
  int column(const std::string& name) const {
    for (size_t i = 0; i < header.size(); ++i)
      if (header[i] == name) return static_cast<int>(i);
    return -1;
  }
  // The cell of `row` in the column `name`; "" when either is absent.
  std::string cell(const std::vector<std::string>& row, const std::string& name) const {
    const int c = column(name);
    return c >= 0 && static_cast<size_t>(c) < row.size() ? row[static_cast<size_t>(c)] : std::string();
  }
};

inline std::string trimmed(const std::string& s) {
  size_t a = 0, b = s.size();
  while (a < b && std::isspace(static_cast<unsigned char>(s[a]))) ++a;
  while (b > a && std::isspace(static_cast<unsigned char>(s[b - 1]))) --b;
  return s.substr(a, b - a);
}

inline std::string withoutBackticks(std::string s) {
  std::string out;
  for (char c : s)
    if (c != '`') out += c;
  return out;
}

// "| a | b |" -> {"a", "b"}.
inline std::vector<std::string> tableCells(const std::string& line) {
  std::vector<std::string> cells;
  std::string t = trimmed(line);
  if (!t.empty() && t.front() == '|') t.erase(0, 1);
  if (!t.empty() && t.back() == '|') t.pop_back();
  std::stringstream s(t);
  for (std::string c; std::getline(s, c, '|');) cells.push_back(trimmed(c));
  return cells;
}

inline bool isTableLine(const std::string& line) {
  const std::string t = trimmed(line);
  return !t.empty() && t.front() == '|';
}

inline std::vector<MarkdownTable> markdownTables(const std::string& text) {
  std::vector<MarkdownTable> out;
  std::istringstream lines(text);
  std::string section;
  bool inTable = false;
  for (std::string line; std::getline(lines, line);) {
    if (line.rfind("## ", 0) == 0) section = trimmed(line.substr(3));
    if (!isTableLine(line)) {
      inTable = false;
      continue;
    }
    if (!inTable) {
      out.push_back({section, tableCells(line), {}});
      inTable = true;
      continue;
    }
    const auto cells = tableCells(line);
    if (!cells.empty() && cells[0].rfind("---", 0) == 0) continue;  // the separator row
    out.back().rows.push_back(cells);
  }
  return out;
}

// The paragraphs outside tables and code, headings included, each on one line.
inline std::vector<std::string> markdownParagraphs(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream lines(text);
  std::string current;
  bool code = false;
  auto flush = [&] {
    if (!current.empty()) out.push_back(current);
    current.clear();
  };
  for (std::string line; std::getline(lines, line);) {
    if (trimmed(line).rfind("```", 0) == 0) {
      code = !code;
      flush();
      continue;
    }
    if (code || isTableLine(line) || trimmed(line).empty()) {
      flush();
      continue;
    }
    std::istringstream words(line);
    for (std::string w; words >> w;) current += (current.empty() ? "" : " ") + w;
    if (line.rfind("#", 0) == 0) flush();
  }
  flush();
  return out;
}

// `text` with every run of white space made one space.
inline std::string oneLine(const std::string& text) {
  std::istringstream words(text);
  std::string out;
  for (std::string w; words >> w;) out += (out.empty() ? "" : " ") + w;
  return out;
}

}  // namespace blurmatch::test

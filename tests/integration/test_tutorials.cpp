// The tutorials' commands as written: every fenced ```sh block of
// docs/tutorial-model-loop.md is run, in order, in a fresh folder where
// `config/` is the repository's (the commands are written to run from the
// repository's root); only `blurmatch` is replaced by the built executable.
// The scenes every tutorial names are shipped in config/scenes/.
#include <filesystem>
#include <iostream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

namespace fs = std::filesystem;
using test::TempDir;

// The lines of every ```sh block, in order (blank lines and comments dropped).
std::vector<std::string> shellCommands(const fs::path& markdown) {
  std::istringstream in(test::readText(markdown));
  std::vector<std::string> out;
  bool inSh = false;
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("```", 0) == 0) {
      inSh = !inSh && line == "```sh";
      continue;
    }
    if (!inSh) continue;
    const size_t first = line.find_first_not_of(" \t");
    if (first == std::string::npos || line[first] == '#') continue;
    out.push_back(line.substr(first));
  }
  return out;
}

// `blurmatch ...` with the built executable in its place (the build path is the
// one thing substituted).
std::string withBuiltBinary(const std::string& command) {
  const std::string word = "blurmatch ";
  if (command.rfind(word, 0) != 0) return command;
  return std::string("'") + BLURMATCH_BINARY + "' " + command.substr(word.size());
}

TEST(Tutorials, TheModelLoopRunsAsWritten) {
  const auto commands = shellCommands(test::sourceDir() / "docs" / "tutorial-model-loop.md");
  ASSERT_GE(commands.size(), 7u) << "the tutorial's steps are ```sh blocks";
  TempDir dir("blurmatch-tutorial");
  fs::create_directory_symlink(test::sourceDir() / "config", dir / "config");
  std::vector<test::CommandResult> results;
  for (const auto& command : commands) {
    ASSERT_EQ(command.rfind("blurmatch ", 0), 0u) << "every step is a blurmatch command: " << command;
    const auto r = test::runProgram({"sh", "-c", "cd '" + dir.path().string() + "' && " + withBuiltBinary(command)});
    std::cout << "$ " << command << "\n" << r.out << r.err;
    ASSERT_EQ(r.exitCode, 0) << command << "\n" << r.err;
    results.push_back(r);
  }
  // What the tutorial's text says of each step.
  auto output = [&](const std::string& prefix) -> std::string {
    for (size_t i = 0; i < commands.size(); ++i)
      if (commands[i].rfind(prefix, 0) == 0 && commands[i].size() >= prefix.size()) {
        if (commands[i] == prefix || commands[i][prefix.size()] == ' ') return results[i].out + results[i].err;
      }
    ADD_FAILURE() << "no step " << prefix;
    return "";
  };
  EXPECT_NE(output("blurmatch diagnose S").find("verdict: missing effect response_curve; residuals unexplained"),
            std::string::npos);
  EXPECT_NE(output("blurmatch diagnose S --effects +response_curve").find("verdict: missing effect vignetting"),
            std::string::npos);
  const std::string saved = output("blurmatch diagnose S --effects +response_curve,+vignetting --save-model camera.yaml");
  EXPECT_NE(saved.find("camera model written to camera.yaml"), std::string::npos) << saved;
  EXPECT_NE(saved.find("next: blurmatch estimate S --model camera.yaml"), std::string::npos) << saved;
  EXPECT_NE(output("blurmatch config check camera.yaml").find("camera.yaml: valid (camera model of a 640x480 8-bit Mono8"),
            std::string::npos);
  EXPECT_NE(output("blurmatch estimate S --model camera.yaml").find("against truth.jsonl (4 frames)"), std::string::npos);
  EXPECT_TRUE(fs::exists(dir / "S2" / "truth.jsonl"));
}

// Every `--scene FILE` of a tutorial's commands is in the repository.
TEST(Tutorials, EverySceneATutorialNamesIsShipped) {
  const std::regex scene("--scene ([^ ]+)");
  int named = 0;
  for (const char* page : {"tutorial-model-loop.md", "tutorial-add-an-effect.md"}) {
    for (const auto& command : shellCommands(test::sourceDir() / "docs" / page)) {
      for (std::sregex_iterator it(command.begin(), command.end(), scene), end; it != end; ++it) {
        ++named;
        EXPECT_TRUE(fs::is_regular_file(test::sourceDir() / (*it)[1].str())) << page << ": " << command;
        EXPECT_EQ((*it)[1].str().rfind("config/scenes/", 0), 0u) << page << ": " << command;
      }
    }
  }
  EXPECT_GE(named, 3);
}

}  // namespace
}  // namespace blurmatch

// The command line as a user meets it: help for every verb, exit codes.
#include <gtest/gtest.h>

#include <regex>
#include <string>
#include <vector>

#include "tests/support/test_support.h"

namespace blurmatch {
namespace {
using test::runBlurmatch;

std::vector<std::string> listedVerbs() {
  auto r = runBlurmatch({"--help"});
  std::vector<std::string> verbs;
  bool inList = false;
  std::istringstream in(r.out);
  std::string line;
  std::regex verbLine(R"(^  ([a-z][a-z-]*) {2,}\S)");
  while (std::getline(in, line)) {
    if (line.rfind("Subcommands:", 0) == 0) inList = true;
    std::smatch m;
    if (inList && std::regex_search(line, m, verbLine)) verbs.push_back(m[1]);
  }
  return verbs;
}

TEST(Cli, TopLevelHelpListsVerbsAndExitCodes) {
  auto r = runBlurmatch({"--help"});
  EXPECT_EQ(r.exitCode, 0);
  EXPECT_NE(r.out.find("Exit codes"), std::string::npos);
  EXPECT_GE(listedVerbs().size(), 2u) << r.out;
}

TEST(Cli, EveryVerbHasHelp) {
  for (const auto& verb : listedVerbs()) {
    auto r = runBlurmatch({verb, "--help"});
    EXPECT_EQ(r.exitCode, 0) << verb;
    EXPECT_NE(r.out.find("Usage: blurmatch " + verb), std::string::npos) << verb << ":\n" << r.out;
  }
}

TEST(Cli, NoVerbOrUnknownVerbOrOptionIsUsageError) {
  EXPECT_EQ(runBlurmatch({}).exitCode, 2);
  EXPECT_EQ(runBlurmatch({"frobnicate"}).exitCode, 2);
  EXPECT_EQ(runBlurmatch({"doctor", "--no-such-option"}).exitCode, 2);
}

TEST(Cli, DoctorReportsWithoutFailing) {
  auto r = runBlurmatch({"doctor", "--json"});
  EXPECT_EQ(r.exitCode, 0) << r.err;
  EXPECT_NE(r.out.find("\"aravis\""), std::string::npos) << r.out;
}

TEST(Cli, CamerasListsTheInProcessFake) {
  auto r = runBlurmatch({"cameras", "--fake"});
  EXPECT_EQ(r.exitCode, 0) << r.err;
  EXPECT_NE(r.out.find("Fake"), std::string::npos) << r.out;
}

}  // namespace
}  // namespace blurmatch

// The command line as a user meets it: help for every verb, exit codes.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <regex>
#include <fstream>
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
  // The socket buffers against what a stream asks for, as this machine has them.
  auto j = nlohmann::json::parse(r.out);
  std::ifstream in("/proc/sys/net/core/rmem_max");
  long long rmemMax = 0;
  ASSERT_TRUE(in >> rmemMax);
  EXPECT_EQ(j["network"]["rmem_max"], rmemMax);
  EXPECT_EQ(j["network"]["stream_asks"], 8 << 20);
  auto text = runBlurmatch({"doctor"});
  EXPECT_NE(text.out.find(rmemMax < (8 << 20) ? "below the 8388608 a stream asks for" : "enough for a stream's 8388608"),
            std::string::npos)
      << text.out;
}

TEST(Cli, CamerasListsTheInProcessFake) {
  auto r = runBlurmatch({"cameras", "--fake"});
  EXPECT_EQ(r.exitCode, 0) << r.err;
  EXPECT_NE(r.out.find("Fake"), std::string::npos) << r.out;
}

}  // namespace
}  // namespace blurmatch

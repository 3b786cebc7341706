// The `blurmatch <verb>` front end: each verb is one file in apps/ with one
// registration line, so adding a verb touches nothing else.
//
//   class InfoVerb : public Verb { ... };
//   BLURMATCH_REGISTER_VERB(InfoVerb)   // inside the same namespace as the class
//
// Verbs are thin: parse options, call a library, print. Exit codes:
// 0 success, 1 the work failed, 2 bad usage or bad input.
#pragma once

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include <CLI/CLI.hpp>

#include "config/status.h"

namespace blurmatch::app {

inline constexpr int kExitOk = 0;
inline constexpr int kExitFailed = 1;
inline constexpr int kExitUsage = 2;
// capture and run: the session is complete and valid, but a frame or a trigger
// was lost (missing, incomplete, dropped, timeout): the last line says how many.
inline constexpr int kExitLosses = 3;

class Verb {
 public:
  virtual ~Verb() = default;
  // The word after `blurmatch`.
  virtual std::string name() const = 0;
  // One line for `blurmatch --help`.
  virtual std::string summary() const = 0;
  // Where it is listed in `blurmatch --help` (lower first).
  virtual int order() const { return 100; }
  // Adds the verb's options and a longer description to its subcommand.
  virtual void configure(CLI::App& command) = 0;
  // Runs after a successful parse; returns the process exit code.
  virtual int run() = 0;
};

using VerbFactory = std::unique_ptr<Verb> (*)();

bool registerVerb(VerbFactory factory);
std::vector<std::unique_ptr<Verb>> makeAllVerbs();

// Text that may quote a file's content, safe for a terminal: each line escaped by
// validators::escapeForTerminal (control characters and escape sequences shown as
// \xNN), the lines kept apart. reportError and printWarnings print through it.
std::string forTerminal(const std::string& message);

// Prints "blurmatch <verb>: error: <message>" to stderr and returns the status's exit code.
int reportError(std::string_view verb, const Status& status);

// The outputs a verb was asked for, claimed before its work begins
// (config/output_guard.h: never on or inside an input of the run, never two on
// one path, never a device or a link; "-" for a file is standard output).
// An empty path is no output and always fine. `option` names it ("--json").
Status claimOutputFile(const std::string& path, const std::string& option);
Status claimOutputFolder(const std::string& path, const std::string& option);
// Writes an output file atomically, or `text` to standard output for "-",
// checked to the last byte (a closed stdout or a full disk is an error).
Status writeOutput(const std::string& path, std::string_view text);

// Runs `blurmatch ARGS...` in this process (ARGS without the program name) and
// returns its exit code: verbs that chain other verbs (demo) call the same code
// a user's command line would.
int runCommandLine(const std::vector<std::string>& args);

// Prints each warning as "blurmatch <verb>: warning: <text>" to stderr (a
// session reader's warnings(): a cut last line, a bad frames.jsonl line, a
// session marked incomplete).
void printWarnings(std::string_view verb, const std::vector<std::string>& warnings);

// True when stderr is a terminal (progress lines are only drawn there).
bool stderrIsTty();

// "100", "0.1", "8000": the shortest text that reads back as the same number.
std::string formatNumber(double v);

// `--plugin FILE.so` (repeatable): a user's own effect built against this
// blurmatch (estimation/model/plugin.h, docs/tutorial-add-an-effect.md).
void addPluginOption(CLI::App& command, std::vector<std::string>& plugins);
// Loads each before the verb reads anything that may name its effect (a
// camera model, a scene, --effects); the first failure, naming the file.
Status loadPlugins(const std::vector<std::string>& plugins);

}  // namespace blurmatch::app

#define BLURMATCH_REGISTER_VERB(Class)                                                   \
  namespace {                                                                            \
  const bool kRegistered##Class = ::blurmatch::app::registerVerb(                        \
      []() -> std::unique_ptr<::blurmatch::app::Verb> { return std::make_unique<Class>(); }); \
  }

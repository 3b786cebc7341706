// blurmatch: blur-aware marker estimation for GigE camera rigs.
#include <algorithm>
#include <cstdio>
#include <iomanip>
#include <iostream>
#include <mutex>
#include <sstream>
#include <fcntl.h>
#include <system_error>
#include <unistd.h>

#include <cerrno>

#include <opencv2/core.hpp>

#include "apps/verb.h"
#include "config/config_text.h"
#include "config/files.h"
#include "config/output_guard.h"
#include "config/log.h"
#include "config/memory.h"
#include "config/validators.h"
#include "estimation/model/plugin.h"
#include "estimation/third_party_logging.h"

namespace blurmatch::app {
namespace {
std::vector<VerbFactory>& registry() {
  static std::vector<VerbFactory> factories;
  return factories;
}
}  // namespace

bool registerVerb(VerbFactory factory) {
  registry().push_back(factory);
  return true;
}

std::vector<std::unique_ptr<Verb>> makeAllVerbs() {
  std::vector<std::unique_ptr<Verb>> verbs;
  for (VerbFactory f : registry()) verbs.push_back(f());
  std::stable_sort(verbs.begin(), verbs.end(), [](const auto& a, const auto& b) {
    return a->order() != b->order() ? a->order() < b->order() : a->name() < b->name();
  });
  return verbs;
}

// A message may quote a file's content (a path, a name, a value): every line of it
// is escaped for the terminal (config/validators.h), the lines kept apart.
std::string forTerminal(const std::string& message) {
  std::string out;
  size_t from = 0;
  while (true) {
    const size_t end = message.find('\n', from);
    out += validators::escapeForTerminal(std::string_view(message).substr(from, end == std::string::npos ? end : end - from));
    if (end == std::string::npos) break;
    out += '\n';
    from = end + 1;
  }
  return out;
}

int reportError(std::string_view verb, const Status& status) {
  std::cerr << "blurmatch " << verb << ": error: " << forTerminal(status.message()) << "\n";
  return status.exitCode();
}

void printWarnings(std::string_view verb, const std::vector<std::string>& warnings) {
  for (const std::string& w : warnings) std::cerr << "blurmatch " << verb << ": warning: " << forTerminal(w) << "\n";
}

bool stderrIsTty() { return ::isatty(STDERR_FILENO) == 1; }

void addPluginOption(CLI::App& command, std::vector<std::string>& plugins) {
  command.add_option("--plugin", plugins,
                     "A user's own effect, built as a shared library against this blurmatch (FILE.so; repeatable; "
                     "docs/tutorial-add-an-effect.md)");
}

Status loadPlugins(const std::vector<std::string>& plugins) {
  for (const auto& p : plugins) BM_RETURN_IF_ERROR(estimation::model::loadEffectPlugin(p));
  return Status::ok();
}

Status claimOutputFile(const std::string& path, const std::string& option) {
  if (path.empty()) return Status::ok();
  return output_guard::claimFile(path, option).status();
}

Status claimOutputFolder(const std::string& path, const std::string& option) {
  return output_guard::claimFolder(path, option).status();
}

Status writeOutput(const std::string& path, std::string_view text) {
  if (path == "-") return writeStdout(text);
  return writeFileAtomic(path, text);
}

std::string formatNumber(double v) {
  std::ostringstream out;
  out << std::setprecision(12) << v;
  return out.str();
}

}  // namespace blurmatch::app

namespace blurmatch::app {

int runCommandLine(const std::vector<std::string>& args) {
  CLI::App app{
      "blurmatch: measures a camera's defocus and motion blur from a printed marker in each\n"
      "frame, and the marker's pose free of blur bias, for fixed lab rigs with GigE cameras.\n"
      "Logging: BLURMATCH_LOG=info (or e.g. \"warn,Sim:debug\"); levels trace debug info warn error.",
      "blurmatch"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("blurmatch 0.1.0"));
  app.footer("Run `blurmatch <verb> --help` for a verb's options.\n"
             "Exit codes: 0 success, 1 the work failed, 2 bad usage or bad input, 3 (capture, run) the\n"
             "session is complete but lost frames or triggers (its last line says how many).");

  auto verbs = makeAllVerbs();
  Verb* chosen = nullptr;
  for (auto& verb : verbs) {
    CLI::App* sub = app.add_subcommand(verb->name(), verb->summary());
    verb->configure(*sub);
    // A verb's long description (set in configure) is shown below its options;
    // the one-line summary stays in `blurmatch --help`'s list.
    if (std::string longText = sub->get_description(); longText != verb->summary()) {
      sub->description(verb->summary());
      sub->footer("\n" + longText);
    }
    Verb* raw = verb.get();
    sub->callback([&chosen, raw] { chosen = raw; });
  }

  // The first word that is not an option must be a verb: name it, with the closest
  // one ("A subcommand is required" says nothing of what was typed).
  if (!args.empty() && !args.front().empty() && args.front()[0] != '-') {
    std::vector<std::string> names;
    for (const auto& verb : verbs) names.push_back(verb->name());
    if (std::find(names.begin(), names.end(), args.front()) == names.end()) {
      std::string message = "unknown verb '" + args.front() + "'";
      if (auto near = config_detail::closestMatch(args.front(), names)) message += "; did you mean '" + *near + "'?";
      std::cerr << "blurmatch: error: " << message << " (blurmatch --help lists them)\n";
      return kExitUsage;
    }
  }
  try {
    std::vector<std::string> reversed(args.rbegin(), args.rend());  // CLI11 takes them last first
    app.parse(reversed);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return kExitUsage;
  }
  if (!chosen) return kExitUsage;
  // The last guard: each reader turns library exceptions into a Status naming its
  // input; whatever still escapes a verb ends here with a message, never in abort().
  const std::string verb = chosen->name();
  try {
    output_guard::Run run;  // every output of the verb checked against its inputs
    int rc = chosen->run();
    // Whatever went to standard output must have got there (a closed stdout, `> /dev/full`).
    std::cout.flush();
    if (std::fflush(stdout) != 0 || std::ferror(stdout) || !std::cout) {
      std::clearerr(stdout);
      std::cout.clear();
      const int reported = reportError(verb, ioError("standard output: write failed (closed, or the disk is full)"));
      return rc == kExitOk ? reported : rc;
    }
    return rc;
  } catch (const std::bad_alloc&) {
    return reportError(verb, internalError("out of memory"));
  } catch (const cv::Exception& e) {
    return reportError(verb, internalError("OpenCV: " + e.msg));
  } catch (const std::system_error& e) {
    if (e.code() == std::errc::resource_unavailable_try_again)
      return reportError(verb, Status(StatusCode::kIoError,
                                      std::string("the system refused to create a thread (") + e.what() +
                                          "): its limit on threads (ulimit -u) or memory is reached; "
                                          "try again with fewer running, or --jobs 1 where the verb has it"));
    return reportError(verb, internalError(std::string("internal error: ") + e.what()));
  } catch (const std::exception& e) {
    return reportError(verb, internalError(std::string("internal error: ") + e.what()));
  }
}

}  // namespace blurmatch::app

int main(int argc, char** argv) {
  blurmatch::keepFreedMemoryForReuse();  // frame buffers reused, not faulted in at every frame
  blurmatch::estimation::routeThirdPartyLogging();  // Ceres' glog lines into BLURMATCH_LOG, none raw on stderr
  // A standard stream closed by the caller (`>&-`) gets a descriptor that refuses
  // writes: otherwise the next file opened would take its number, and what is
  // meant for stdout would land in that file. Writes then fail and are reported.
  for (int fd = 0; fd <= 2; ++fd)
    if (::fcntl(fd, F_GETFD) == -1 && errno == EBADF) {
      const int null = ::open("/dev/null", O_RDONLY | O_CLOEXEC);
      if (null >= 0 && null != fd) {
        ::dup2(null, fd);
        ::close(null);
      }
    }
  blurmatch::installTemporaryCleanup();  // a signal leaves no half-written temporary behind
  std::vector<std::string> args(argv + 1, argv + argc);
  return blurmatch::app::runCommandLine(args);
}

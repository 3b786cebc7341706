#include "apps/stop_signal.h"

#include <atomic>
#include <csignal>

#include "config/files.h"

namespace blurmatch::app {
namespace {

std::atomic<bool> gStopRequested{false};
std::atomic<bool> gSecondSigintKills{true};

void onStopSignal(int sig) {
  gStopRequested = true;
  // A second Ctrl-C ends the process, removing the temporaries of writes in progress.
  if (sig == SIGINT && gSecondSigintKills) installTemporaryCleanup(SIGINT);
}

}  // namespace

void installStopSignals(bool secondSigintKills) {
  gSecondSigintKills = secondSigintKills;
  struct sigaction sa {};
  sa.sa_handler = onStopSignal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

bool stopRequested() { return gStopRequested.load(); }

}  // namespace blurmatch::app

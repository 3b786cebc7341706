#include "apps/stop_signal.h"

#include <atomic>
#include <csignal>

namespace blurmatch::app {
namespace {

std::atomic<bool> gStopRequested{false};
std::atomic<bool> gSecondSigintKills{true};

void onStopSignal(int sig) {
  gStopRequested = true;
  if (sig == SIGINT && gSecondSigintKills) std::signal(SIGINT, SIG_DFL);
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

// Ctrl-C (SIGINT) and SIGTERM as a stop request that long-running verbs poll,
// so that they end with everything recorded on disk.
#pragma once

namespace blurmatch::app {

// Installs the handlers. With `secondSigintKills`, the first Ctrl-C asks to
// stop and a second one kills the process (the default action).
void installStopSignals(bool secondSigintKills = true);

// True once SIGINT or SIGTERM arrived after installStopSignals.
bool stopRequested();

}  // namespace blurmatch::app

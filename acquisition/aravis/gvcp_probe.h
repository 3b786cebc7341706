// A fast "is the camera still there" check for GigE Vision: one GVCP READREG of
// the bootstrap Version register sent from a socket of our own, with a short
// timeout. Aravis' own register reads retry for ~2.5 s and its control-lost
// signal comes after ~7 s; a capture must report a lost camera within 2 s.
// Reads are allowed from any host by the GigE Vision standard, so this does not
// disturb the controlling connection.
#pragma once

#include <string>

namespace blurmatch::acquisition::aravis {

// True if the camera at `ipv4` (dotted quad) answers a READREG within
// `timeoutMs`, trying `tries` times. False if it does not or the socket fails.
bool gvcpAnswers(const std::string& ipv4, int timeoutMs, int tries);

}  // namespace blurmatch::acquisition::aravis

// Ceres logs through glog, which writes to stderr before it is initialised
// ("WARNING: Logging before InitGoogleLogging() ...") and to files in /tmp after.
// routeThirdPartyLogging() initialises glog once, with no files and nothing on
// stderr, and passes every message to the project's logging (category Fit): a
// Ceres INFO or WARNING at debug, an ERROR (such as a covariance the estimator
// expects to be rank deficient, then reports as unknown) at info, FATAL at error.
#pragma once

namespace blurmatch::estimation {

// Idempotent and thread-safe; call before the first fit (main does).
void routeThirdPartyLogging();

}  // namespace blurmatch::estimation

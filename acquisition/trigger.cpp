#include "acquisition/trigger.h"

#include <algorithm>

namespace blurmatch::acquisition {

// Defined in acquisition/gpio/gpiod_trigger.cpp and acquisition/sim/sim_trigger.cpp.
Expected<std::unique_ptr<TriggerBackend>> createGpiodTrigger(const TriggerOptions& options);
Expected<std::unique_ptr<TriggerBackend>> createSimTrigger(const TriggerOptions& options);

StrobeBatch TriggerBackend::takeStrobeBatch() {
  StrobeBatch b;
  b.pulses = takeStrobes();
  for (const StrobePulse& p : b.pulses) b.completeThroughNs = std::max(b.completeThroughNs, p.startNs);
  return b;
}

Expected<std::unique_ptr<TriggerBackend>> createTrigger(const TriggerOptions& options) {
  if (options.backend == "gpiod") return createGpiodTrigger(options);
  if (options.backend == "sim") return createSimTrigger(options);
  return invalidArgument("trigger backend \"" + options.backend + "\" is not known (gpiod, sim)");
}

}  // namespace blurmatch::acquisition

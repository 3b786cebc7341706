// main() of the Google Benchmark benches: the process as blurmatch runs it
// (config/memory.h: freed memory kept for reuse), then Google Benchmark's own main.
#include <benchmark/benchmark.h>

#include "config/memory.h"
#include "estimation/third_party_logging.h"

int main(int argc, char** argv) {
  blurmatch::estimation::routeThirdPartyLogging();  // Ceres' glog lines through BLURMATCH_LOG
  blurmatch::keepFreedMemoryForReuse();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}

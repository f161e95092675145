#pragma once
// CLOCK_MONOTONIC in seconds: the one clock the acquisition code paces, times out and measures
// lateness with.

#include <time.h>

namespace rapid::daq {

inline double monotonicS() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

}  // namespace rapid::daq

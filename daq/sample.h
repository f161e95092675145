#pragma once
// One row of a trial: what the 100 Hz loop reads, and the duty it then writes.

#include <cstdint>

namespace rapid::daq {

/// One tick of the acquisition loop. Sensor values are sampled at `time_s`, just before `duty`
/// is written; `duty` is then held until the next tick (zero-order hold). So the current and
/// speed of row k answer to the duty of row k-1.
struct Sample {
  double time_s = 0.0;
  double duty = 0.0;                ///< signed PWM duty in [-1, 1] written at time_s
  double supply_v = 0.0;            ///< measured supply voltage (V)
  double current_a = 0.0;           ///< motor current (A), positive for positive rotation
  std::int64_t encoder_counts = 0;  ///< quadrature count of the disc shaft, 4*CPR per turn
};

}  // namespace rapid::daq

#pragma once
// A recorded trial played back through the Backend interface: read() returns the recorded rows,
// write() checks the duty the session writes against the recorded one. Virtual time by default;
// the session paces it at the recorded rate when asked (`rapid replay --realtime`).

#include <cstddef>
#include <string>

#include "daq/backend.h"
#include "daq/trial.h"

namespace rapid::daq {

class ReplayBackend final : public Backend {
 public:
  /// `source` names the recording in messages. Tolerance: |written − recorded| allowed (0 =
  /// bit-identical; the session writes recorded duties, so 0 is the default).
  ReplayBackend(Trial trial, std::string source, double duty_tolerance = 0.0);

  [[nodiscard]] DeviceCapabilities capabilities() const override;
  void configure(const AcquisitionConfig& config) override;
  void start() override;
  [[nodiscard]] Sample read() override;
  /// @throws DeviceError "<source>: row N (line L): duty written X, recorded Y".
  void write(double duty) override;
  void stop() override {}
  void describe(TrialMetadata& metadata) const override;

  [[nodiscard]] const Trial& trial() const { return trial_; }

 private:
  Trial trial_;
  std::string source_;
  double duty_tolerance_;
  std::size_t row_ = 0;
  bool started_ = false;
  bool read_pending_ = false;
};

}  // namespace rapid::daq

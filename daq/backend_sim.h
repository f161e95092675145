#pragma once
// The simulated bench as a backend: daq/bench_model.h's plant with its sensors, in virtual time.
// The default backend, so the whole job runs without hardware.

#include <cstdint>
#include <optional>
#include <string>

#include "daq/backend.h"
#include "daq/bench_model.h"

namespace rapid::daq {

struct SimBackendOptions {
  BenchPlantParameters plant;
  std::uint64_t seed = 1;   ///< noise generator seed (recorded as `sim_seed`)
  std::string source;       ///< e.g. the motor file the plant was built from
  std::string description;  ///< e.g. the motor model
};

class SimBackend final : public Backend {
 public:
  /// @throws std::invalid_argument for invalid plant parameters.
  explicit SimBackend(SimBackendOptions options);

  [[nodiscard]] DeviceCapabilities capabilities() const override;
  void configure(const AcquisitionConfig& config) override;
  void start() override;
  [[nodiscard]] Sample read() override;
  void write(double duty) override;
  void stop() override;
  void describe(TrialMetadata& metadata) const override;

  /// The plant, for tests (truth). Null before start().
  [[nodiscard]] const BenchPlant* plant() const { return plant_ ? &*plant_ : nullptr; }

 private:
  SimBackendOptions options_;
  double period_s_ = 0.01;
  bool configured_ = false;
  std::optional<BenchPlant> plant_;
  std::uint64_t tick_ = 0;
};

}  // namespace rapid::daq

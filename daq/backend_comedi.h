#pragma once
// The comedi backend (libcomedi, /dev/comediN): analog inputs for the Hall current sensor and the
// supply divider, a counter in quadrature x4 for the encoder, PWM duty on a PWM subdevice or an
// NI counter pulse generator with the TB6612FNG direction/standby lines on digital outputs,
// as the channel map (daq/channel_map.h) names them.
//
// Pacing is software (the session's absolute-time clock_nanosleep); the board's own hardware-
// paced command is not used (every read is a comedi_data_read instruction).
// Conversion raw → volts is comedi_to_phys with the board's range table (linear; boards with
// software calibration files are not calibrated further). Volts → physical with the sensor
// constants of the channel map:  I = sign·(V − V_zero)/0.185 V/A,  V_S = 1.5·V_ADC.
// V_zero is measured with the bridge off at every start().
//
// libcomedi is reached only through the ComediApi function table (daq/comedi_api.h), so tests
// run this code against a fake device.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "daq/backend.h"
#include "daq/channel_map.h"

struct comedi_t_struct;

namespace rapid::daq {

struct ComediApi;
const ComediApi& realComediApi();

class ComediBackend final : public Backend {
 public:
  /// Does not open the device yet (configure() does).
  ComediBackend(std::string device, ChannelMap map, const ComediApi& api);
  ~ComediBackend() override;

  [[nodiscard]] DeviceCapabilities capabilities() const override;
  /// Opens the device, refuses a board or subdevices that do not fit the channel map, and sets
  /// every output to "motor off". @throws DeviceError naming device, subdevice and problem.
  void configure(const AcquisitionConfig& config) override;
  /// Bridge off, measures the current sensor's zero (averaged), arms the encoder counter.
  void start() override;
  [[nodiscard]] Sample read() override;
  void write(double duty) override;
  /// PWM 0, IN1 = IN2 = 0, STBY low, close. Tries every step even if one fails.
  void stop() override;
  void describe(TrialMetadata& metadata) const override;

  [[nodiscard]] double measuredCurrentZeroV() const { return current_zero_v_; }

 private:
  struct Analog {
    void* range = nullptr;  // comedi_range*
    std::uint32_t maxdata = 0;
  };
  [[noreturn]] void fail(const std::string& what) const;
  void check(int rc, const std::string& what) const;
  double readVolts(const AnalogChannel& ch, const Analog& a);
  void setBridge(int in1, int in2);
  void writePwm(double magnitude);
  void closeDevice() noexcept;

  std::string device_;
  ChannelMap map_;
  const ComediApi* api_;
  comedi_t_struct* dev_ = nullptr;
  std::string driver_, board_;
  Analog current_, supply_;
  std::uint32_t counter_maxdata_ = 0;
  std::uint32_t pwm_maxdata_ = 0;
  double current_zero_v_ = 0.0;
  std::uint32_t last_raw_counts_ = 0;
  std::int64_t counts_ = 0;
  double t0_s_ = 0.0;
  int direction_ = 0;  ///< -1, 0, +1 as last written to IN1/IN2
  bool started_ = false;
};

/// Problems that stop `map` from fitting the open device `dev` (empty = fits): board/driver
/// mismatch, missing subdevice, wrong subdevice type, channel or range out of bounds.
std::vector<std::string> channelMapProblems(const ComediApi& api, comedi_t_struct* dev,
                                            const ChannelMap& map);

struct ComediDeviceInfo {
  std::filesystem::path path;
  std::string driver, board;
  int subdevices = 0;
  std::string open_error;             ///< non-empty if it could not be opened
  std::vector<std::string> problems;  ///< channel-map misfit (when a map was given)
};

/// Every /dev/comediN under `dev_dir`, opened read-only for its names, checked against `map`.
std::vector<ComediDeviceInfo> listComediDevices(const ComediApi& api,
                                                const std::optional<ChannelMap>& map,
                                                const std::filesystem::path& dev_dir = "/dev");

}  // namespace rapid::daq

#pragma once
// The comedi backend (libcomedi, /dev/comediN): analog inputs for the Hall current sensor and the
// supply divider, a counter in quadrature x4 for the encoder, PWM duty on a PWM subdevice or an
// NI counter pulse generator with the TB6612FNG direction/standby lines on digital outputs,
// as the channel map (daq/channel_map.h) names them.
//
// Pacing (the channel map's "pacing", default "auto"):
//  * command: the board's own sample clock. configure() builds a comedi command on the analog-
//    input subdevice (comedi_get_cmd_generic_timed for the two channels current, supply;
//    continuous, TRIG_NONE; CMDF_WAKE_EOS) and tests it with comedi_command_test; it is used only
//    if the scans are TRIG_TIMER-paced at exactly the requested period. start() launches it last,
//    after the current-sensor zeroing (which uses comedi_data_read, impossible once the command
//    makes the subdevice busy). read() blocks in poll() on the device's file descriptor until one
//    whole scan is there (1 s without one = DeviceError), reads exactly one scan (2 or 4 bytes a
//    sample, SDF_LSAMPL), and stamps it time_s = scan_index x period: the board's clock, not the
//    host's. The encoder counter is then read with comedi_data_read, so it is sampled later than
//    the analog scan by the delivery latency of that scan (the lateness the session reports, see
//    daq/session.h, plus the board's fixed latency). stop() cancels the command first.
//  * software: every read() is comedi_data_read on the two analog channels and the counter,
//    time_s from CLOCK_MONOTONIC since start(); the session's clock_nanosleep grid paces it.
//  * auto: command if the board supports it (SDF_CMD_READ and a command at exactly the rate),
//    else software; the reason is in the trial metadata (pacing_note) and in capabilities().
// Conversion raw → volts is comedilib's calibrated polynomial (comedi_to_physical): from the
// board's calibration file (comedi_soft_calibrate) when the analog-input subdevice is
// SDF_SOFT_CALIBRATED (a missing file is refused in configure()), else the hardware-calibrated
// range conversion (comedi_get_hardcal_converter). Volts → physical with the sensor constants of
// the channel map:  I = sign·(V − V_zero)/0.185 V/A,  V_S = 1.5·V_ADC.
// V_zero is measured with the bridge off at every start().
//
// libcomedi is reached only through the ComediApi function table (daq/comedi_api.h), so tests
// run this code against a fake device.

#include <array>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "daq/backend.h"
#include "daq/channel_map.h"
#include "daq/comedi.h"

struct comedi_t_struct;
struct comedi_cmd_struct;

namespace rapid::daq {

struct ComediApi;
const ComediApi& realComediApi();

class ComediBackend final : public Backend {
 public:
  /// Does not open the device yet (configure() does).
  ComediBackend(std::string device, ChannelMap map, const ComediApi& api);
  ~ComediBackend() override;

  [[nodiscard]] DeviceCapabilities capabilities() const override;
  /// Opens the device, refuses a board or subdevices that do not fit the channel map, a missing
  /// calibration file, or (pacing "command") a board that cannot scan at exactly the sample
  /// rate, all before any output is touched; then sets every output to "motor off".
  /// @throws DeviceError naming device, subdevice and problem.
  void configure(const AcquisitionConfig& config) override;
  /// Bridge off, measures the current sensor's zero (averaged), arms the encoder counter, and
  /// (hardware pacing) starts the command: scan 0 is time 0.
  void start() override;
  [[nodiscard]] Sample read() override;
  void write(double duty) override;
  /// Cancels the command (hardware pacing), then PWM 0, IN1 = IN2 = 0, STBY low, close. Tries
  /// every step even if one fails.
  void stop() override;
  void describe(TrialMetadata& metadata) const override;

  [[nodiscard]] double measuredCurrentZeroV() const { return current_zero_v_; }
  /// After configure(): the board's sample clock is used (a comedi command).
  [[nodiscard]] bool hardwarePaced() const { return use_command_; }

 private:
  /// One analog channel: its range's full scale and comedilib's raw → volts polynomial
  /// (comedi_polynomial_t, COMEDI_MAX_NUM_POLYNOMIAL_COEFFICIENTS = 4).
  struct Analog {
    std::uint32_t maxdata = 0;
    std::array<double, 4> coefficients{};
    double expansion_origin = 0.0;
    unsigned order = 0;
  };
  [[noreturn]] void fail(const std::string& what) const;
  void check(int rc, const std::string& what) const;
  void loadConverters();
  double toVolts(const AnalogChannel& ch, const Analog& a, std::uint32_t raw) const;
  double readVolts(const AnalogChannel& ch, const Analog& a);
  void startCommand();
  void readScan(std::uint32_t& current_raw, std::uint32_t& supply_raw);
  std::int64_t readEncoder();
  void setBridge(int in1, int in2);
  void writePwm(double magnitude);
  void closeDevice() noexcept;

  std::string device_;
  ChannelMap map_;
  const ComediApi* api_;
  comedi_t_struct* dev_ = nullptr;
  std::string driver_, board_;
  Analog current_, supply_;
  std::string calibration_;  ///< "hard" or "soft (PATH)"
  // Pacing, decided in configure().
  bool use_command_ = false;
  std::string pacing_note_;  ///< why "auto" fell back to software (empty otherwise)
  std::unique_ptr<comedi_cmd_struct> cmd_;
  std::array<unsigned, 2> chanlist_{};
  unsigned period_ns_ = 0;
  std::size_t sample_bytes_ = 2;
  bool command_running_ = false;
  std::uint64_t scan_index_ = 0;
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

/// Every /dev/comediN under `dev_dir`, opened for its names, checked against `map` (and, when it
/// fits, the pacing a run at `sample_rate_hz` would get).
std::vector<ComediDeviceInfo> listComediDevices(const ComediApi& api,
                                                const std::optional<ChannelMap>& map,
                                                const std::filesystem::path& dev_dir = "/dev",
                                                double sample_rate_hz = 100.0);

}  // namespace rapid::daq

#pragma once
// The USB bench backend: an Arduino Mega 2560 running electrical/firmware/, on a serial port
// (/dev/ttyACM0 through the board's USB-serial bridge), speaking electrical/firmware/PROTOCOL.md.
//
// The device owns the clock. It samples at each of its ticks and applies that tick's duty at the
// tick itself, from a queue the host fills ahead of time, and sends one TICK frame per tick; so
// USB latency never lands inside a tick. read() waits for the next frame and stamps the row
// time_s = tick × period on the device's clock (DeviceCapabilities::hardware_paced).
//
//  * Planned runs (the session passes the sweep to planDuties()): the device runs in lookahead
//    mode; after every TICK the host tops the queue up to `lookahead_ticks` duties beyond the
//    device's tick (resending from the end the device reports, so a lost DUTIES packet heals by
//    itself); write() checks the duty against the plan.
//  * Closed loop (no planDuties()): immediate mode; write(duty_k) sends duty k after reading
//    tick k and the device applies it on arrival (the previous duty holds until then; the TICK
//    flags say so). A duty more than `immediate_late_ticks` ticks late stops the device.
//
// Faults: a frame with a bad CRC → that tick's read() throws SampleLost (the session records a
// gap) unless more than `max_lost_in_a_row` are lost in a row; the device gone (EIO, hang-up),
// a device reset (a BOOT frame, or the tick sequence restarting), no frame for
// the bench file's `frame_timeout_s` (a stalled stream), a firmware stop (underrun, host silent,
// over-current trip, a transmit overflow) → DeviceError naming it. A firmware that speaks another
// protocol version is refused in configure(), before the motor can move.
//
// Conversion (the bench file, daq/channel_map.h UsbBenchFile): V = sum/samples · V_ref/1024;
// I = sign · (V − V_zero)/0.185 V/A with V_zero measured by the firmware with the bridge off at
// every start(); V_S = supply_gain · V_ADC.

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "daq/backend.h"
#include "daq/channel_map.h"
#include "daq/usb_protocol.h"

namespace rapid::daq {

class SerialPort;

struct UsbBackendOptions {
  UsbBenchFile bench;  ///< sensor constants and ADC reference
  /// Duties kept queued on the device (planned runs): how late the host may be (0.48 s at
  /// 100 Hz) before the device runs out and stops. Deeper costs nothing: a stop discards them.
  std::size_t lookahead_ticks = 48;
  double watchdog_s = 0.25;          ///< the firmware stops after this long without a host packet
  double trip_current_a = 3.2;       ///< firmware over-current trip (TB6612FNG peak); ≤ 4.5 A
  double handshake_timeout_s = 3.0;  ///< opening resets an Arduino: its bootloader takes 1-2 s
  std::size_t max_lost_in_a_row = 10;
  /// Closed loop (no plan): how many ticks the duty of tick k may come after tick k before the
  /// device stops (the previous duty holds meanwhile; 1 = before the next tick). 3 = 30 ms at
  /// 100 Hz: a control loop that is later than that is broken, not slow.
  int immediate_late_ticks = 3;
  int baud = 500'000;
  /// @throws std::invalid_argument naming the field, its value and the constraint.
  void validate() const;
};

/// What the run saw on the link (for the report; also kept after stop()).
struct UsbLinkStats {
  std::size_t frames = 0;
  std::size_t bad_frames = 0;  ///< bad CRC or broken framing (each one a lost tick)
  std::size_t lost_ticks = 0;
  std::size_t device_rx_errors = 0;  ///< host packets the device rejected (from the TICKs)
  std::size_t encoder_errors = 0;    ///< skipped quadrature states the firmware counted
  /// Fewest duties queued beyond a tick while the plan had more (planned runs): the host's
  /// latency margin in ticks. -1 = none measured.
  int min_level = -1;
  int max_tick_latency_us = 0;  ///< the device's tick interrupt entry latency
  std::size_t held_ticks = 0;   ///< immediate mode: ticks whose duty came after the tick
};

class UsbBackend final : public Backend {
 public:
  /// Does not open the port yet (configure() does). @throws std::invalid_argument for options.
  UsbBackend(std::string device, UsbBackendOptions options);
  ~UsbBackend() override;

  [[nodiscard]] DeviceCapabilities capabilities() const override;
  /// Opens the port, handshakes (version, clock, ADC), sets the tick period, watchdog and trip.
  /// @throws DeviceError: cannot open, no answer, another protocol version, a rate the device's
  /// clock cannot make exactly.
  void configure(const AcquisitionConfig& config) override;
  void planDuties(std::span<const double> duties) override;
  /// START (the firmware zeroes the current sensor with the bridge off), checks the zero, fills
  /// the duty queue (planned runs), RUN: tick 0 comes one period later.
  void start() override;
  [[nodiscard]] Sample read() override;
  void write(double duty) override;
  /// STOP and its acknowledgement (bridge off), then the port closes. Idempotent.
  /// @throws DeviceError if the device could not be told (it then stops on its own after
  /// watchdog_s without a packet).
  void stop() override;
  void describe(TrialMetadata& metadata) const override;

  [[nodiscard]] const UsbLinkStats& linkStats() const { return stats_; }
  [[nodiscard]] const std::optional<usb::Info>& deviceInfo() const { return info_; }

 private:
  void send(const std::vector<std::uint8_t>& packet);
  /// Next message from the device, waiting up to `timeout_s`; nullopt on timeout. Frames that
  /// fail their CRC are counted in pending_bad_.
  std::optional<usb::DeviceMessage> receive(double timeout_s);
  /// Sends `packet` and waits for its ACK (or the ERROR that refuses it).
  usb::Ack command(std::vector<std::uint8_t> packet, const char* what, double timeout_s = 0.5);
  void handshake();
  void topUp(std::uint32_t device_end);
  [[noreturn]] void deviceStopped(const usb::Stopped& s) const;
  [[nodiscard]] Sample toSample(const usb::Tick& t);
  /// How long before the tick the analog reading was taken (its averaging window).
  [[nodiscard]] double analogWindowS() const;

  std::string device_;
  UsbBackendOptions o_;
  std::unique_ptr<SerialPort> port_;
  usb::FrameReader reader_;
  std::vector<usb::FrameReader::Frame> frames_;
  std::size_t next_frame_ = 0;
  std::optional<usb::Info> info_;
  std::uint8_t seq_ = 0;
  std::uint16_t run_id_ = 0;
  std::uint16_t period_ = 0;
  double sample_rate_hz_ = 0.0;
  std::vector<std::int16_t> plan_;  ///< wire duties of the planned sequence
  std::vector<double> plan_duties_;
  bool planned_ = false;
  bool running_ = false;
  std::uint32_t next_tick_ = 0;       ///< the tick read() returns next
  std::optional<usb::Tick> stashed_;  ///< a TICK that arrived after a lost one
  std::size_t lost_in_a_row_ = 0;
  std::size_t pending_bad_ = 0;
  std::int32_t last_raw_counts_ = 0;
  std::int64_t counts_ = 0;
  std::uint8_t last_rx_errors_ = 0, last_enc_errors_ = 0;
  double current_zero_v_ = 0.0;
  UsbLinkStats stats_;
};

/// A serial device and what it said to a HELLO.
struct UsbDeviceInfo {
  std::filesystem::path path;
  std::string error;              ///< why it could not be asked (open failed, no answer)
  std::optional<usb::Info> info;  ///< the firmware's answer
  bool compatible = false;        ///< speaks this rapid's protocol version
};

/// Every /dev/ttyACM* and /dev/ttyUSB* under `dev_dir` (sorted), each opened and asked HELLO
/// (up to `timeout_s`: opening resets an Arduino). Devices that are not USB benches do not
/// answer and are listed with the reason.
std::vector<UsbDeviceInfo> listUsbDevices(const std::filesystem::path& dev_dir = "/dev",
                                          double timeout_s = 3.0, int baud = 500'000);

}  // namespace rapid::daq

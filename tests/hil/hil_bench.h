#pragma once
// Hardware in the loop without the hardware: the real firmware ELF (electrical/firmware/) runs
// in simavr's ATmega2560, its UART0 is a pseudo-terminal that the host opens as it would open
// /dev/ttyACM0, and the bench plant (daq/bench_model.h) closes the loop:
//  * every plant step (20 us) the harness reads the duty from the timer and port registers
//    (OCR4A / ICR4, AIN1 / AIN2 / STBY on port H) and integrates the motor and disc over it;
//  * the angle crossed during a step becomes quadrature edges on PE4 / PE5 (INT4 / INT5), at the
//    interpolated crossing times one step later (the encoder lags the plant by one step);
//  * every ADC conversion asks for its input (simavr's ADC trigger IRQ) and gets the sensor
//    voltage: ACS712 zero + 185 mV/A x filtered current, or supply / divider gain, plus the
//    ADC's conversion noise.
// The UART runs at the firmware's baud rate in both directions (simavr paces the AVR's
// transmitter; the harness feeds the receiver one byte per byte time). The simulation is paced
// to the wall clock (`speed` simulated seconds per second) so that the host sees a device
// running in real time, or runs in lockstep with the host (the tests: nothing then depends on
// how fast the machine is); it measures itself (HilReport) from simavr's cycle counter.
//
// Faults, at a simulated time into the first run (from its tick 0): corrupt a byte of the next N
// frames to the host or of the next N bytes to the device, stop answering (the simulation freezes),
// reset the MCU (then, or in the middle of the next frame to the host), unplug (the pty closes),
// drop every byte from the host, delay the host's bytes, add an over-current.

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "daq/bench_model.h"

namespace rapid::hil {

enum class FaultKind {
  kCorruptToHost,    ///< flip a bit in one byte of each of the next `value` frames to the host
  kCorruptToDevice,  ///< flip a bit in each of the next `value` bytes to the device
  kStall,            ///< the device stops: no more cycles, no bytes either way
  kReset,            ///< MCU reset (as a watchdog or a brown-out would)
  kResetMidFrame,    ///< MCU reset once the next frame to the host is 3 bytes out: cut short
  kUnplug,           ///< the pty closes and its link disappears
  kDeaf,             ///< the host's bytes are dropped from then on
  kDelay,            ///< the host's bytes arrive `value` seconds late from then on
  kOverCurrent,      ///< `value` amperes added to what the current sensor reads from then on
};

struct Fault {
  FaultKind kind = FaultKind::kStall;
  double at_s = 0.0;  ///< simulated time since tick 0 of the first run (never before a run)
  double value = 1.0;
};

/// "kind@time[:value]", kinds corrupt (to the host), corrupt-rx, stall, reset, reset-mid-frame,
/// unplug, deaf, delay, overcurrent; e.g. "corrupt@3.5:2", "delay@4:0.3". @throws
/// std::invalid_argument.
Fault parseFault(std::string_view text);

/// The analog front end of the USB bench (electrical/README.md).
struct SensorModel {
  double current_zero_v = 2.5;  ///< ACS712 output at 0 A
  double current_v_per_a = 0.185;
  double supply_gain = 3.0;    ///< V_S = 3 V_ADC (20 kOhm over 10 kOhm)
  double avcc_v = 5.0;         ///< the ADC reference
  double adc_noise_lsb = 0.5;  ///< RMS conversion noise of the AVR's ADC, per conversion
};

struct HilOptions {
  std::filesystem::path elf;
  std::filesystem::path link;       ///< optional symlink to the pty (removed on unplug and at exit)
  daq::BenchPlantParameters plant;  ///< its ADC steps are ignored: the AVR's ADC quantises
  SensorModel sensors;
  std::uint64_t seed = 1;
  double speed = 1.0;  ///< simulated seconds per wall second; 0 = as fast as simavr goes
  double plant_step_s = 20e-6;
  /// SCHED_FIFO priority for the simulation (0 = normal scheduling). Best effort: without the
  /// privilege it runs at normal priority (HilReport::realtime says which). A simulated device
  /// that the scheduler pauses looks to the host like a device that stalls.
  int rt_priority = 0;
  /// Lockstep: the simulation runs only while the host waits for the device: to boot, to answer
  /// a command, and in a run until the next TICK (the host answers every TICK with a packet,
  /// a top-up of the queue or that tick's duty in a closed loop). Every host packet then lands
  /// where the device waited for it, whatever the machine's speed or load: the device never
  /// runs out of duties or times out because the host was slow (runs still differ by a few
  /// cycles, docs/acquisition.md); with `speed` 0 it runs as fast as host and simulator go. Off, a
  /// real-time device (`speed` 1) shows the host's true latency margin (usb_bench_study). Injected
  /// faults still make the host late (delay) or unheard (deaf): the bytes count as arrived when the
  /// harness reads them.
  bool lockstep = false;
  std::vector<Fault> faults;
};

/// What the harness measured, from simavr's cycle counter (16 MHz: 1 cycle = 62.5 ns).
struct HilReport {
  double simulated_s = 0.0;
  double wall_s = 0.0;
  bool realtime = false;  ///< ran at SCHED_FIFO
  std::uint64_t cycles = 0;
  // Tick interrupt: entry latency after the compare match, and the spacing of entries.
  std::uint64_t ticks = 0;
  std::uint64_t tick_latency_min_cycles = 0, tick_latency_max_cycles = 0;
  double tick_latency_mean_cycles = 0.0;
  std::int64_t tick_interval_error_max_cycles = 0;  ///< max |entry spacing − period|
  // Encoder interrupts.
  std::uint64_t encoder_edges = 0;  ///< edges the harness drove
  std::uint64_t encoder_isr_entries = 0;
  std::uint64_t encoder_isr_cycles = 0;  ///< from vector entry to RETI, summed
  std::uint64_t encoder_isr_max_cycles = 0;
  double encoder_load_mean = 0.0;          ///< ISR cycles / all cycles while the disc turned
  double encoder_load_peak = 0.0;          ///< the same over the busiest tick
  double encoder_peak_counts_per_s = 0.0;  ///< the edge rate in that tick
  // The firmware's counts against the harness's, tick by tick (from the TICK frames it sent).
  std::uint64_t compared_ticks = 0;
  std::int64_t lost_counts = 0;  ///< sum over ticks of |true step − reported step|
  double top_speed_counts_per_s = 0.0;
  // The stream to the host, as the harness saw it leave.
  std::uint64_t tick_frames = 0, boot_frames = 0, stopped_frames = 0;
  std::vector<int> stop_reasons;
  std::uint64_t adc_conversions = 0;
  std::vector<std::string> faults_applied;
  std::uint64_t host_waits = 0;   ///< lockstep: TICK frames after which the device waited
  double host_wait_max_s = 0.0;   ///< lockstep: the longest of those waits, wall clock
  double chunk_wall_max_s = 0.0;  ///< the longest wall time one 0.5 ms chunk of simulation took
};

class HilBench {
 public:
  /// Loads the ELF into an ATmega2560 at 16 MHz and opens the pty (raw mode).
  /// @throws std::runtime_error naming the ELF or the pty call that failed.
  explicit HilBench(HilOptions options);
  ~HilBench();
  HilBench(const HilBench&) = delete;
  HilBench& operator=(const HilBench&) = delete;

  /// The pty's slave side, e.g. /dev/pts/7.
  [[nodiscard]] const std::string& devicePath() const;
  /// Runs until `quit` is set or the simulated time reaches `until_s`.
  void run(const std::atomic<bool>& quit, double until_s = std::numeric_limits<double>::infinity());
  [[nodiscard]] HilReport report() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace rapid::hil

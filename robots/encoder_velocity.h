#pragma once
// Real-time encoder velocity (section 4.2.1) and a quadrature-signal simulator to test it on.
//
// With 𝓜 = 2ωh·CPR/π quadrature ticks per sample (eq. 4.1), counting ticks per sample has a
// ±1-tick discretisation error, unacceptable at 𝓜 ≤ O(10). Timing the edges with a fast clock
// does better, but the time between edges of ANY kind inherits the signals' imperfections
// (Fig. 4.1: high time ≠ low time, A-B phase ≠ 90°), because those sub-periods are not quarter
// cycles. Timing the four LIKE-edge periods separately (A rise to A rise, A fall to A fall, B rise
// to B rise, B fall to B fall: each one full 360° cycle) keeps the fourfold resolution and the
// direction without that error. Reversals give a speed of zero (two opposite edges of one
// channel: the net displacement since the last edge is zero); when 𝓜 ≥ 2 the periods ending in
// one sample are averaged; when no edge has come, the estimate is bounded by the speed that
// would have produced one, which decays as 1/t. Like-edge timing bounds with the gap to the next
// edge as measured on the previous cycle (so the bound holds on an imperfect encoder too);
// any-edge timing, which knows no geometry, with the nominal quarter cycle.

#include <array>
#include <cstdint>
#include <vector>

namespace rapid::robots {

enum class QuadratureChannel : std::uint8_t { kA, kB };

/// One transition of one channel, with the time a capture timer stamped it.
struct QuadratureEdge {
  double t_s = 0.0;
  QuadratureChannel channel = QuadratureChannel::kA;
  bool rising = true;
};

/// The A/B signals of an imperfect encoder (Fig. 4.1), in fractions of one cycle (one slot).
/// Ideal: duty 0.5, B rising a quarter cycle after A rising.
struct QuadratureSignalModel {
  int slots_per_rev = 0;     ///< CPR: cycles per revolution (4·CPR quadrature ticks)
  double duty_a = 0.5;       ///< fraction of a cycle A is high
  double duty_b = 0.5;       ///< fraction of a cycle B is high
  double phase_b = 0.25;     ///< B's rising edge after A's (cycles); 0.25 is 90°
  double edge_jitter = 0.0;  ///< standard deviation of each edge's position on the disc (cycles)
  double clock_hz = 0.0;     ///< capture timer clock; 0 stamps exact times

  /// @throws std::invalid_argument naming the field (edges must stay in order within a cycle).
  void validate() const;
};

/// Generates the edges of a shaft moving along a trajectory given as (time, angle) points, with
/// linear motion between consecutive points (give points much closer than one edge period on a
/// curved trajectory). The disc's edge positions, jitter included, repeat every revolution.
class QuadratureSimulator {
 public:
  /// @throws std::invalid_argument for an invalid model.
  QuadratureSimulator(const QuadratureSignalModel& model, std::uint32_t seed, double t0_s = 0.0,
                      double angle0_rad = 0.0);
  /// Moves the shaft to `angle_rad` at time `t_s` (> the previous time) and appends the edges
  /// crossed on the way, in time order.
  void advance(double t_s, double angle_rad, std::vector<QuadratureEdge>& edges);
  [[nodiscard]] bool levelA() const { return level_a_; }
  [[nodiscard]] bool levelB() const { return level_b_; }
  [[nodiscard]] const QuadratureSignalModel& model() const { return model_; }

 private:
  /// Position of edge `kind` (0 A rise, 1 B rise, 2 A fall, 3 B fall: their order within a
  /// cycle) of cycle n, in cycles.
  [[nodiscard]] double edgePosition(long long n, int kind) const;
  [[nodiscard]] double stamp(double t_s) const;
  void levelsAt(double cycles);

  QuadratureSignalModel model_;
  std::vector<std::array<double, 4>> jitter_;  ///< per slot of the disc and edge kind
  double t_s_;
  double cycles_;  ///< shaft position in cycles
  bool level_a_ = false;
  bool level_b_ = false;
};

enum class EncoderVelocityMethod : std::uint8_t {
  kTickCount,  ///< ticks per sample / h
  kAnyEdge,    ///< time between consecutive edges of any kind (a quarter cycle nominally)
  kLikeEdge,   ///< the four like-edge periods, each a full cycle
};
const char* methodName(EncoderVelocityMethod m);

struct EncoderVelocityOptions {
  EncoderVelocityMethod method = EncoderVelocityMethod::kLikeEdge;
  int slots_per_rev = 0;              ///< CPR
  double sample_time_s = 0.0;         ///< h
  bool average_within_sample = true;  ///< 𝓜 ≥ 2: average the periods that end in one sample
  bool decaying_bound = true;         ///< bound the estimate when no edge has come

  /// @throws std::invalid_argument naming the field.
  void validate() const;
};

/// Decodes the quadrature edges (count and direction from the channel levels, as a hardware
/// decoder does) and estimates the shaft speed once per sample.
class EncoderVelocityEstimator {
 public:
  /// `level_a`, `level_b`: the channels' levels at start. @throws std::invalid_argument.
  EncoderVelocityEstimator(const EncoderVelocityOptions& options, bool level_a, bool level_b);

  /// One captured edge; edges must come in time order.
  void edge(const QuadratureEdge& e);
  /// The estimate for the sample at `t_s` (rad/s), from the edges fed since the previous one.
  double sample(double t_s);
  /// Quadrature ticks counted (4 per cycle), signed.
  [[nodiscard]] long long count() const { return count_; }
  /// The time the last sample's estimate stands for: the mean midpoint of the periods it
  /// averaged (a timed speed is the mean over its period, so a causal estimate lags by half of
  /// it); the sample time itself when no period ended in the sample. For post-processing, which
  /// can centre the estimates on these times.
  [[nodiscard]] double estimateTimeS() const { return estimate_t_s_; }

 private:
  EncoderVelocityOptions o_;
  double tick_rad_;   ///< 2π/(4·CPR)
  double cycle_rad_;  ///< 2π/CPR
  bool level_a_;
  bool level_b_;
  long long count_ = 0;
  long long count_at_sample_ = 0;
  int last_direction_ = 0;
  double last_edge_t_ = 0.0;
  bool have_edge_ = false;
  std::array<double, 4> last_like_t_{};  ///< per edge kind (A rise, A fall, B rise, B fall)
  std::array<bool, 4> like_valid_{};
  std::array<double, 4> follow_t_{};  ///< time of the edge that followed each kind's last one
  std::array<bool, 4> follow_valid_{};
  std::size_t last_kind_ = 0;
  /// Fraction of a cycle from the latest edge to the next one, measured on the previous cycle
  /// (0: unknown, the nominal quarter is used).
  double next_gap_cycles_ = 0.0;
  // Periods that ended in the current sample.
  double period_sum_s_ = 0.0;
  double midpoint_sum_s_ = 0.0;
  int period_count_ = 0;
  double last_period_s_ = 0.0;
  bool reversed_ = false;
  double estimate_ = 0.0;
  double estimate_t_s_ = 0.0;
};

/// The comparison of section 4.2.1 on simulated signals: for each 𝓜, the three methods'
/// estimates against the true speed, over a run at constant speed times (1 + ripple·sin 2πft).
struct EncoderStudyOptions {
  QuadratureSignalModel signal;
  double sample_time_s = 0.01;
  std::vector<double> ticks_per_sample;  ///< the 𝓜 values (eq. 4.1) of the mean speed
  double duration_s = 4.0;
  double ripple = 0.0;  ///< relative speed ripple amplitude
  double ripple_hz = 0.0;
  double settle_s = 0.5;  ///< samples before this are not scored
  std::uint32_t seed = 1;
};
struct EncoderStudyRow {
  double ticks_per_sample = 0.0;
  double speed_rad_s = 0.0;
  /// RMS error of each method against the true speed at the sample, in % of the mean speed,
  /// indexed by EncoderVelocityMethod.
  std::array<double, 3> rms_error_pct{};
  std::array<double, 3> max_error_pct{};
};
/// @throws std::invalid_argument for invalid options.
std::vector<EncoderStudyRow> encoderVelocityStudy(const EncoderStudyOptions& options);

}  // namespace rapid::robots

#pragma once
// The finite-state-machine controllers of section 3.3: each state fixes both clamps and the
// motor input, and transitions test only what the prototype can sense (section 5.6.2): the link
// separation angle θ + π − α and the spring deflection α − γ from the two potentiometers,
// whether a cable is in each clamp's grasp (the photointerrupters), and time. The machines are
// data (states, actions, guards), so that the same table runs the simulation, is unit-tested on
// hand-made sensor traces, and prints the diagram in docs/skysweeper.md (`mermaid()`).
//
// The seed's Figs. 3.7-3.10 are not in its text; these machines are designed from the
// descriptions of section 1.4.4 and tuned in simulation, as the seed's were ("the exact values
// used in the logical expressions and the control input to the motor were determined in
// simulation").

#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "robots/skysweeper.h"

namespace rapid::robots {

/// What the controller reads once per control period.
struct SkySensed {
  double t_s = 0.0;
  double separation_rad = 0.0;  ///< θ + π − α: π minus the sum of the two potentiometers
  double deflection_rad = 0.0;  ///< α − γ: the second potentiometer
  std::array<bool, 2> cable_in_grasp{false, false};
};

/// The motor input of a state: a constant duty, coasting (bridge off), or a sinusoid
/// u = amplitude·sin(2πf·t) in the time since the state was entered.
struct MotorProgram {
  enum class Kind : std::uint8_t { kDuty, kCoast, kSine };
  Kind kind = Kind::kDuty;
  double duty = 0.0;
  double frequency_hz = 0.0;  ///< kSine only

  static MotorProgram constant(double u) { return {Kind::kDuty, u, 0.0}; }
  static MotorProgram coast() { return {Kind::kCoast, 0.0, 0.0}; }
  static MotorProgram sine(double amplitude, double hz) { return {Kind::kSine, amplitude, hz}; }
  [[nodiscard]] MotorCommand at(double time_in_state_s) const;
};

struct SkyAction {
  ClampState clamp1 = ClampState::kOpen;
  ClampState clamp2 = ClampState::kOpen;
  MotorProgram motor;
};

enum class SkySignal : std::uint8_t {
  kSeparation,   ///< rad
  kDeflection,   ///< rad
  kTimeInState,  ///< s
  kGrasp1,       ///< 1 if the cable is in clamp 1's grasp
  kGrasp2,
  kCycles,  ///< cycles completed so far (the controller's own counter)
};
enum class SkyCompare : std::uint8_t { kAtLeast, kAtMost };

struct SkyGuard {
  SkySignal signal = SkySignal::kTimeInState;
  SkyCompare compare = SkyCompare::kAtLeast;
  double threshold = 0.0;
  [[nodiscard]] bool holds(const SkySensed& s, double time_in_state, int cycles) const;
  /// e.g. "separation ≥ 150°", "cable in clamp 2".
  [[nodiscard]] std::string describe() const;
};

struct SkyTransition {
  std::vector<SkyGuard> all_of;  ///< empty: always
  int target = 0;
  bool completes_cycle = false;
};

struct SkyStateSpec {
  std::string name;
  SkyAction action;
  std::vector<SkyTransition> transitions;  ///< tested in order; the first that holds is taken
  bool terminal = false;                   ///< the maneuver's end
  std::string failure;                     ///< non-empty: entering this state fails with it
};

class SkyStateMachine {
 public:
  /// @throws std::invalid_argument for an empty table or a target out of range.
  SkyStateMachine(std::string name, std::vector<SkyStateSpec> states);

  /// One control period: takes at most one transition, then returns the current state's action.
  SkyAction step(const SkySensed& sensed);
  [[nodiscard]] int state() const { return state_; }
  [[nodiscard]] const std::string& stateName() const { return states_[index()].name; }
  [[nodiscard]] const std::vector<SkyStateSpec>& states() const { return states_; }
  [[nodiscard]] bool finished() const { return states_[index()].terminal; }
  [[nodiscard]] bool failed() const { return !states_[index()].failure.empty(); }
  [[nodiscard]] const std::string& failure() const { return states_[index()].failure; }
  [[nodiscard]] int cyclesCompleted() const { return cycles_; }
  [[nodiscard]] const std::string& name() const { return name_; }
  /// Time since the current state was entered, at the last step (s).
  [[nodiscard]] double timeInState(double t_s) const { return t_s - entered_t_s_; }
  /// The machine as a Mermaid state diagram (docs/skysweeper.md).
  [[nodiscard]] std::string mermaid() const;

 private:
  [[nodiscard]] std::size_t index() const { return static_cast<std::size_t>(state_); }

  std::string name_;
  std::vector<SkyStateSpec> states_;
  int state_ = 0;
  int cycles_ = 0;
  bool started_ = false;
  double entered_t_s_ = 0.0;
};

enum class SkyManeuver : std::uint8_t { kInchworm, kSwingAndRoll, kSwingUp, kBackflip };
/// "inchworm" | "swing-roll" | "swing-up" | "backflip". @throws std::invalid_argument listing them.
SkyManeuver parseSkyManeuver(std::string_view name);
const char* maneuverName(SkyManeuver m);

/// The numbers of the machines (angles in rad, times in s, duties in [−1, 1]); defaults tuned
/// in simulation on the section 5.6.1 prototype (docs/skysweeper.md).
struct SkyManeuverTuning {
  // Inchworm: open the V to `inch_open`, swap the clamps, close to `inch_closed`, swap back.
  double inch_open_rad = 145.0 * 3.14159265358979323846 / 180.0;
  double inch_closed_rad = 65.0 * 3.14159265358979323846 / 180.0;
  double inch_open_duty = -0.45;
  double inch_close_duty = 0.3;
  double inch_hold_duty = -0.45;        ///< keeps the V open while the clamps swap
  double inch_closed_hold_duty = -0.3;  ///< keeps the closed V from folding while they swap
  double inch_swap_s = 0.15;            ///< > clamp delay
  double inch_stroke_timeout_s = 4.0;
  // Swing & roll.
  double roll_release_s = 0.4;  ///< pivot time after clamp 2 opens, before clamp 1 rolls
  double roll_coast_s = 3.0;    ///< rolling, motor braking (u = 0)
  double roll_settle_s = 4.0;   ///< rolling with the motor braking the swing
  double roll_start_rad = 90.0 * 3.14159265358979323846 / 180.0;  ///< separation at the start
  /// Repeated swing & roll: the side clamp 2 regrasps on (−1: separation below π, +1 above).
  int roll_regrasp_side = -1;
  // Swing-up.
  double swing_amplitude = 0.8;
  double swing_frequency_hz = 0.55;
  double swing_timeout_s = 30.0;
  double grasp_close_s = 0.1;  ///< closing command to the check of the grasp sensor (> delay)
  double hold_s = 0.5;         ///< both clamps on the cable this long ends the maneuver
  // Backflip.
  double flip_preload_rad = 0.9;  ///< spring deflection before release
  double flip_preload_duty = 0.8;
  double flip_swing_duty = 0.2;  ///< "with less power", flip A (the spring drives link 2)
  /// Flip B: the motor drives the free link 1 directly (the spring sits on the held link's side).
  double flip_swing_duty_b = 0.22;
  double flip_coast_rad = 220.0 * 3.14159265358979323846 /
                          180.0;  ///< separation beyond which the motor coasts (flip A)
  double flip_reach_timeout_s = 4.0;
  double flip_start_rad = 90.0 * 3.14159265358979323846 / 180.0;  ///< separation at the start
};

/// The machine of a maneuver for `cycles` repetitions (inchworm strokes, rolls, flips; swing-up
/// ignores it). @throws std::invalid_argument for cycles < 1.
SkyStateMachine makeManeuverMachine(SkyManeuver m, int cycles, const SkyManeuverTuning& tuning);

}  // namespace rapid::robots

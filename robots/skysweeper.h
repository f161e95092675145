#pragma once
// SkySweeper (sections 1.4.4, 2.5, 5.6): two equal links joined at an elbow by a series-elastic
// actuator, a three-position clamp at each free end, hanging from a horizontal rigid cable (the
// line y = 0). Generalised coordinates in the seed's order q = (x, y, θ, γ, α): (x, y) the end of
// link 1 (clamp 1), θ and α the link angles from the downward vertical, γ the SEA shaft angle.
// The motor sits between link 1 and the shaft (B = (0, 0, −1, 1, 0)ᵀ), the spring k between
// the shaft and link 2 (deflection α − γ); the link separation angle is θ + π − α.
//
// M(q) and F(q, q̇) are the closed forms of eq. 2.62 in fixed-size types (one evaluation per
// right-hand side, no heap); the test suite checks them against the engine's declaration of
// the same three bodies (`SkySweeperModel::engineSystem`). Each of the nine clamp
// configurations has its constraint rows (in the seed's order; the mirrored OR, OP, RP through
// the coordinate transformation that swaps the links) and a q-dependent orthonormal null-space
// basis, applied with the Ṡν term (robots/projected_dynamics.h).

#include <array>
#include <cstdint>
#include <string>
#include <string_view>

#include <Eigen/Dense>

#include "robots/lagrangian.h"

namespace rapid::robots {

enum class ClampState : std::uint8_t { kOpen, kRolling, kPivoting };

/// Clamp 1 then clamp 2, as the seed's subscripts (A_PR: clamp 1 pivoting, clamp 2 rolling).
struct ClampConfig {
  ClampState clamp1 = ClampState::kOpen;
  ClampState clamp2 = ClampState::kOpen;
  friend bool operator==(ClampConfig, ClampConfig) = default;
  [[nodiscard]] ClampState clamp(int index) const { return index == 0 ? clamp1 : clamp2; }
};

char clampLetter(ClampState s);
/// "PR" etc.
std::string clampConfigName(ClampConfig c);
/// Two letters of O, R, P (case-insensitive). @throws std::invalid_argument naming the input.
ClampConfig parseClampConfig(std::string_view text);
/// All nine, in the order OO RO PO OR RR PR OP RP PP.
const std::array<ClampConfig, 9>& allClampConfigs();
/// True for OR, OP, RP: modelled by the coordinate transformation that swaps the links.
bool isMirroredConfig(ClampConfig c);

struct SkySweeperParameters {
  std::string name;
  // The model of section 2.5; values of section 5.6.1 (robots/params/skysweeper.json).
  double link_mass_kg = 0.0;          ///< m_L, each link
  double half_length_m = 0.0;         ///< L: each link is 2L long, its centre of mass at L
  double link_inertia_kgm2 = 0.0;     ///< J_L, each link about its centre of mass
  double shaft_inertia_kgm2 = 0.0;    ///< J_J, the SEA shaft (motor rotor reflected)
  double spring_nm_per_rad = 0.0;     ///< k
  double gravity_mps2 = 9.81;         ///< g
  double stall_torque_nm = 0.0;       ///< σ of eq. 2.66
  double backemf_damping_nm_s = 0.0;  ///< ζ of eq. 2.66
  // The cable and the clamps (section 3.3, and assumptions named in the parameter file).
  double clamp_delay_s = 0.05;           ///< clamp actuation time (section 3.3)
  double momentum_kept = 0.85;           ///< fraction kept by a switching collision (3.3)
  double rolling_resistance = 0.0;       ///< rolling clamp: resisting force / normal force
  double rolling_speed_scale_mps = 0.0;  ///< v_s of the smooth sign tanh(v/v_s)
  double grasp_window_m = 0.0;           ///< |y| of a clamp within which the cable is in grasp

  /// @throws std::invalid_argument naming the first out-of-range field.
  void validate() const;
};

/// Section 5.6.1 as printed (J_L = 0.023 kg·m² included: see robots/README.md on why that value
/// cannot be a uniform 0.316 m link), with the cable and clamp assumptions of
/// robots/params/skysweeper.json.
SkySweeperParameters skySweeperPrototype();

using SkyVec = Eigen::Matrix<double, 5, 1>;
using SkyMat = Eigen::Matrix<double, 5, 5>;
/// Up to five basis columns (OO has five, PP one).
using SkyBasis = Eigen::Matrix<double, 5, Eigen::Dynamic, 0, 5, 5>;
/// Up to four constraint rows (PP).
using SkyRows = Eigen::Matrix<double, Eigen::Dynamic, 5, 0, 4, 5>;
using SkyMultipliers = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 4, 1>;

/// One constraint row: which clamp it holds and in which direction.
struct ConstraintRow {
  int clamp = 0;            ///< 0 = clamp 1, 1 = clamp 2
  bool horizontal = false;  ///< false: y of the clamp = 0; true: x of the clamp = its anchor
};
struct ConstraintLayout {
  std::array<ConstraintRow, 4> rows{};
  int count = 0;
};
/// The rows of a configuration in the seed's order: the first clamp's y then x, then the
/// second's, where "first" is clamp 1 except for the mirrored OR, OP, RP (clamp 2 first, as the
/// transformed A_RO, A_PO, A_PR read).
ConstraintLayout constraintLayout(ClampConfig c);

/// How the SEA motor is driven: a duty u ∈ [−1, 1] through the H-bridge (τ = σu − ζω,
/// eq. 2.66; u = 0 brakes) or coasting with the bridge off (τ = 0, "allowed to spin idly").
struct MotorCommand {
  double duty = 0.0;
  bool coast = false;
};

/// The constrained dynamics at one state.
struct SkySweeperDynamics {
  SkyVec qdd = SkyVec::Zero();
  SkyMultipliers lambda;  ///< constraint forces on the clamps (N), in constraintLayout's order
  double motor_torque_nm = 0.0;
  std::array<double, 2> rolling_force_n{0.0, 0.0};  ///< horizontal resistance at each clamp
};

class SkySweeperModel {
 public:
  /// @throws std::invalid_argument for invalid parameters.
  explicit SkySweeperModel(SkySweeperParameters parameters);

  [[nodiscard]] const SkySweeperParameters& parameters() const { return p_; }

  /// M(q) of eq. 2.62.
  [[nodiscard]] SkyMat massMatrix(const SkyVec& q) const;
  /// F(q, q̇) of eq. 2.62 (velocity products, gravity and the spring).
  [[nodiscard]] SkyVec biasForces(const SkyVec& q, const SkyVec& qd) const;
  /// M and F together, the sines and cosines of θ and α evaluated once (the same values).
  void massAndBias(const SkyVec& q, const SkyVec& qd, SkyMat& m, SkyVec& f) const;
  /// B of eq. 2.62.
  [[nodiscard]] static SkyVec inputMatrix();
  /// τ of eq. 2.66 at relative speed ω = γ̇ − θ̇ (0 when coasting).
  [[nodiscard]] double motorTorque(const MotorCommand& command, const SkyVec& qd) const;
  /// Electrical power drawn by the motor, P = u·V·i = (σ²/ζ)u² − σuω (W; negative when
  /// regenerating; 0 when coasting). From eq. 2.66 with σ = kV/r, ζ = k²/r.
  [[nodiscard]] double electricalPower(const MotorCommand& command, const SkyVec& qd) const;

  [[nodiscard]] double kineticEnergy(const SkyVec& q, const SkyVec& qd) const;
  /// V = ½k(α − γ)² + m_L g[2y − L(3cos θ + cos α)] (section 2.5).
  [[nodiscard]] double potentialEnergy(const SkyVec& q) const;

  /// Clamp 1 (index 0) or clamp 2 (index 1) position (m).
  [[nodiscard]] Eigen::Vector2d clampPosition(int clamp, const SkyVec& q) const;
  [[nodiscard]] Eigen::Vector2d clampVelocity(int clamp, const SkyVec& q, const SkyVec& qd) const;
  [[nodiscard]] Eigen::Vector2d elbowPosition(const SkyVec& q) const;
  /// Link separation angle θ + π − α (rad).
  [[nodiscard]] static double separationAngle(const SkyVec& q);
  /// Spring deflection α − γ (rad).
  [[nodiscard]] static double springDeflection(const SkyVec& q);

  /// A(q): the rows of constraintLayout(c), each the Jacobian of a clamp coordinate.
  [[nodiscard]] SkyRows constraintMatrix(ClampConfig c, const SkyVec& q) const;
  /// The mirrored configurations' rows computed literally by the coordinate transformation:
  /// A(q) = A_base(φ(q))·∂φ/∂q with φ the link swap (for tests; constraintMatrix is the same).
  [[nodiscard]] SkyRows transformedConstraintMatrix(ClampConfig c, const SkyVec& q) const;
  /// Ȧ q̇ for the rows of constraintMatrix (so A q̈ = −Ȧ q̇ on the constraint).
  [[nodiscard]] Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 4, 1> constraintRateTimesQd(
      ClampConfig c, const SkyVec& q, const SkyVec& qd) const;
  /// c(q) − target for the rows of constraintLayout(c): clamp height, or clamp x − its anchor.
  [[nodiscard]] Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 4, 1> constraintResidual(
      ClampConfig c, const SkyVec& q, const std::array<double, 2>& anchor_x_m) const;

  /// Orthonormal S(q) spanning null(A(q)) (the mirrored ones by the coordinate transformation).
  /// @throws std::runtime_error at a singular configuration (links folded onto each other with
  /// both clamps on the cable).
  [[nodiscard]] SkyBasis nullSpaceBasis(ClampConfig c, const SkyVec& q) const;
  /// S(q) and Ṡ along q̇.
  void nullSpaceBasisAndRate(ClampConfig c, const SkyVec& q, const SkyVec& qd, SkyBasis& s,
                             SkyBasis& sdot) const;

  /// q̈ and the constraint forces. `with_sdot_nu = false` reproduces the seed's (2.67) literally
  /// (for the test that shows what the missing term costs); `with_rolling_resistance = false`
  /// turns the cable's rolling resistance off (energy-conservation tests).
  [[nodiscard]] SkySweeperDynamics dynamics(ClampConfig c, const SkyVec& q, const SkyVec& qd,
                                            const MotorCommand& command,
                                            bool with_rolling_resistance = true,
                                            bool with_sdot_nu = true) const;
  /// q̈ of `dynamics` (rolling resistance and Ṡν included), the same numbers, without the final
  /// multipliers: λ is solved for only where a rolling clamp needs its normal force. The
  /// simulation's right-hand side.
  [[nodiscard]] SkyVec accelerations(ClampConfig c, const SkyVec& q, const SkyVec& qd,
                                     const MotorCommand& command) const;

  /// Eq. 2.68: the reaction force along the holding link when one clamp holds and the other is
  /// open (mirrored for clamp 2 holding), as printed. Returns 0 for other configurations.
  [[nodiscard]] double printedClampReaction(ClampConfig c, const SkyVec& q, const SkyVec& qd) const;

  /// The same robot declared on the engine (link 1, SEA shaft, link 2; the spring as a
  /// generalised force), for cross-checks of M and F.
  [[nodiscard]] LagrangianSystem engineSystem() const;

 private:
  /// `dynamics`; with `multipliers` false, λ only as far as the rolling resistance needs it.
  [[nodiscard]] SkySweeperDynamics solve(ClampConfig c, const SkyVec& q, const SkyVec& qd,
                                         const MotorCommand& command, bool with_rolling_resistance,
                                         bool with_sdot_nu, bool multipliers) const;

  SkySweeperParameters p_;
};

}  // namespace rapid::robots

#pragma once
// Switchblade (sections 2.4.1-2.4.3, 3.2.1-3.2.3): a treaded robot whose tread assemblies rotate
// about the main drive axle. Three planar models on the Lagrangian engine, all with the two
// chassis motors of eq. 2.30 (τ_S between chassis and sprockets, τ_T between chassis and tread
// assemblies; right and left bodies and motors unified):
//
// - V-balancing (2.4.1): q = (x, φ, α, θ), balancing on the main sprockets; the tread lying on
//   the ground (α = π/2) is a one-sided contact, so the uprighting maneuver of Fig. 3.1 starts
//   statically stable and lifts off under control;
// - C-balancing (2.4.2, whose equations the seed leaves "as an exercise"): the same q, balancing
//   on the distal sprockets: α is the angle of the line from the rolling distal sprocket to the
//   main axle (length L_0), the tread centre of mass at L_0 − L_T from the distal end;
// - perching (2.4.3): q = (w, φ, α, θ) on a step edge of radius ρ, the no-slip constraint
//   (2.37) always, the tread/tread-assembly (T) and chassis/tread-assembly (C) stiction pairs of
//   eq. 2.34 switched by state (robots/lagrangian_switched.h): cases NS, T, C, TC.
//
// All angles CCW from vertical; a body at angle β from a point P has its centre at
// P + L(−sin β, cos β), as in the MIP (section 2.3). Gains use the seed's sign: u = K x.

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "robots/control.h"
#include "robots/lagrangian.h"
#include "robots/lagrangian_switched.h"

namespace rapid::robots {

/// The seed's symbols (unified right + left bodies and motors). Which are used depends on the
/// model: V uses m_S … zeta_T without J_SM, J_TM, L_0, rho, mu_k, c_T; C adds L_0; perching
/// adds J_SM, J_TM, rho, mu_k, c_T (and needs no L_0 but the tread length for the run).
struct SwitchbladeParameters {
  std::string name;
  double m_S = 0.0, m_C = 0.0, m_T = 0.0;  ///< sprockets, chassis, tread assemblies (kg)
  double J_S = 0.0, J_C = 0.0, J_T = 0.0;  ///< about each centre of mass (kg·m²)
  double J_SM = 0.0, J_TM = 0.0;           ///< reflected motor inertias (kg·m²), perching
  double L_C = 0.0;                        ///< axle to chassis centre of mass (m)
  double L_T = 0.0;                        ///< axle to tread-assembly centre of mass (m)
  double L_0 = 0.0;                        ///< sprocket-to-sprocket tread length (m)
  double r = 0.0;                          ///< sprocket radius incl. tread (m)
  double rho = 0.0;                        ///< step-edge radius (m), perching
  double g = 9.81;
  double sigma_S = 0.0, zeta_S = 0.0;  ///< sprocket motors: stall torque (N·m), damping (N·m·s)
  double sigma_T = 0.0, zeta_T = 0.0;  ///< tread-assembly motors
  double mu_k = 0.0;                   ///< tread on tread-assembly kinetic friction (eq. 2.33)
  double c_T = 0.0;                    ///< chassis/tread-assembly Coulomb torque (N·m)

  /// @throws std::invalid_argument naming the first out-of-range field.
  void validate() const;
  [[nodiscard]] double totalMass() const { return m_S + m_C + m_T; }
};

enum class BalanceMode { kV, kC };

/// V- or C-balancing: q = (x, φ, α, θ), no slip x + rφ = 0 (2.25), reduced q_r = (φ, α, θ).
class SwitchbladeBalanceModel {
 public:
  /// @throws std::invalid_argument for invalid parameters (C needs L_0 > L_T).
  SwitchbladeBalanceModel(SwitchbladeParameters p, BalanceMode mode);
  SwitchbladeBalanceModel(const SwitchbladeBalanceModel&) = delete;
  SwitchbladeBalanceModel& operator=(const SwitchbladeBalanceModel&) = delete;

  [[nodiscard]] const SwitchbladeParameters& parameters() const { return p_; }
  [[nodiscard]] BalanceMode mode() const { return mode_; }
  [[nodiscard]] const LagrangianSystem& system() const { return *system_; }
  [[nodiscard]] const ReducedSystem& reduced() const { return *reduced_; }
  /// The plant: no slip always; V adds the tread-on-ground contact α <= π/2.
  [[nodiscard]] const SwitchedSystem& plant() const { return *plant_; }
  /// Full q from q_r = (φ, α, θ).
  [[nodiscard]] Eigen::Vector4d fullPositions(const Eigen::Vector3d& qr) const;

  /// θ* on the equilibrium manifold for a given α* — V: m_C L_C sin θ* + m_T L_T sin α* = 0
  /// (section 3.2.1); C: α* for a given θ* (eq. 3.2 in these coordinates, see the file comment).
  /// @throws std::invalid_argument if no balancing posture exists.
  [[nodiscard]] double vThetaStar(double alpha_star) const;
  [[nodiscard]] double cAlphaStar(double theta_star) const;

 private:
  SwitchbladeParameters p_;
  BalanceMode mode_;
  std::unique_ptr<LagrangianSystem> system_;
  std::unique_ptr<ReducedSystem> reduced_;
  std::unique_ptr<SwitchedSystem> plant_;
};

/// One LQR design point: equilibrium (q_r*, u*) and the discrete gain (seed sign, u = K x̃ + u*).
struct GainPoint {
  double parameter = 0.0;                   ///< the scheduling variable at this point
  Eigen::VectorXd qr;                       ///< q_r*
  Eigen::VectorXd u;                        ///< u*
  Eigen::MatrixXd k;                        ///< n_u × n_x (n_x includes integrators where used)
  double max_closed_loop_eigenvalue = 0.0;  ///< max |z| of the discrete closed loop
  /// The discrete model at this point (ZOH at h), x_{k+1} − x* = Φ(x_k − x*) + Γ(u_k − u*);
  /// empty where the design does not keep it.
  Eigen::MatrixXd phi;
  Eigen::MatrixXd gamma;
  /// Steady-state Kalman gain M of the scheduled observer (empty: no observer designed) and the
  /// largest |z| of its error dynamics (I − MC)Φ.
  Eigen::MatrixXd observer_gain;
  double max_observer_eigenvalue = 0.0;
};

/// What a scheduled observer is designed for (ScheduledController::addKalmanObserver): the
/// measurement y = C x, white duty noise on the inputs (process noise ΓWΓᵀ, standing for the
/// model's errors) and white measurement noise, as covariances.
struct ObserverDesign {
  Eigen::MatrixXd output;             ///< C, n_y × n_x
  Eigen::MatrixXd input_noise;        ///< W_u, n_u × n_u
  Eigen::MatrixXd measurement_noise;  ///< V, n_y × n_y
};

/// A gain schedule with its equilibria, interpolated linearly in the parameter (section 3.2.2).
struct ScheduledController {
  double sample_time_s = 0.01;
  std::vector<GainPoint> points;
  Eigen::MatrixXd observer_output;  ///< C of the observer (empty: none designed)
  /// Interpolated q_r*, u*, K at parameter p (clamped at the ends).
  void at(double p, Eigen::VectorXd& qr, Eigen::VectorXd& u, Eigen::MatrixXd& k) const;
  /// Interpolated Φ, Γ and Kalman gain M at p, as `at` interpolates. @throws std::logic_error
  /// without an observer.
  void observerAt(double p, Eigen::MatrixXd& phi, Eigen::MatrixXd& gamma, Eigen::MatrixXd& m) const;
  /// Designs a steady-state Kalman filter (dlqe) on every point's Φ, Γ. @throws
  /// std::invalid_argument on sizes or a point without its discrete model.
  void addKalmanObserver(const ObserverDesign& design);
};

/// Section 3.2.1: Bryson weights Q_c = diag(1/(3π)², 1/(1/8)², 1/(1/8)², 1/(8π)², 1/(7/2)²,
/// 1/(7/2)²), R_c = diag(1/(1/4)², 1/(1/2)²), lqrd at h about α* = θ* = 0.
ScheduledController designVBalance(const SwitchbladeBalanceModel& model, double h = 0.01);
/// Section 3.2.2: n_G gains over θ* ∈ [0, π] (α* from eq. 3.2), the V weights at each point;
/// interpolated by |θ*|.
ScheduledController designCBalance(const SwitchbladeBalanceModel& model, int n_points = 7,
                                   double h = 0.01);

/// Perching on a step edge (2.4.3): q = (w, φ, α, θ).
class SwitchbladePerchModel {
 public:
  explicit SwitchbladePerchModel(SwitchbladeParameters p);
  SwitchbladePerchModel(const SwitchbladePerchModel&) = delete;
  SwitchbladePerchModel& operator=(const SwitchbladePerchModel&) = delete;

  [[nodiscard]] const SwitchbladeParameters& parameters() const { return p_; }
  [[nodiscard]] const LagrangianSystem& system() const { return *system_; }
  /// The no-slip-only (NS) reduced system the controller is designed on (section 3.2.3).
  [[nodiscard]] const ReducedSystem& reduced() const { return *reduced_; }
  /// Plant: no slip (2.37) always; switched 0 = treads stuck (A_2), 1 = chassis stuck (A_3).
  [[nodiscard]] const SwitchedSystem& plant() const { return *plant_; }
  /// w from (φ, α) by the no-slip constraint (2.37).
  [[nodiscard]] double contactDistance(double phi, double alpha) const;
  [[nodiscard]] Eigen::Vector4d fullPositions(const Eigen::Vector3d& qr) const;
  /// μ_k m g r / sin α, the tread friction torque of eq. 2.33 (sin α floored at 0.05).
  [[nodiscard]] double treadFrictionNm(double alpha) const;
  /// θ* of eq. 3.7 at (φ*, α*). @throws std::invalid_argument if |sin θ*| > 1.
  [[nodiscard]] double thetaStar(double phi, double alpha) const;
  /// φ* at which the contact sits at w along the tread for α*.
  [[nodiscard]] double phiForContact(double w, double alpha) const;
  /// The stiction case of a mode vector: "NS", "T", "C" or "TC".
  [[nodiscard]] static const char* contactCase(const std::vector<SwitchMode>& modes);
  /// Modes of a stiction case name. @throws std::invalid_argument for other names.
  [[nodiscard]] static std::vector<SwitchMode> modesOf(const std::string& contact_case);

 private:
  SwitchbladeParameters p_;
  std::unique_ptr<LagrangianSystem> system_;
  std::unique_ptr<ReducedSystem> reduced_;
  std::unique_ptr<SwitchedSystem> plant_;
};

struct PerchDesignOptions {
  double h = 0.01;
  /// Section 3.2.3 weights on (φ, α, θ, φ̇, α̇, θ̇, ξ₁, ξ₂) with k = 1/8, l = 7/2.
  Eigen::VectorXd max_state;
  Eigen::Vector2d max_input{0.4, 0.25};
  /// Scale R at each schedule point so ‖K‖ equals the first point's (section 3.2.3); off for one
  /// point.
  bool equal_gain_norm = true;
  PerchDesignOptions();
};

/// Gains along φ* at constant α* (5 points in section 3.2.3), each with θ* of eq. 3.7, u* of
/// eqs. 3.5-3.6 and integral action on (φ − α, α − θ) (eq. 3.11, C of size 2 × 6).
ScheduledController designPerch(const SwitchbladePerchModel& model, double alpha_star,
                                const std::vector<double>& phi_stars,
                                const PerchDesignOptions& options = {});

}  // namespace rapid::robots

#include "robots/mip.h"

#include <array>
#include <cmath>
#include <stdexcept>
#include <vector>

#include "base/check.h"

namespace rapid::robots {

namespace {

constexpr base::FieldsOf kMipParameterFields{"MipParameters"};

}  // namespace

void MipParameters::validate() const {
  kMipParameterFields.positive(chassis_mass_kg, "chassis_mass_kg");
  kMipParameterFields.nonNegative(wheel_mass_kg, "wheel_mass_kg");
  kMipParameterFields.positive(wheel_radius_m, "wheel_radius_m");
  kMipParameterFields.positive(chassis_com_m, "chassis_com_m");
  kMipParameterFields.nonNegative(wheel_inertia_kgm2, "wheel_inertia_kgm2");
  kMipParameterFields.nonNegative(chassis_inertia_kgm2, "chassis_inertia_kgm2");
  kMipParameterFields.nonNegative(rotor_inertia_kgm2, "rotor_inertia_kgm2");
  kMipParameterFields.positive(motor.stall_torque_nm, "motor.stall_torque_nm");
  kMipParameterFields.nonNegative(motor.backemf_damping_nm_s, "motor.backemf_damping_nm_s");
  kMipParameterFields.nonNegative(motor.viscous_friction_nm_s, "motor.viscous_friction_nm_s");
  kMipParameterFields.nonNegative(motor.coulomb_friction_nm, "motor.coulomb_friction_nm");
  kMipParameterFields.positive(supply_v, "supply_v");
  kMipParameterFields.positive(gravity_mps2, "gravity_mps2");
  kMipParameterFields.nonNegative(encoder_counts_per_rev, "encoder_counts_per_rev");
  if (motor_count < 1) {
    throw std::invalid_argument("MipParameters::motor_count: expected >= 1, got " +
                                std::to_string(motor_count));
  }
}

MipParameters eyeFlingParameters(bool appendix_b_literal) {
  MipParameters p;
  p.name = appendix_b_literal ? "eyeFling (Appendix B, literal)" : "eyeFling (Appendix B)";
  p.chassis_mass_kg = 1.150;                                                           // line 137
  p.wheel_mass_kg = 2 * 0.064;                                                         // line 138
  p.wheel_radius_m = 0.141 / 2;                                                        // line 139
  p.chassis_com_m = p.wheel_radius_m;                                                  // line 140
  p.wheel_inertia_kgm2 = 0.5 * p.wheel_mass_kg * p.wheel_radius_m * p.wheel_radius_m;  // 141
  p.chassis_inertia_kgm2 = p.chassis_mass_kg * p.chassis_com_m * p.chassis_com_m;      // 142
  p.supply_v = 11.1;                                                                   // 143
  const double r_ohm = (3.4903 + 3.3826) / 2;                                          // line 146
  const double k = (0.1409 + 0.1455) / 2;                                              // line 147
  p.motor.stall_torque_nm = k * p.supply_v / r_ohm;  // line 148, eq. 2.8
  p.motor.backemf_damping_nm_s = k * k / r_ohm;      // line 149
  p.motor.inertia_kgm2 = 4.5894e-04;                 // line 150
  p.motor_count = 2;
  p.rotor_inertia_kgm2 = (appendix_b_literal ? 1 : p.motor_count) * p.motor.inertia_kgm2;
  p.gravity_mps2 = 9.81;  // line 152
  // Pololu 37D with the 64-count (quadrature) motor encoder, 18.75:1 gearbox.
  p.encoder_counts_per_rev = 64 * 18.75;
  return p;
}

MipParameters myMipParameters() {
  // ASSUMED values (not in the seed): a ~0.3 kg student robot with two micro gear motors.
  MipParameters p;
  p.name = "myMIP (assumed parameters)";
  p.chassis_mass_kg = 0.180;
  p.wheel_mass_kg = 2 * 0.016;
  p.wheel_radius_m = 0.034;
  p.chassis_com_m = 0.036;
  p.wheel_inertia_kgm2 = 0.5 * p.wheel_mass_kg * p.wheel_radius_m * p.wheel_radius_m;
  p.chassis_inertia_kgm2 = 2.6e-4;
  p.supply_v = 7.4;
  const double r_ohm = 5.0;
  const double k = 0.11;
  p.motor.stall_torque_nm = k * p.supply_v / r_ohm;
  p.motor.backemf_damping_nm_s = k * k / r_ohm;
  p.motor.inertia_kgm2 = 3.6e-5;
  p.motor_count = 2;
  p.rotor_inertia_kgm2 = p.motor_count * p.motor.inertia_kgm2;
  p.encoder_counts_per_rev = 3 * 4 * 35.0;  // 3-slot disc before a 35:1 gearbox (section 5.4.1)
  return p;
}

MipParameters mipPreset(std::string_view name) {
  if (name == "eyefling") return eyeFlingParameters(false);
  if (name == "eyefling-literal") return eyeFlingParameters(true);
  if (name == "mymip") return myMipParameters();
  throw std::invalid_argument("unknown robot '" + std::string(name) +
                              "': expected eyefling, eyefling-literal or mymip");
}

MipParameters withMotor(MipParameters p, const MotorParameters& motor) {
  MotorModelOptions o;
  o.supply_v = p.supply_v;
  p.motor = motorModelFrom(motor, o);
  p.rotor_inertia_kgm2 = p.motor_count * p.motor.inertia_kgm2;
  p.name += " with motor " + motor.model;
  return p;
}

MipModel::MipModel(MipParameters parameters) : p_(std::move(parameters)) {
  p_.validate();
  const double r = p_.wheel_radius_m;
  const double lc = p_.chassis_com_m;
  // Geometry only (Appendix B lines 21-27); the engine derives everything else.
  auto geometry = [r, lc](const auto& q) {
    using std::cos;
    using std::sin;
    using S = typename std::decay_t<decltype(q)>::Scalar;
    const S& gamma = q(0);
    const S& x = q(1);
    const S& phi = q(2);
    const S& theta = q(3);
    return std::array<PlanarPose<S>, 3>{{
        {x, S(r), phi},                                     // wheels
        {x - lc * sin(theta), r + lc * cos(theta), theta},  // chassis
        {x, S(r), gamma - theta},                           // rotors, relative angle
    }};
  };
  std::vector<BodySpec> bodies{{"wheels", p_.wheel_mass_kg, p_.wheel_inertia_kgm2},
                               {"chassis", p_.chassis_mass_kg, p_.chassis_inertia_kgm2},
                               {"rotors", 0.0, p_.rotor_inertia_kgm2}};
  system_ =
      std::make_unique<LagrangianSystem>(Dof<4>{}, std::move(bodies), geometry, p_.gravity_mps2);
  MotorCoupling m;
  m.motor = p_.motor;
  const double n = p_.motor_count;
  m.input_column = Eigen::Vector4d(n, 0.0, 0.0, -n);              // B of eq. 2.20
  m.relative_velocity = Eigen::RowVector4d(1.0, 0.0, 0.0, -1.0);  // ω = γ̇ − θ̇
  system_->addMotor(std::move(m));
  Eigen::MatrixXd a(2, 4);
  a << 0, 1, r, 0,  // no slip: ẋ + rφ̇ = 0
      1, 0, -1, 0;  // no backlash: γ̇ − φ̇ = 0 (eq. 2.21)
  reduced_ = std::make_unique<ReducedSystem>(*system_, NullSpaceConstraint(a),
                                             std::vector<int>{2, 3}, Eigen::Vector4d::Zero());
}

Eigen::Vector4d MipModel::derivative(const Eigen::Vector4d& x, double u,
                                     double push_force_n) const {
  const Eigen::Matrix<double, 1, 1> duty(u);
  Eigen::Vector4d xd;
  if (push_force_n == 0.0) {
    reduced_->stateDerivative(x, duty, DofVector(), true, xd);  // empty: no external force
    return xd;
  }
  // Generalised force of a horizontal force on the chassis centre of mass: Jᵀ F with
  // J = ∂(x − L_C sin θ)/∂q = (0, 1, 0, −L_C cos θ).
  const Eigen::Vector4d ext(0.0, push_force_n, 0.0,
                            -push_force_n * p_.chassis_com_m * std::cos(x(1)));
  reduced_->stateDerivative(x, duty, ext, true, xd);
  return xd;
}

double MipModel::energy(const Eigen::Vector4d& x) const {
  const Eigen::VectorXd q = reduced_->fullPositions(x.head<2>());
  const Eigen::VectorXd qd = reduced_->fullVelocities(x.tail<2>());
  return system_->kineticEnergy(q, qd) + system_->potentialEnergy(q);
}

Equilibrium MipModel::uprightEquilibrium() const {
  return reduced_->equilibriumInput(Eigen::Vector2d::Zero());
}

Linearization MipModel::linearizeUpright() const {
  const Equilibrium e = uprightEquilibrium();
  return reduced_->linearize(Eigen::Vector2d::Zero(), e.u);
}

MipController designMipController(const MipModel& model, const MipDesignOptions& options) {
  const Linearization lin = model.linearizeUpright();
  MipController c;
  c.a = lin.a;
  c.b = lin.b;
  c.sample_time_s = options.sample_time_s;
  const Eigen::MatrixXd q = brysonWeights(options.max_state);
  const Eigen::MatrixXd r = brysonWeights(Eigen::VectorXd::Constant(1, options.max_duty));
  const LqrResult plain =
      lqrd(lin.a, lin.b, q, r, Eigen::MatrixXd::Zero(4, 1), options.sample_time_s);
  c.k = -plain.k;  // Appendix B line 203: u = K x
  c.riccati_residual = plain.relative_residual;
  const DiscreteSystem d = c2d(lin.a, lin.b, options.sample_time_s);
  c.eigenvalues = eigenvalues(d.phi + d.gamma * c.k);

  Eigen::MatrixXd cphi = Eigen::MatrixXd::Zero(1, 4);
  cphi(0, 0) = 1.0;  // ξ̇ = φ (Appendix B line 184)
  const AugmentedSystem aug = augmentIntegral(lin.a, lin.b, cphi);
  Eigen::VectorXd max_i(5);
  max_i << options.max_state, options.max_integral;
  const LqrResult integ = lqrd(aug.a, aug.b, brysonWeights(max_i), r, Eigen::MatrixXd::Zero(5, 1),
                               options.sample_time_s);
  c.ki = -integ.k;
  c.riccati_residual_i = integ.relative_residual;
  const DiscreteSystem di = c2d(aug.a, aug.b, options.sample_time_s);
  c.eigenvalues_i = eigenvalues(di.phi + di.gamma * c.ki);
  return c;
}

}  // namespace rapid::robots

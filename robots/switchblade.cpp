#include "robots/switchblade.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>

#include "base/check.h"
#include "base/numeric.h"

namespace rapid::robots {

namespace {

constexpr base::FieldsOf kSwitchbladeParameterFields{"SwitchbladeParameters"};

using base::kPi;

double clampedAsin(double s, const char* what) {
  if (std::abs(s) > 1.0 + 1e-12) {
    throw std::invalid_argument(std::string(what) +
                                ": no balancing posture (sin = " + std::to_string(s) + ")");
  }
  return std::asin(std::clamp(s, -1.0, 1.0));
}

/// The two chassis motors of eq. 2.30 on q = (·, φ, α, θ): τ_S on φ − θ, τ_T on α − θ. `sign`
/// is +1 for B = [0 0; 1 0; 0 1; −1 −1] (2.4.1) and −1 for the perching B of eq. 2.32 with
/// Z on θ̇ − φ̇, θ̇ − α̇ (2.36); both describe the same motors.
void addChassisMotors(LagrangianSystem& sys, const SwitchbladeParameters& p, double sign) {
  MotorCoupling s{{p.sigma_S, p.zeta_S, 0, 0, 0},
                  sign * Eigen::Vector4d(0, 1, 0, -1),
                  sign * Eigen::RowVector4d(0, 1, 0, -1)};
  MotorCoupling t{{p.sigma_T, p.zeta_T, 0, 0, 0},
                  sign * Eigen::Vector4d(0, 0, 1, -1),
                  sign * Eigen::RowVector4d(0, 0, 1, -1)};
  sys.addMotor(std::move(s));
  sys.addMotor(std::move(t));
}

double maxEigenvalue(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, const Eigen::MatrixXd& k,
                     double h) {
  const DiscreteSystem d = c2d(a, b, h);
  return eigenvalues(d.phi + d.gamma * k).cwiseAbs().maxCoeff();
}

}  // namespace

void SwitchbladeParameters::validate() const {
  kSwitchbladeParameterFields.positive(m_C, "m_C");
  kSwitchbladeParameterFields.positive(m_T, "m_T");
  kSwitchbladeParameterFields.nonNegative(m_S, "m_S");
  kSwitchbladeParameterFields.positive(J_S, "J_S");
  kSwitchbladeParameterFields.positive(J_C, "J_C");
  kSwitchbladeParameterFields.positive(J_T, "J_T");
  kSwitchbladeParameterFields.nonNegative(J_SM, "J_SM");
  kSwitchbladeParameterFields.nonNegative(J_TM, "J_TM");
  kSwitchbladeParameterFields.positive(L_C, "L_C");
  kSwitchbladeParameterFields.positive(L_T, "L_T");
  kSwitchbladeParameterFields.nonNegative(L_0, "L_0");
  kSwitchbladeParameterFields.positive(r, "r");
  kSwitchbladeParameterFields.nonNegative(rho, "rho");
  kSwitchbladeParameterFields.positive(g, "g");
  kSwitchbladeParameterFields.positive(sigma_S, "sigma_S");
  kSwitchbladeParameterFields.nonNegative(zeta_S, "zeta_S");
  kSwitchbladeParameterFields.positive(sigma_T, "sigma_T");
  kSwitchbladeParameterFields.nonNegative(zeta_T, "zeta_T");
  kSwitchbladeParameterFields.nonNegative(mu_k, "mu_k");
  kSwitchbladeParameterFields.nonNegative(c_T, "c_T");
}

SwitchbladeBalanceModel::SwitchbladeBalanceModel(SwitchbladeParameters p, BalanceMode mode)
    : p_(std::move(p)), mode_(mode) {
  p_.validate();
  if (mode_ == BalanceMode::kC && !(p_.L_0 > p_.L_T)) {
    throw std::invalid_argument("Switchblade parameter L_0: C-balancing needs L_0 > L_T, got " +
                                std::to_string(p_.L_0));
  }
  const double r = p_.r, lc = p_.L_C, lt = p_.L_T, l0 = p_.L_0;
  const bool c_mode = mode_ == BalanceMode::kC;
  auto geometry = [r, lc, lt, l0, c_mode](const auto& q) {
    using std::cos;
    using std::sin;
    using S = typename std::decay_t<decltype(q)>::Scalar;
    const S &x = q(0), &phi = q(1), &alpha = q(2), &theta = q(3);
    std::array<PlanarPose<S>, 3> poses;
    if (!c_mode) {  // T_S, T_C, T_T of section 2.4.1
      poses[0] = {x, S(r), phi};
      poses[1] = {x - lc * sin(theta), r + lc * cos(theta), theta};
      poses[2] = {x - lt * sin(alpha), r + lt * cos(alpha), alpha};
    } else {  // on the distal sprocket: main axle at L_0 along α
      const S ax = x - l0 * sin(alpha), ay = r + l0 * cos(alpha);
      poses[0] = {ax, ay, phi};
      poses[1] = {ax - lc * sin(theta), ay + lc * cos(theta), theta};
      poses[2] = {x - (l0 - lt) * sin(alpha), r + (l0 - lt) * cos(alpha), alpha};
    }
    return poses;
  };
  system_ = std::make_unique<LagrangianSystem>(
      Dof<4>{},
      std::vector<BodySpec>{
          {"sprockets", p_.m_S, p_.J_S}, {"chassis", p_.m_C, p_.J_C}, {"treads", p_.m_T, p_.J_T}},
      geometry, p_.g);
  addChassisMotors(*system_, p_, 1.0);
  Eigen::MatrixXd a(1, 4);
  a << 1, r, 0, 0;  // eq. 2.25 (the distal sprocket turns with φ too: the tread couples them)
  reduced_ = std::make_unique<ReducedSystem>(*system_, NullSpaceConstraint(a),
                                             std::vector<int>{1, 2, 3}, Eigen::Vector4d::Zero());
  std::vector<SwitchedConstraint> contacts;
  if (!c_mode) {
    SwitchedConstraint ground;
    ground.name = "tread on ground";
    ground.kind = SwitchKind::kContact;
    ground.row = Eigen::RowVector4d(0, 0, 1, 0);
    ground.limit = kPi / 2;  // the tread assembly lies flat: α cannot exceed π/2
    contacts.push_back(std::move(ground));
  }
  plant_ = std::make_unique<SwitchedSystem>(*system_, a, std::move(contacts));
}

Eigen::Vector4d SwitchbladeBalanceModel::fullPositions(const Eigen::Vector3d& qr) const {
  return Eigen::Vector4d(-p_.r * qr(0), qr(0), qr(1), qr(2));
}

double SwitchbladeBalanceModel::vThetaStar(double alpha_star) const {
  return clampedAsin(-p_.m_T * p_.L_T * std::sin(alpha_star) / (p_.m_C * p_.L_C), "V-balance");
}

double SwitchbladeBalanceModel::cAlphaStar(double theta_star) const {
  // Centre of mass over the distal sprocket: [m_T(L_0 − L_T) + (m_S + m_C)L_0] sin α*
  // + m_C L_C sin θ* = 0 (eq. 3.2 in these coordinates).
  const double arm = p_.m_T * (p_.L_0 - p_.L_T) + (p_.m_S + p_.m_C) * p_.L_0;
  return clampedAsin(-p_.m_C * p_.L_C * std::sin(theta_star) / arm, "C-balance");
}

namespace {

/// The two points around p and the weight of the second (the ends clamp: both the same point).
struct Bracket {
  const GainPoint* a;
  const GainPoint* b;
  double w;
};

Bracket bracketOf(const std::vector<GainPoint>& points, double p) {
  if (points.empty()) throw std::logic_error("ScheduledController: no points");
  if (points.size() == 1 || p <= points.front().parameter) {
    return {&points.front(), &points.front(), 0.0};
  }
  if (p >= points.back().parameter) return {&points.back(), &points.back(), 0.0};
  std::size_t hi = 1;
  while (points[hi].parameter < p) ++hi;
  const GainPoint &a = points[hi - 1], &b = points[hi];
  return {&a, &b, (p - a.parameter) / (b.parameter - a.parameter)};
}

}  // namespace

void ScheduledController::at(double p, Eigen::VectorXd& qr, Eigen::VectorXd& u,
                             Eigen::MatrixXd& k) const {
  const auto [a, b, w] = bracketOf(points, p);
  qr = (1.0 - w) * a->qr + w * b->qr;
  u = (1.0 - w) * a->u + w * b->u;
  k = (1.0 - w) * a->k + w * b->k;
}

void ScheduledController::observerAt(double p, Eigen::MatrixXd& phi, Eigen::MatrixXd& gamma,
                                     Eigen::MatrixXd& m) const {
  if (observer_output.size() == 0) throw std::logic_error("ScheduledController: no observer");
  const auto [a, b, w] = bracketOf(points, p);
  phi = (1.0 - w) * a->phi + w * b->phi;
  gamma = (1.0 - w) * a->gamma + w * b->gamma;
  m = (1.0 - w) * a->observer_gain + w * b->observer_gain;
}

void ScheduledController::addKalmanObserver(const ObserverDesign& d) {
  for (const GainPoint& g : points) {
    if (g.phi.size() == 0 || g.gamma.size() == 0) {
      throw std::invalid_argument("addKalmanObserver: the point at parameter " +
                                  std::to_string(g.parameter) + " has no discrete model");
    }
    const Eigen::Index ny = d.output.rows();
    if (d.output.cols() != g.phi.rows() || d.input_noise.rows() != g.gamma.cols() ||
        d.input_noise.cols() != g.gamma.cols() || d.measurement_noise.rows() != ny ||
        d.measurement_noise.cols() != ny) {
      throw std::invalid_argument(
          "addKalmanObserver: expected C n_y x " + std::to_string(g.phi.rows()) + ", W_u " +
          std::to_string(g.gamma.cols()) + " square, V n_y square; got C " + std::to_string(ny) +
          "x" + std::to_string(d.output.cols()) + ", W_u " + std::to_string(d.input_noise.rows()) +
          "x" + std::to_string(d.input_noise.cols()) + ", V " +
          std::to_string(d.measurement_noise.rows()) + "x" +
          std::to_string(d.measurement_noise.cols()));
    }
  }
  for (GainPoint& g : points) {
    const Eigen::MatrixXd w = g.gamma * d.input_noise * g.gamma.transpose();
    const KalmanResult kf = dlqe(g.phi, d.output, 0.5 * (w + w.transpose()), d.measurement_noise);
    g.observer_gain = kf.m;
    const Eigen::Index n = g.phi.rows();
    const Eigen::MatrixXd error = (Eigen::MatrixXd::Identity(n, n) - kf.m * d.output) * g.phi;
    g.max_observer_eigenvalue = eigenvalues(error).cwiseAbs().maxCoeff();
  }
  observer_output = d.output;
}

namespace {

Eigen::VectorXd vBrysonMaxima() {
  Eigen::VectorXd m(6);
  m << 3 * kPi, 1.0 / 8, 1.0 / 8, 8 * kPi, 3.5, 3.5;  // section 3.2.1
  return m;
}

GainPoint balancePoint(const SwitchbladeBalanceModel& model, const Eigen::Vector3d& qr,
                       double parameter, double h) {
  const Equilibrium e = model.reduced().equilibriumInput(qr);
  const Linearization lin = model.reduced().linearize(qr, e.u);
  const Eigen::MatrixXd q = brysonWeights(vBrysonMaxima());
  const Eigen::MatrixXd r = brysonWeights(Eigen::Vector2d(0.25, 0.5));
  const LqrResult l = lqrd(lin.a, lin.b, q, r, Eigen::MatrixXd::Zero(6, 2), h);
  GainPoint g;
  g.parameter = parameter;
  g.qr = qr;
  g.u = e.u;
  g.k = -l.k;
  g.max_closed_loop_eigenvalue = maxEigenvalue(lin.a, lin.b, g.k, h);
  return g;
}

}  // namespace

ScheduledController designVBalance(const SwitchbladeBalanceModel& model, double h) {
  ScheduledController c;
  c.sample_time_s = h;
  c.points.push_back(balancePoint(model, Eigen::Vector3d::Zero(), 0.0, h));
  return c;
}

ScheduledController designCBalance(const SwitchbladeBalanceModel& model, int n_points, double h) {
  if (model.mode() != BalanceMode::kC) {
    throw std::invalid_argument("designCBalance: the model is not in C-balancing mode");
  }
  if (n_points < 2) {
    throw std::invalid_argument("designCBalance: expected >= 2 points, got " +
                                std::to_string(n_points));
  }
  ScheduledController c;
  c.sample_time_s = h;
  for (int i = 0; i < n_points; ++i) {
    const double theta = kPi * i / (n_points - 1);
    const Eigen::Vector3d qr(0.0, model.cAlphaStar(theta), theta);
    c.points.push_back(balancePoint(model, qr, theta, h));
  }
  return c;
}

SwitchbladePerchModel::SwitchbladePerchModel(SwitchbladeParameters p) : p_(std::move(p)) {
  p_.validate();
  const double r = p_.r, rho = p_.rho, lt = p_.L_T, lc = p_.L_C;
  // The sprocket P = (w sin α + (r+ρ) cos α, (r+ρ) sin α − w cos α) seen from the edge centre:
  // the kinetic energies of section 2.4.3 (robots/README.md, erratum list item 8).
  auto geometry = [r, rho, lt, lc](const auto& q) {
    using std::cos;
    using std::sin;
    using S = typename std::decay_t<decltype(q)>::Scalar;
    const S &w = q(0), &phi = q(1), &alpha = q(2), &theta = q(3);
    const S px = w * sin(alpha) + (r + rho) * cos(alpha);
    const S py = (r + rho) * sin(alpha) - w * cos(alpha);
    return std::array<PlanarPose<S>, 5>{{{px, py, phi},
                                         {px - lt * sin(alpha), py + lt * cos(alpha), alpha},
                                         {px - lc * sin(theta), py + lc * cos(theta), theta},
                                         {S(0.0), S(0.0), phi - theta},
                                         {S(0.0), S(0.0), alpha - theta}}};
  };
  system_ =
      std::make_unique<LagrangianSystem>(Dof<4>{},
                                         std::vector<BodySpec>{{"sprockets", p_.m_S, p_.J_S},
                                                               {"treads", p_.m_T, p_.J_T},
                                                               {"chassis", p_.m_C, p_.J_C},
                                                               {"sprocket motors", 0, p_.J_SM},
                                                               {"tread motors", 0, p_.J_TM}},
                                         geometry, p_.g);
  addChassisMotors(*system_, p_, -1.0);  // B of eq. 2.32, Z of eq. 2.36
  Eigen::MatrixXd a1(1, 4);
  a1 << 1, r, -(r + rho), 0;  // A_1, d/dt of eq. 2.37
  reduced_ =
      std::make_unique<ReducedSystem>(*system_, NullSpaceConstraint(a1), std::vector<int>{1, 2, 3},
                                      Eigen::Vector4d(r * kPi / 2, 0.0, kPi / 2, 0.0));
  SwitchedConstraint treads;
  treads.name = "treads on tread assemblies";
  treads.kind = SwitchKind::kStiction;
  treads.row = Eigen::RowVector4d(0, 1, -1, 0);  // A_2: φ̇ = α̇
  const double level = p_.mu_k * p_.totalMass() * p_.g * p_.r;
  treads.friction_level = [level](const VectorView& q) {
    return level / std::max(std::sin(q(2)), 0.05);  // eq. 2.33
  };
  SwitchedConstraint chassis;
  chassis.name = "chassis on tread assemblies";
  chassis.kind = SwitchKind::kStiction;
  chassis.row = Eigen::RowVector4d(0, 0, 1, -1);  // A_3: α̇ = θ̇
  const double ct = p_.c_T;
  chassis.friction_level = [ct](const VectorView&) { return ct; };
  plant_ = std::make_unique<SwitchedSystem>(
      *system_, a1, std::vector<SwitchedConstraint>{std::move(treads), std::move(chassis)});
}

double SwitchbladePerchModel::contactDistance(double phi, double alpha) const {
  return -p_.r * (phi - alpha) - p_.rho * (kPi / 2 - alpha);  // eq. 2.37
}

Eigen::Vector4d SwitchbladePerchModel::fullPositions(const Eigen::Vector3d& qr) const {
  return Eigen::Vector4d(contactDistance(qr(0), qr(1)), qr(0), qr(1), qr(2));
}

double SwitchbladePerchModel::treadFrictionNm(double alpha) const {
  return p_.mu_k * p_.totalMass() * p_.g * p_.r / std::max(std::sin(alpha), 0.05);
}

double SwitchbladePerchModel::thetaStar(double phi, double alpha) const {
  const double m = p_.totalMass(), w = contactDistance(phi, alpha);
  const double s = (m * p_.r * std::cos(alpha) - (p_.m_T * p_.L_T - m * w) * std::sin(alpha)) /
                   (p_.m_C * p_.L_C);  // eq. 3.7
  return clampedAsin(s, "perching (eq. 3.7)");
}

double SwitchbladePerchModel::phiForContact(double w, double alpha) const {
  return alpha - (w + p_.rho * (kPi / 2 - alpha)) / p_.r;
}

const char* SwitchbladePerchModel::contactCase(const std::vector<SwitchMode>& modes) {
  const bool t = !modes.empty() && modes[0].engaged;
  const bool c = modes.size() > 1 && modes[1].engaged;
  return t ? (c ? "TC" : "T") : (c ? "C" : "NS");
}

std::vector<SwitchMode> SwitchbladePerchModel::modesOf(const std::string& contact_case) {
  std::vector<SwitchMode> m(2);
  if (contact_case == "NS") return m;
  if (contact_case == "T") {
    m[0].engaged = true;
  } else if (contact_case == "C") {
    m[1].engaged = true;
  } else if (contact_case == "TC") {
    m[0].engaged = m[1].engaged = true;
  } else {
    throw std::invalid_argument("unknown stiction case '" + contact_case +
                                "': expected NS, T, C or TC");
  }
  return m;
}

PerchDesignOptions::PerchDesignOptions() : max_state(8) {
  const double k = 1.0 / 8, l = 7.0 / 2;
  max_state << k, k, k, kPi, l, l, 4.0 / 5, 7.0 / 5;  // section 3.2.3
}

ScheduledController designPerch(const SwitchbladePerchModel& model, double alpha_star,
                                const std::vector<double>& phi_stars, const PerchDesignOptions& o) {
  if (phi_stars.empty()) throw std::invalid_argument("designPerch: no schedule points");
  if (o.max_state.size() != 8) {
    throw std::invalid_argument("designPerch: max_state has " + std::to_string(o.max_state.size()) +
                                " entries, expected 8");
  }
  Eigen::MatrixXd cmat = Eigen::MatrixXd::Zero(2, 6);
  cmat(0, 0) = 1;  // ξ̇₁ = (φ − α) − (φ* − α*)
  cmat(0, 1) = -1;
  cmat(1, 1) = 1;  // ξ̇₂ = (α − θ) − (α* − θ*)
  cmat(1, 2) = -1;
  const Eigen::MatrixXd q = brysonWeights(o.max_state);
  const Eigen::MatrixXd r0 = brysonWeights(o.max_input);
  ScheduledController c;
  c.sample_time_s = o.h;
  double target_norm = 0.0;
  for (std::size_t i = 0; i < phi_stars.size(); ++i) {
    const double phi = phi_stars[i];
    const Eigen::Vector3d qr(phi, alpha_star, model.thetaStar(phi, alpha_star));
    const Equilibrium e = model.reduced().equilibriumInput(qr);
    const Linearization lin = model.reduced().linearize(qr, e.u);
    const AugmentedSystem aug = augmentIntegral(lin.a, lin.b, cmat);
    const Eigen::MatrixXd n = Eigen::MatrixXd::Zero(8, 2);
    auto gain = [&](double scale) {
      const LqrResult l = lqrd(aug.a, aug.b, q, scale * r0, n, o.h);
      Eigen::MatrixXd k_seed = -l.k;
      return k_seed;
    };
    Eigen::MatrixXd k = gain(1.0);
    if (i == 0 || !o.equal_gain_norm) {
      if (i == 0) target_norm = k.norm();
    } else {
      // ‖K‖ falls as R grows: bisect log(scale) for ‖K‖ = the first point's norm.
      double lo = std::log(1e-4), hi = std::log(1e4);
      for (int it = 0; it < 50; ++it) {
        const double mid = 0.5 * (lo + hi);
        (gain(std::exp(mid)).norm() > target_norm ? lo : hi) = mid;
      }
      k = gain(std::exp(0.5 * (lo + hi)));
    }
    GainPoint g;
    g.parameter = phi;
    g.qr = qr;
    g.u = e.u;
    g.k = k;
    g.max_closed_loop_eigenvalue = maxEigenvalue(aug.a, aug.b, k, o.h);
    c.points.push_back(std::move(g));
  }
  std::sort(c.points.begin(), c.points.end(),
            [](const GainPoint& a, const GainPoint& b) { return a.parameter < b.parameter; });
  return c;
}

}  // namespace rapid::robots

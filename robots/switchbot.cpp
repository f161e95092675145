#include "robots/switchbot.h"

#include <array>
#include <cmath>
#include <stdexcept>
#include <string>

#include "base/check.h"
#include "base/numeric.h"

namespace rapid::robots {

namespace {

constexpr base::FieldsOf kSwitchbotParameterFields{"SwitchbotParameters"};

using base::kPi;

MotorModel motor(double sigma, double zeta) {
  MotorModel m;
  m.stall_torque_nm = sigma;
  m.backemf_damping_nm_s = zeta;
  return m;
}

GainPoint lqrPoint(const ReducedSystem& red, const Eigen::Vector4d& qr, double parameter,
                   const StandDesignOptions& o) {
  const Equilibrium e = red.equilibriumInput(qr);
  const Linearization lin = red.linearize(qr, e.u);
  const LqrResult l = lqrd(lin.a, lin.b, brysonWeights(o.max_state), brysonWeights(o.max_input),
                           Eigen::MatrixXd::Zero(8, 3), o.h);
  GainPoint g;
  g.parameter = parameter;
  g.qr = qr;
  g.u = e.u;
  g.k = -l.k;  // seed sign: u = K x̃ + u*
  const DiscreteSystem d = c2d(lin.a, lin.b, o.h);
  g.max_closed_loop_eigenvalue = eigenvalues(d.phi + d.gamma * g.k).cwiseAbs().maxCoeff();
  g.phi = d.phi;  // the model the sensed loop's observer predicts with (robots/switchbot_sim.h)
  g.gamma = d.gamma;
  return g;
}

}  // namespace

void SwitchbotParameters::validate() const {
  kSwitchbotParameterFields.nonNegative(m_P, "m_P");
  kSwitchbotParameterFields.positive(m_L, "m_L");
  kSwitchbotParameterFields.positive(m_U, "m_U");
  kSwitchbotParameterFields.positive(m_B, "m_B");
  kSwitchbotParameterFields.positive(J_P, "J_P");
  kSwitchbotParameterFields.positive(J_L, "J_L");
  kSwitchbotParameterFields.positive(J_U, "J_U");
  kSwitchbotParameterFields.positive(J_B, "J_B");
  kSwitchbotParameterFields.positive(L_L, "L_L");
  kSwitchbotParameterFields.positive(L_K, "L_K");
  kSwitchbotParameterFields.positive(L_U, "L_U");
  kSwitchbotParameterFields.positive(L_H, "L_H");
  kSwitchbotParameterFields.positive(L_B, "L_B");
  kSwitchbotParameterFields.positive(r, "r");
  kSwitchbotParameterFields.positive(g, "g");
  kSwitchbotParameterFields.positive(sigma_P, "sigma_P");
  kSwitchbotParameterFields.nonNegative(zeta_P, "zeta_P");
  kSwitchbotParameterFields.positive(sigma_K, "sigma_K");
  kSwitchbotParameterFields.nonNegative(zeta_K, "zeta_K");
  kSwitchbotParameterFields.positive(sigma_H, "sigma_H");
  kSwitchbotParameterFields.nonNegative(zeta_H, "zeta_H");
}

Switchbot4Model::Switchbot4Model(SwitchbotParameters p, bool half)
    : p_(std::move(p)), side_(half ? 1.0 : 2.0), body_(half ? 0.5 : 1.0) {
  p_.validate();
  const double r = p_.r, ll = p_.L_L, lk = p_.L_K, lu = p_.L_U, lh = p_.L_H, lb = p_.L_B;
  // T_P, T_L, T_U, T_B of section 2.4.4.
  auto geometry = [r, ll, lk, lu, lh, lb](const auto& q) {
    using std::cos;
    using std::sin;
    using S = typename std::decay_t<decltype(q)>::Scalar;
    const S &x = q(0), &phi = q(1), &alpha = q(2), &gamma = q(3), &theta = q(4);
    const S kx = x - lk * sin(alpha), ky = r + lk * cos(alpha);    // knee
    const S hx = kx - lh * sin(gamma), hy = ky + lh * cos(gamma);  // hip
    return std::array<PlanarPose<S>, 4>{{{x, S(r), phi},
                                         {x - ll * sin(alpha), r + ll * cos(alpha), alpha},
                                         {kx - lu * sin(gamma), ky + lu * cos(gamma), gamma},
                                         {hx - lb * sin(theta), hy + lb * cos(theta), theta}}};
  };
  const double n = side_;
  system_ = std::make_unique<LagrangianSystem>(
      Dof<5>{},
      std::vector<BodySpec>{{"pulleys", n * p_.m_P, n * p_.J_P},
                            {"lower legs", n * p_.m_L, n * p_.J_L},
                            {"upper legs", n * p_.m_U, n * p_.J_U},
                            {"body", body_ * p_.m_B, body_ * p_.J_B}},
      geometry, p_.g);
  using V5 = Eigen::Matrix<double, 5, 1>;
  using R5 = Eigen::Matrix<double, 1, 5>;
  // B of eq. 2.43 and Z of eq. 2.45 (Σ = diag(2σ_P, 2σ_K, 2σ_H) for both sides).
  system_->addMotor({motor(n * p_.sigma_P, n * p_.zeta_P), (V5() << 0, 1, 0, 0, 0).finished(),
                     (R5() << 0, 1, -1, 0, 0).finished()});
  system_->addMotor({motor(n * p_.sigma_K, n * p_.zeta_K), (V5() << 0, 0, 1, -1, 0).finished(),
                     (R5() << 0, 0, 1, -1, 0).finished()});
  system_->addMotor({motor(n * p_.sigma_H, n * p_.zeta_H), (V5() << 0, 0, 0, 1, -1).finished(),
                     (R5() << 0, 0, 0, 1, -1).finished()});
  Eigen::MatrixXd a(1, 5);
  a << 1, r, 0, 0, 0;  // eq. 2.46
  reduced_ = std::make_unique<ReducedSystem>(*system_, NullSpaceConstraint(a),
                                             std::vector<int>{1, 2, 3, 4}, V5::Zero());
  SwitchedConstraint kneel;
  kneel.name = "lower legs on ground";
  kneel.kind = SwitchKind::kContact;
  kneel.row = (R5() << 0, 0, 1, 0, 0).finished();
  kneel.limit = kPi / 2;
  plant_ = std::make_unique<SwitchedSystem>(*system_, a, std::vector<SwitchedConstraint>{kneel});
}

Eigen::VectorXd Switchbot4Model::fullPositions(const Eigen::Vector4d& qr) const {
  Eigen::VectorXd q(5);
  q << -p_.r * qr(0), qr;
  return q;
}

double Switchbot4Model::gammaStar(double alpha, double theta) const {
  // Σ m x = 0 over the pulleys: the lower, upper legs (n per side) and the body.
  const double n = side_, mb = body_ * p_.m_B;
  const double num = (n * p_.m_L * p_.L_L + (n * p_.m_U + mb) * p_.L_K) * std::sin(alpha) +
                     mb * p_.L_B * std::sin(theta);
  const double s = -num / (n * p_.m_U * p_.L_U + mb * p_.L_H);
  if (std::abs(s) > 1.0) {
    throw std::invalid_argument(
        "Switchbot: no posture with the centre of mass over the pulleys "
        "at alpha = " +
        std::to_string(alpha) + ", theta = " + std::to_string(theta) +
        " (sin gamma = " + std::to_string(s) + ")");
  }
  return std::asin(s);
}

Switchbot7Model::Switchbot7Model(SwitchbotParameters p, double stabilisation_rad_s)
    : p_(std::move(p)) {
  if (!(stabilisation_rad_s >= 0.0)) {
    throw std::invalid_argument("Switchbot7Model: stabilisation expected >= 0 rad/s");
  }
  p_.validate();
  const double r = p_.r, ll = p_.L_L, lk = p_.L_K, lu = p_.L_U, lh = p_.L_H, lb = p_.L_B;
  // T_PR … T_B of section 2.4.4, seven degrees of freedom.
  auto geometry = [r, ll, lk, lu, lh, lb](const auto& q) {
    using std::cos;
    using std::sin;
    using S = typename std::decay_t<decltype(q)>::Scalar;
    const S &phr = q(0), &phl = q(1), &ar = q(2), &al = q(3), &gr = q(4), &gl = q(5), &th = q(6);
    const S prx = -r * phr, pry = S(r);
    const S krx = prx - lk * sin(ar), kry = pry + lk * cos(ar);
    const S hx = krx - lh * sin(gr), hy = kry + lh * cos(gr);
    const S klx = hx + lh * sin(gl), kly = hy - lh * cos(gl);  // left knee below the hip
    const S plx = klx + lk * sin(al), ply = kly - lk * cos(al);
    return std::array<PlanarPose<S>, 7>{{{prx, pry, phr},
                                         {plx, ply, phl},
                                         {prx - ll * sin(ar), pry + ll * cos(ar), ar},
                                         {plx - ll * sin(al), ply + ll * cos(al), al},
                                         {krx - lu * sin(gr), kry + lu * cos(gr), gr},
                                         {hx + (lh - lu) * sin(gl), hy - (lh - lu) * cos(gl), gl},
                                         {hx - lb * sin(th), hy + lb * cos(th), th}}};
  };
  system_ =
      std::make_unique<LagrangianSystem>(Dof<7>{},
                                         std::vector<BodySpec>{{"right pulley", p_.m_P, p_.J_P},
                                                               {"left pulley", p_.m_P, p_.J_P},
                                                               {"right lower leg", p_.m_L, p_.J_L},
                                                               {"left lower leg", p_.m_L, p_.J_L},
                                                               {"right upper leg", p_.m_U, p_.J_U},
                                                               {"left upper leg", p_.m_U, p_.J_U},
                                                               {"body", p_.m_B, p_.J_B}},
                                         geometry, p_.g);
  auto unit = [](int i) { return Eigen::VectorXd::Unit(7, i); };
  // B of eq. 2.53, Σ and Z of eq. 2.54 (Σ = diag(σ_P, σ_P, σ_K, σ_K, σ_H, σ_H)).
  const int pairs[6][2] = {{0, 2}, {1, 3}, {2, 4}, {3, 5}, {4, 6}, {5, 6}};
  for (int k = 0; k < 6; ++k) {
    const double sigma = k < 2 ? p_.sigma_P : (k < 4 ? p_.sigma_K : p_.sigma_H);
    const double zeta = k < 2 ? p_.zeta_P : (k < 4 ? p_.zeta_K : p_.zeta_H);
    const Eigen::VectorXd rel = unit(pairs[k][0]) - unit(pairs[k][1]);
    const Eigen::VectorXd col = k < 2 ? unit(pairs[k][0]) : rel;  // pulleys: reaction out of plane
    system_->addMotor({motor(sigma, zeta), col, rel.transpose()});
  }
  const double w = stabilisation_rad_s;
  constraint_.evaluate = [lk, lh, r, w](const VectorView& q, const VectorView& qd, DofMatrix& a,
                                        DofVector& b) {
    const double sar = std::sin(q(2)), sal = std::sin(q(3)), sgr = std::sin(q(4)),
                 sgl = std::sin(q(5));
    const double car = std::cos(q(2)), cal = std::cos(q(3)), cgr = std::cos(q(4)),
                 cgl = std::cos(q(5));
    const double ar2 = qd(2) * qd(2), al2 = qd(3) * qd(3), gr2 = qd(4) * qd(4), gl2 = qd(5) * qd(5);
    a.setZero(2, 7);
    b.resize(2);
    // Eq. 2.56 (b_y's "L_G" is L_H).
    a.row(0) << 0, 0, -lk * sar, lk * sal, -lh * sgr, lh * sgl, 0;
    b(0) = lk * ar2 * car - lk * al2 * cal + lh * gr2 * cgr - lh * gl2 * cgl;
    // Eq. 2.58 (b_x's "L + K" is L_K).
    a.row(1) << -r, r, -lk * car, lk * cal, -lh * cgr, lh * cgl, 0;
    b(1) = -lk * ar2 * sar - lh * gr2 * sgr + lh * gl2 * sgl + lk * al2 * sal;
    if (w > 0.0) {
      // c(q) whose gradients are A_y and A_x (eqs. 2.56-2.57 before differentiation).
      const Eigen::Vector2d c(lk * (car - cal) + lh * (cgr - cgl),
                              -r * q(0) + r * q(1) - lk * sar + lk * sal - lh * sgr + lh * sgl);
      b -= 2.0 * w * (a * qd) + w * w * c;
    }
  };
  plant_ = std::make_unique<SwitchedSystem>(*system_, Eigen::MatrixXd(0, 7),
                                            std::vector<SwitchedConstraint>{}, constraint_);
}

Eigen::Vector2d Switchbot7Model::constraintResidual(const Eigen::VectorXd& q) const {
  system_->checkSize(q, "q");
  const double lk = p_.L_K, lh = p_.L_H, r = p_.r;
  const double dy = lk * (std::cos(q(2)) - std::cos(q(3))) + lh * (std::cos(q(4)) - std::cos(q(5)));
  const double dx = -r * q(1) - (-r * q(0) - lk * std::sin(q(2)) - lh * std::sin(q(4)) +
                                 lh * std::sin(q(5)) + lk * std::sin(q(3)));  // eq. 2.57
  return Eigen::Vector2d(dy, dx);
}

double Switchbot7Model::phiLeftStar(double phi_r, double alpha_r, double gamma_r) const {
  return phi_r + 2.0 / p_.r * (p_.L_K * std::sin(alpha_r) + p_.L_H * std::sin(gamma_r));  // 3.13
}

StandDesignOptions::StandDesignOptions() : max_state(8) {
  // Assumed maxima (the seed prints none for Switchbot): the Switchblade V values of section
  // 3.2.1 for φ and the rates, 1/8 rad on the three link angles.
  max_state << 3 * kPi, 0.125, 0.125, 0.125, 8 * kPi, 3.5, 3.5, 3.5;
}

ScheduledController designStand(const Switchbot4Model& model, const StandDesignOptions& o) {
  if (o.points < 2) throw std::invalid_argument("designStand: expected >= 2 points");
  ScheduledController c;
  c.sample_time_s = o.h;
  for (int i = 0; i < o.points; ++i) {
    const double s = static_cast<double>(i) / (o.points - 1);
    const double alpha = kPi / 2 + s * (o.alpha_end_rad - kPi / 2);
    const double theta = -kPi / 2 * (1.0 - s);
    const Eigen::Vector4d qr(0.0, alpha, model.gammaStar(alpha, theta), theta);
    c.points.push_back(lqrPoint(model.reduced(), qr, s, o));
  }
  return c;
}

ScheduledController designMoonwalk(const Switchbot4Model& half_model, const StandDesignOptions& o) {
  ScheduledController c;
  c.sample_time_s = o.h;
  for (int i = 0; i < 5; ++i) {
    const double alpha = -0.25 + 0.125 * i;
    const Eigen::Vector4d qr(0.0, alpha, half_model.gammaStar(alpha, 0.0), 0.0);
    c.points.push_back(lqrPoint(half_model.reduced(), qr, alpha, o));
  }
  return c;
}

}  // namespace rapid::robots

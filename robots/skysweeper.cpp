#include "robots/skysweeper.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <stdexcept>
#include <vector>

#include "base/check.h"
#include "base/numeric.h"
#include "robots/projected_dynamics.h"

namespace rapid::robots {

namespace {

using base::kPi;

template <class S>
using Vec5T = Eigen::Matrix<S, 5, 1>;
template <class S>
using BasisT = Eigen::Matrix<S, 5, Eigen::Dynamic, 0, 5, 5>;

/// The link swap φ: the coordinates the seed's equations take when clamp 2 is read as clamp 1,
/// φ(q) = (x_c2, y_c2, α + π, γ + π, θ + π). An involution modulo 2π.
template <class S>
Vec5T<S> mirror(const Vec5T<S>& q, double l) {
  using std::cos;
  using std::sin;
  Vec5T<S> m;
  m(0) = q(0) + 2.0 * l * (sin(q(2)) + sin(q(4)));
  m(1) = q(1) - 2.0 * l * (cos(q(2)) + cos(q(4)));
  m(2) = q(4) + kPi;
  m(3) = q(3) + kPi;
  m(4) = q(2) + kPi;
  return m;
}

/// ∂φ/∂q at q.
template <class S>
Eigen::Matrix<S, 5, 5> mirrorJacobian(const Vec5T<S>& q, double l) {
  using std::cos;
  using std::sin;
  Eigen::Matrix<S, 5, 5> j = Eigen::Matrix<S, 5, 5>::Zero();
  j(0, 0) = S(1.0);
  j(0, 2) = 2.0 * l * cos(q(2));
  j(0, 4) = 2.0 * l * cos(q(4));
  j(1, 1) = S(1.0);
  j(1, 2) = 2.0 * l * sin(q(2));
  j(1, 4) = 2.0 * l * sin(q(4));
  j(2, 4) = S(1.0);
  j(3, 3) = S(1.0);
  j(4, 2) = S(1.0);
  return j;
}

int rank(ClampState s) {
  return static_cast<int>(s);
}

/// The seed's configuration a mirrored one is read as (clamps swapped).
ClampConfig baseOf(ClampConfig c) {
  return isMirroredConfig(c) ? ClampConfig{c.clamp2, c.clamp1} : c;
}

/// Columns spanning null(A) for the seed's six configurations (clamp 1 at least as constrained
/// as clamp 2), in the seed's coordinates. The one q-dependent column, (0, 0, −sin α, 0, sin θ),
/// keeps clamp 2 on the cable (2L sin θ·θ̇ + 2L sin α·α̇ = 0); the seed writes it divided by
/// sin θ (S_PR, S_RR), which is the same direction wherever sin θ > 0 and is singular at sin θ = 0.
template <class S>
BasisT<S> baseSpanning(ClampConfig base, const Vec5T<S>& q) {
  using std::sin;
  auto unit = [](int i) {
    Vec5T<S> e = Vec5T<S>::Zero();
    e(i) = S(1.0);
    return e;
  };
  auto along_cable = [&] {
    Vec5T<S> n = Vec5T<S>::Zero();
    n(2) = -sin(q(4));
    n(4) = sin(q(2));
    return n;
  };
  const auto c1 = base.clamp1, c2 = base.clamp2;
  BasisT<S> s;
  using CS = ClampState;
  if (c1 == CS::kOpen) {  // OO
    s = Eigen::Matrix<S, 5, 5>::Identity();
  } else if (c1 == CS::kRolling && c2 == CS::kOpen) {  // RO: y = 0
    s.resize(5, 4);
    s << unit(0), unit(2), unit(3), unit(4);
  } else if (c1 == CS::kPivoting && c2 == CS::kOpen) {  // PO: y = 0, ẋ = 0
    s.resize(5, 3);
    s << unit(2), unit(3), unit(4);
  } else if (c1 == CS::kRolling && c2 == CS::kRolling) {  // RR
    s.resize(5, 3);
    s << unit(0), unit(3), along_cable();
  } else if (c1 == CS::kPivoting && c2 == CS::kRolling) {  // PR
    s.resize(5, 2);
    s << unit(3), along_cable();
  } else {  // PP: only the SEA shaft moves (links not collinear)
    s.resize(5, 1);
    s << unit(3);
  }
  return s;
}

/// Spanning columns for any configuration: the mirrored ones through the coordinate
/// transformation, S(q) = ∂φ/∂q|_{φ(q)} · S_base(φ(q)) (φ∘φ = id, so that Jacobian is the
/// inverse of ∂φ/∂q at q and A(q)·S(q) = A_base(φ(q))·S_base(φ(q)) = 0).
template <class S>
BasisT<S> spanning(ClampConfig c, const Vec5T<S>& q, double l) {
  if (!isMirroredConfig(c)) return baseSpanning(c, q);
  const Vec5T<S> qm = mirror(q, l);
  return mirrorJacobian(qm, l) * baseSpanning(baseOf(c), qm);
}

/// The Jacobian row of a clamp coordinate (clamp 2: x + 2L(sin θ + sin α), y − 2L(cos θ + cos α)).
Eigen::Matrix<double, 1, 5> clampRow(int clamp, bool horizontal, const SkyVec& q, double l) {
  Eigen::Matrix<double, 1, 5> r = Eigen::Matrix<double, 1, 5>::Zero();
  r(horizontal ? 0 : 1) = 1.0;
  if (clamp == 1) {
    if (horizontal) {
      r(2) = 2.0 * l * std::cos(q(2));
      r(4) = 2.0 * l * std::cos(q(4));
    } else {
      r(2) = 2.0 * l * std::sin(q(2));
      r(4) = 2.0 * l * std::sin(q(4));
    }
  }
  return r;
}

}  // namespace

char clampLetter(ClampState s) {
  switch (s) {
    case ClampState::kOpen:
      return 'O';
    case ClampState::kRolling:
      return 'R';
    case ClampState::kPivoting:
      return 'P';
  }
  return '?';
}

std::string clampConfigName(ClampConfig c) {
  return std::string{clampLetter(c.clamp1), clampLetter(c.clamp2)};
}

ClampConfig parseClampConfig(std::string_view text) {
  auto one = [&](char ch) {
    switch (std::toupper(static_cast<unsigned char>(ch))) {
      case 'O':
        return ClampState::kOpen;
      case 'R':
        return ClampState::kRolling;
      case 'P':
        return ClampState::kPivoting;
      default:
        throw std::invalid_argument("clamp configuration '" + std::string(text) +
                                    "': expected two letters of O (open), R (rolling), P "
                                    "(pivoting), clamp 1 then clamp 2, e.g. PR");
    }
  };
  if (text.size() != 2) one('?');
  return {one(text[0]), one(text[1])};
}

const std::array<ClampConfig, 9>& allClampConfigs() {
  using CS = ClampState;
  static const std::array<ClampConfig, 9> all{{{CS::kOpen, CS::kOpen},
                                               {CS::kRolling, CS::kOpen},
                                               {CS::kPivoting, CS::kOpen},
                                               {CS::kOpen, CS::kRolling},
                                               {CS::kRolling, CS::kRolling},
                                               {CS::kPivoting, CS::kRolling},
                                               {CS::kOpen, CS::kPivoting},
                                               {CS::kRolling, CS::kPivoting},
                                               {CS::kPivoting, CS::kPivoting}}};
  return all;
}

bool isMirroredConfig(ClampConfig c) {
  return rank(c.clamp2) > rank(c.clamp1);
}

ConstraintLayout constraintLayout(ClampConfig c) {
  ConstraintLayout layout;
  const int first = isMirroredConfig(c) ? 1 : 0;
  for (const int clamp : {first, 1 - first}) {
    const ClampState s = c.clamp(clamp);
    if (s == ClampState::kOpen) continue;
    layout.rows[static_cast<std::size_t>(layout.count++)] = {clamp, false};
    if (s == ClampState::kPivoting) {
      layout.rows[static_cast<std::size_t>(layout.count++)] = {clamp, true};
    }
  }
  return layout;
}

void SkySweeperParameters::validate() const {
  using base::Range;
  using base::require;
  require("SkySweeperParameters.link_mass_kg", link_mass_kg, Range::positive());
  require("SkySweeperParameters.half_length_m", half_length_m, Range::positive());
  require("SkySweeperParameters.link_inertia_kgm2", link_inertia_kgm2, Range::nonNegative());
  // J_J > 0: the shaft's coordinate γ has no other inertia.
  require("SkySweeperParameters.shaft_inertia_kgm2", shaft_inertia_kgm2, Range::positive());
  require("SkySweeperParameters.spring_nm_per_rad", spring_nm_per_rad, Range::positive());
  require("SkySweeperParameters.gravity_mps2", gravity_mps2, Range::positive());
  require("SkySweeperParameters.stall_torque_nm", stall_torque_nm, Range::positive());
  // ζ > 0: the battery power (σ²/ζ)u² − σuω divides by it.
  require("SkySweeperParameters.backemf_damping_nm_s", backemf_damping_nm_s, Range::positive());
  require("SkySweeperParameters.clamp_delay_s", clamp_delay_s, Range::nonNegative());
  require("SkySweeperParameters.momentum_kept", momentum_kept, Range::leftOpen(0.0, 1.0));
  require("SkySweeperParameters.rolling_resistance", rolling_resistance, Range::nonNegative());
  require("SkySweeperParameters.rolling_speed_scale_mps", rolling_speed_scale_mps,
          Range::positive());
  require("SkySweeperParameters.grasp_window_m", grasp_window_m, Range::positive());
}

SkySweeperParameters skySweeperPrototype() {
  SkySweeperParameters p;
  p.name = "SkySweeper prototype (section 5.6.1)";
  p.link_mass_kg = 0.233;         // 5.6.1
  p.half_length_m = 0.158;        // 5.6.1 (total length 4L = 0.632 m)
  p.link_inertia_kgm2 = 0.023;    // 5.6.1 as printed (see robots/README.md)
  p.shaft_inertia_kgm2 = 0.0017;  // 5.6.1
  p.spring_nm_per_rad = 0.331;    // 5.6.1
  p.gravity_mps2 = 9.81;
  p.stall_torque_nm = 0.754;       // 5.6.1
  p.backemf_damping_nm_s = 0.036;  // 5.6.1
  p.clamp_delay_s = 0.05;          // 3.3
  p.momentum_kept = 0.85;          // 3.3
  // Assumptions (robots/params/skysweeper.json gives the reasoning for each):
  p.rolling_resistance = 0.02;
  p.rolling_speed_scale_mps = 0.005;
  p.grasp_window_m = 0.02;
  return p;
}

SkySweeperModel::SkySweeperModel(SkySweeperParameters parameters) : p_(std::move(parameters)) {
  p_.validate();
}

namespace {

/// sin and cos of θ and α, shared by M and F.
struct LinkTrig {
  double st, ct, sa, ca;
  explicit LinkTrig(const SkyVec& q)
      : st(std::sin(q(2))), ct(std::cos(q(2))), sa(std::sin(q(4))), ca(std::cos(q(4))) {}
};

SkyMat massFrom(const SkySweeperParameters& p, const SkyVec& q, const LinkTrig& t) {
  const double m = p.link_mass_kg, l = p.half_length_m, j = p.link_inertia_kgm2;
  SkyMat mm = SkyMat::Zero();  // eq. 2.62
  mm(0, 0) = mm(1, 1) = 2.0 * m;
  mm(0, 2) = mm(2, 0) = 3.0 * m * l * t.ct;
  mm(0, 4) = mm(4, 0) = m * l * t.ca;
  mm(1, 2) = mm(2, 1) = 3.0 * m * l * t.st;
  mm(1, 4) = mm(4, 1) = m * l * t.sa;
  mm(2, 2) = 5.0 * m * l * l + j;
  mm(2, 4) = mm(4, 2) = 2.0 * m * l * l * std::cos(q(4) - q(2));
  mm(3, 3) = p.shaft_inertia_kgm2;
  mm(4, 4) = m * l * l + j;
  return mm;
}

SkyVec biasFrom(const SkySweeperParameters& p, const SkyVec& q, const SkyVec& qd,
                const LinkTrig& t) {
  const double m = p.link_mass_kg, l = p.half_length_m, g = p.gravity_mps2;
  const double k = p.spring_nm_per_rad;
  const double s_at = std::sin(q(4) - q(2));
  const double td2 = qd(2) * qd(2), ad2 = qd(4) * qd(4);
  const double spring = k * (q(4) - q(3));
  SkyVec f;  // eq. 2.62
  f(0) = -m * l * (3.0 * td2 * t.st + ad2 * t.sa);
  f(1) = m * (l * (3.0 * td2 * t.ct + ad2 * t.ca) + 2.0 * g);
  f(2) = m * l * (3.0 * g * t.st - 2.0 * l * ad2 * s_at);
  f(3) = -spring;
  f(4) = m * l * (2.0 * l * td2 * s_at + g * t.sa) + spring;
  return f;
}

}  // namespace

SkyMat SkySweeperModel::massMatrix(const SkyVec& q) const {
  return massFrom(p_, q, LinkTrig(q));
}

SkyVec SkySweeperModel::biasForces(const SkyVec& q, const SkyVec& qd) const {
  return biasFrom(p_, q, qd, LinkTrig(q));
}

void SkySweeperModel::massAndBias(const SkyVec& q, const SkyVec& qd, SkyMat& m, SkyVec& f) const {
  const LinkTrig t(q);
  m = massFrom(p_, q, t);
  f = biasFrom(p_, q, qd, t);
}

SkyVec SkySweeperModel::inputMatrix() {
  SkyVec b;
  b << 0.0, 0.0, -1.0, 1.0, 0.0;
  return b;
}

double SkySweeperModel::motorTorque(const MotorCommand& command, const SkyVec& qd) const {
  if (command.coast) return 0.0;
  const double u = std::clamp(command.duty, -1.0, 1.0);
  return p_.stall_torque_nm * u - p_.backemf_damping_nm_s * (qd(3) - qd(2));  // eq. 2.66
}

double SkySweeperModel::electricalPower(const MotorCommand& command, const SkyVec& qd) const {
  if (command.coast) return 0.0;
  const double u = std::clamp(command.duty, -1.0, 1.0);
  const double sigma = p_.stall_torque_nm;
  return sigma * sigma / p_.backemf_damping_nm_s * u * u - sigma * u * (qd(3) - qd(2));
}

double SkySweeperModel::kineticEnergy(const SkyVec& q, const SkyVec& qd) const {
  return 0.5 * qd.dot(massMatrix(q) * qd);
}

double SkySweeperModel::potentialEnergy(const SkyVec& q) const {
  const double m = p_.link_mass_kg, l = p_.half_length_m, g = p_.gravity_mps2;
  const double d = q(4) - q(3);
  return 0.5 * p_.spring_nm_per_rad * d * d +
         m * g * (2.0 * q(1) - l * (3.0 * std::cos(q(2)) + std::cos(q(4))));
}

Eigen::Vector2d SkySweeperModel::clampPosition(int clamp, const SkyVec& q) const {
  if (clamp == 0) return {q(0), q(1)};
  const double l = p_.half_length_m;
  return {q(0) + 2.0 * l * (std::sin(q(2)) + std::sin(q(4))),
          q(1) - 2.0 * l * (std::cos(q(2)) + std::cos(q(4)))};
}

Eigen::Vector2d SkySweeperModel::clampVelocity(int clamp, const SkyVec& q, const SkyVec& qd) const {
  return {clampRow(clamp, true, q, p_.half_length_m).dot(qd),
          clampRow(clamp, false, q, p_.half_length_m).dot(qd)};
}

Eigen::Vector2d SkySweeperModel::elbowPosition(const SkyVec& q) const {
  const double l = p_.half_length_m;
  return {q(0) + 2.0 * l * std::sin(q(2)), q(1) - 2.0 * l * std::cos(q(2))};
}

double SkySweeperModel::separationAngle(const SkyVec& q) {
  return q(2) + kPi - q(4);
}

double SkySweeperModel::springDeflection(const SkyVec& q) {
  return q(4) - q(3);
}

SkyRows SkySweeperModel::constraintMatrix(ClampConfig c, const SkyVec& q) const {
  const ConstraintLayout layout = constraintLayout(c);
  SkyRows a(layout.count, 5);
  for (int i = 0; i < layout.count; ++i) {
    const ConstraintRow& r = layout.rows[static_cast<std::size_t>(i)];
    a.row(i) = clampRow(r.clamp, r.horizontal, q, p_.half_length_m);
  }
  return a;
}

SkyRows SkySweeperModel::transformedConstraintMatrix(ClampConfig c, const SkyVec& q) const {
  if (!isMirroredConfig(c)) return constraintMatrix(c, q);
  const double l = p_.half_length_m;
  const SkyVec qm = mirror(q, l);
  // The seed's A for the base configuration, in the transformed coordinates...
  const SkyRows a_base = constraintMatrix(baseOf(c), qm);
  // ...pulled back through the chain rule.
  return a_base * mirrorJacobian(q, l);
}

Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 4, 1> SkySweeperModel::constraintRateTimesQd(
    ClampConfig c, const SkyVec& q, const SkyVec& qd) const {
  const ConstraintLayout layout = constraintLayout(c);
  const double l = p_.half_length_m;
  Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 4, 1> r(layout.count);
  const double td2 = qd(2) * qd(2), ad2 = qd(4) * qd(4);
  for (int i = 0; i < layout.count; ++i) {
    const ConstraintRow& row = layout.rows[static_cast<std::size_t>(i)];
    if (row.clamp == 0) {
      r(i) = 0.0;
    } else if (row.horizontal) {
      r(i) = -2.0 * l * (std::sin(q(2)) * td2 + std::sin(q(4)) * ad2);
    } else {
      r(i) = 2.0 * l * (std::cos(q(2)) * td2 + std::cos(q(4)) * ad2);
    }
  }
  return r;
}

Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 4, 1> SkySweeperModel::constraintResidual(
    ClampConfig c, const SkyVec& q, const std::array<double, 2>& anchor_x_m) const {
  const ConstraintLayout layout = constraintLayout(c);
  Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 4, 1> r(layout.count);
  for (int i = 0; i < layout.count; ++i) {
    const ConstraintRow& row = layout.rows[static_cast<std::size_t>(i)];
    const Eigen::Vector2d p = clampPosition(row.clamp, q);
    r(i) = row.horizontal ? p.x() - anchor_x_m[static_cast<std::size_t>(row.clamp)] : p.y();
  }
  return r;
}

SkyBasis SkySweeperModel::nullSpaceBasis(ClampConfig c, const SkyVec& q) const {
  SkyBasis s = spanning<double>(c, q, p_.half_length_m);
  if (!orthonormalizeColumns(s)) {
    throw std::runtime_error("SkySweeper " + clampConfigName(c) +
                             ": singular configuration (links folded with both clamps on the "
                             "cable)");
  }
  return s;
}

void SkySweeperModel::nullSpaceBasisAndRate(ClampConfig c, const SkyVec& q, const SkyVec& qd,
                                            SkyBasis& s, SkyBasis& sdot) const {
  const double l = p_.half_length_m;
  auto basis = [c, l](const Vec5T<Dual1>& qq) { return spanning<Dual1>(c, qq, l); };
  try {
    basisAndRate(basis, q, qd, s, sdot);
  } catch (const std::runtime_error&) {
    throw std::runtime_error("SkySweeper " + clampConfigName(c) +
                             ": singular configuration (links folded with both clamps on the "
                             "cable)");
  }
}

SkySweeperDynamics SkySweeperModel::dynamics(ClampConfig c, const SkyVec& q, const SkyVec& qd,
                                             const MotorCommand& command,
                                             bool with_rolling_resistance,
                                             bool with_sdot_nu) const {
  return solve(c, q, qd, command, with_rolling_resistance, with_sdot_nu, true);
}

SkyVec SkySweeperModel::accelerations(ClampConfig c, const SkyVec& q, const SkyVec& qd,
                                      const MotorCommand& command) const {
  return solve(c, q, qd, command, true, true, false).qdd;
}

SkySweeperDynamics SkySweeperModel::solve(ClampConfig c, const SkyVec& q, const SkyVec& qd,
                                          const MotorCommand& command, bool with_rolling_resistance,
                                          bool with_sdot_nu, bool multipliers) const {
  SkySweeperDynamics d;
  SkyMat m;
  SkyVec bias;
  massAndBias(q, qd, m, bias);  // M and F once per call
  d.motor_torque_nm = motorTorque(command, qd);
  SkyVec rhs = inputMatrix() * d.motor_torque_nm - bias;
  SkyBasis s, sdot;
  nullSpaceBasisAndRate(c, q, qd, s, sdot);
  const SkyVec sdot_nu = sdot * (s.transpose() * qd);
  // The seed's literal (2.67): ν̇ without the SᵀMṠν term, q̈ recovered as Sν̇ + Ṡν.
  const SkyVec in_nudot = with_sdot_nu ? sdot_nu : SkyVec::Zero();
  d.qdd = projectedAccelerations(m, rhs, s, in_nudot);
  if (!with_sdot_nu) d.qdd += sdot_nu;
  const ConstraintLayout layout = constraintLayout(c);
  const bool rolling = with_rolling_resistance && p_.rolling_resistance > 0.0 &&
                       (c.clamp1 == ClampState::kRolling || c.clamp2 == ClampState::kRolling);
  if (!multipliers && !rolling) return d;
  const SkyRows a = constraintMatrix(c, q);
  d.lambda = constraintMultipliers(a, m, d.qdd, rhs);

  if (rolling) {
    // A rolling clamp resists with c_rr·|N|·sgn(v), N its normal (vertical) constraint force.
    // N is taken from the frictionless solution: the error is O(c_rr²) relative.
    SkyVec extra = SkyVec::Zero();
    for (int i = 0; i < layout.count; ++i) {
      const ConstraintRow& row = layout.rows[static_cast<std::size_t>(i)];
      if (row.horizontal || c.clamp(row.clamp) != ClampState::kRolling) continue;
      const Eigen::Matrix<double, 1, 5> jx = clampRow(row.clamp, true, q, p_.half_length_m);
      const double v = jx.dot(qd);
      const double f = -p_.rolling_resistance * std::abs(d.lambda(i)) *
                       std::tanh(v / p_.rolling_speed_scale_mps);
      d.rolling_force_n[static_cast<std::size_t>(row.clamp)] = f;
      extra += jx.transpose() * f;
    }
    if (extra.squaredNorm() > 0.0) {
      rhs += extra;
      d.qdd = projectedAccelerations(m, rhs, s, in_nudot);
      if (!with_sdot_nu) d.qdd += sdot_nu;
      if (multipliers) d.lambda = constraintMultipliers(a, m, d.qdd, rhs);
    }
  }
  return d;
}

double SkySweeperModel::printedClampReaction(ClampConfig c, const SkyVec& q,
                                             const SkyVec& qd) const {
  const bool one_holds = c.clamp2 == ClampState::kOpen && c.clamp1 != ClampState::kOpen;
  const bool two_holds = c.clamp1 == ClampState::kOpen && c.clamp2 != ClampState::kOpen;
  if (!one_holds && !two_holds) return 0.0;
  // Eq. 2.68 in the holding link's frame (the link swap for clamp 2).
  const double th = two_holds ? q(4) + kPi : q(2);
  const double al = two_holds ? q(2) + kPi : q(4);
  const double thd = two_holds ? qd(4) : qd(2);
  const double ald = two_holds ? qd(2) : qd(4);
  const double c_ta = std::cos(th - al);
  return p_.link_mass_kg * (p_.gravity_mps2 * (std::cos(th) + std::cos(al) * c_ta) +
                            p_.half_length_m * (thd * thd + ald * ald * c_ta));
}

LagrangianSystem SkySweeperModel::engineSystem() const {
  const double l = p_.half_length_m;
  auto geometry = [l](const auto& q) {
    using std::cos;
    using std::sin;
    using S = typename std::decay_t<decltype(q)>::Scalar;
    const S ex = q(0) + 2.0 * l * sin(q(2)), ey = q(1) - 2.0 * l * cos(q(2));  // the elbow
    return std::vector<PlanarPose<S>>{{q(0) + l * sin(q(2)), q(1) - l * cos(q(2)), q(2)},
                                      {ex, ey, q(3)},
                                      {ex + l * sin(q(4)), ey - l * cos(q(4)), q(4)}};
  };
  LagrangianSystem system(5,
                          {{"link 1", p_.link_mass_kg, p_.link_inertia_kgm2},
                           {"SEA shaft", 0.0, p_.shaft_inertia_kgm2},
                           {"link 2", p_.link_mass_kg, p_.link_inertia_kgm2}},
                          geometry, p_.gravity_mps2);
  MotorModel motor;
  motor.stall_torque_nm = p_.stall_torque_nm;
  motor.backemf_damping_nm_s = p_.backemf_damping_nm_s;
  Eigen::RowVectorXd relative(5);
  relative << 0.0, 0.0, -1.0, 1.0, 0.0;  // ω = γ̇ − θ̇
  system.addMotor({motor, inputMatrix(), relative});
  const double k = p_.spring_nm_per_rad;
  system.setDissipation([k](const Eigen::VectorXd& q, const Eigen::VectorXd&) {
    Eigen::VectorXd spring = Eigen::VectorXd::Zero(5);  // −∂(½k(α − γ)²)/∂q
    spring(3) = k * (q(4) - q(3));
    spring(4) = -k * (q(4) - q(3));
    return spring;
  });
  return system;
}

}  // namespace rapid::robots

#include "robots/control.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include <unsupported/Eigen/MatrixFunctions>

#include "base/check.h"

namespace rapid::robots {

namespace {

std::string dims(const Eigen::MatrixXd& m) {
  return std::to_string(m.rows()) + "x" + std::to_string(m.cols());
}

void expectSize(const Eigen::MatrixXd& m, Eigen::Index rows, Eigen::Index cols, const char* what) {
  if (m.rows() != rows || m.cols() != cols) {
    throw std::invalid_argument(std::string(what) + " is " + dims(m) + ", expected " +
                                std::to_string(rows) + "x" + std::to_string(cols));
  }
}

void expectSymmetric(const Eigen::MatrixXd& m, const char* what) {
  if (!m.allFinite()) throw std::invalid_argument(std::string(what) + " has non-finite entries");
  const double scale = std::max(1.0, m.norm());
  if ((m - m.transpose()).norm() > 1e-10 * scale) {
    throw std::invalid_argument(std::string(what) + " is not symmetric");
  }
}

/// Shared checks of (A, B, Q, R, N); returns R's Cholesky factor.
Eigen::LLT<Eigen::MatrixXd> checkLqrInputs(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                                           const Eigen::MatrixXd& q, const Eigen::MatrixXd& r,
                                           const Eigen::MatrixXd& n) {
  const Eigen::Index nx = a.rows();
  if (nx == 0) throw std::invalid_argument("A is empty");
  expectSize(a, nx, nx, "A");
  if (b.rows() != nx || b.cols() == 0) {
    throw std::invalid_argument("B is " + dims(b) + ", expected " + std::to_string(nx) + "xm");
  }
  const Eigen::Index nu = b.cols();
  expectSize(q, nx, nx, "Q");
  expectSize(r, nu, nu, "R");
  expectSize(n, nx, nu, "N");
  expectSymmetric(q, "Q");
  expectSymmetric(r, "R");
  if (!a.allFinite() || !b.allFinite() || !n.allFinite()) {
    throw std::invalid_argument("A, B or N has non-finite entries");
  }
  Eigen::LLT<Eigen::MatrixXd> llt(r);
  if (llt.info() != Eigen::Success) throw std::invalid_argument("R is not positive definite");
  return llt;
}

Eigen::MatrixXd symmetrize(const Eigen::MatrixXd& m) {
  return 0.5 * (m + m.transpose());
}

double relative(double residual, const Eigen::MatrixXd& x) {
  return residual / std::max(x.norm(), std::numeric_limits<double>::min());
}

/// Solves FᵀX + XF = −C by the Kronecker form (small n only).
Eigen::MatrixXd solveLyapunov(const Eigen::MatrixXd& f, const Eigen::MatrixXd& c) {
  const Eigen::Index n = f.rows();
  Eigen::MatrixXd k = Eigen::MatrixXd::Zero(n * n, n * n);
  const Eigen::MatrixXd ft = f.transpose();
  for (Eigen::Index j = 0; j < n; ++j) {
    // column block j of vec(FᵀX): Fᵀ X(:, j); of vec(XF): Σ_i X(:, i) F(i, j)
    k.block(j * n, j * n, n, n) += ft;
    for (Eigen::Index i = 0; i < n; ++i) {
      k.block(j * n, i * n, n, n).diagonal().array() += f(i, j);
    }
  }
  const Eigen::VectorXd rhs = -Eigen::Map<const Eigen::VectorXd>(c.data(), n * n);
  const Eigen::PartialPivLU<Eigen::MatrixXd> lu(k);
  const Eigen::VectorXd x = lu.solve(rhs);
  return Eigen::Map<const Eigen::MatrixXd>(x.data(), n, n);
}

/// Solves X − FᵀXF = C by the Kronecker form (small n only).
Eigen::MatrixXd solveDiscreteLyapunov(const Eigen::MatrixXd& f, const Eigen::MatrixXd& c) {
  const Eigen::Index n = f.rows();
  Eigen::MatrixXd k = Eigen::MatrixXd::Identity(n * n, n * n);
  const Eigen::MatrixXd ft = f.transpose();
  // vec(FᵀXF) = (Fᵀ ⊗ Fᵀ) vec(X), column-major.
  for (Eigen::Index j = 0; j < n; ++j) {
    for (Eigen::Index i = 0; i < n; ++i) k.block(j * n, i * n, n, n) -= f(i, j) * ft;
  }
  const Eigen::VectorXd rhs = Eigen::Map<const Eigen::VectorXd>(c.data(), n * n);
  const Eigen::VectorXd x = k.partialPivLu().solve(rhs);
  return Eigen::Map<const Eigen::MatrixXd>(x.data(), n, n);
}

}  // namespace

DiscreteSystem c2d(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, double h) {
  base::require("c2d h", h, base::Range::positive());
  const Eigen::Index nx = a.rows();
  expectSize(a, nx, nx, "A");
  if (b.rows() != nx)
    throw std::invalid_argument("B is " + dims(b) + ", expected " + std::to_string(nx) + " rows");
  const Eigen::Index nu = b.cols();
  Eigen::MatrixXd m = Eigen::MatrixXd::Zero(nx + nu, nx + nu);
  m.topLeftCorner(nx, nx) = a * h;
  m.topRightCorner(nx, nu) = b * h;
  const Eigen::MatrixXd e = m.exp();  // [[Φ, Γ], [0, I]]
  return {e.topLeftCorner(nx, nx), e.topRightCorner(nx, nu)};
}

DiscreteCost discretizeCost(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                            const Eigen::MatrixXd& q, const Eigen::MatrixXd& r,
                            const Eigen::MatrixXd& n, double h) {
  (void)checkLqrInputs(a, b, q, r, n);
  base::require("discretizeCost h", h, base::Range::positive());
  const Eigen::Index nx = a.rows();
  const Eigen::Index nu = b.cols();
  const Eigen::Index nz = nx + nu;
  Eigen::MatrixXd ac = Eigen::MatrixXd::Zero(nz, nz);
  ac.topLeftCorner(nx, nx) = a;
  ac.topRightCorner(nx, nu) = b;
  Eigen::MatrixXd qc(nz, nz);
  qc << q, n, n.transpose(), r;
  // Van Loan (1978): exp([[−Acᵀ, Qc], [0, Ac]]h) = [[·, E12], [0, E22]], E22ᵀE12 = ∫₀ʰ e^{Acᵀτ}Qc
  // e^{Acτ}dτ.
  Eigen::MatrixXd c = Eigen::MatrixXd::Zero(2 * nz, 2 * nz);
  c.topLeftCorner(nz, nz) = -ac.transpose() * h;
  c.topRightCorner(nz, nz) = qc * h;
  c.bottomRightCorner(nz, nz) = ac * h;
  const Eigen::MatrixXd e = c.exp();
  const Eigen::MatrixXd w =
      symmetrize(e.bottomRightCorner(nz, nz).transpose() * e.topRightCorner(nz, nz));
  return {w.topLeftCorner(nx, nx), w.bottomRightCorner(nu, nu), w.topRightCorner(nx, nu)};
}

double dareResidual(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, const Eigen::MatrixXd& q,
                    const Eigen::MatrixXd& r, const Eigen::MatrixXd& n, const Eigen::MatrixXd& x) {
  const Eigen::MatrixXd axb_n = a.transpose() * x * b + n;
  const Eigen::MatrixXd s = r + b.transpose() * x * b;
  return (a.transpose() * x * a - axb_n * s.ldlt().solve(axb_n.transpose()) + q - x).norm();
}

double careResidual(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, const Eigen::MatrixXd& q,
                    const Eigen::MatrixXd& r, const Eigen::MatrixXd& n, const Eigen::MatrixXd& x) {
  const Eigen::MatrixXd xb_n = x * b + n;
  return (a.transpose() * x + x * a - xb_n * r.ldlt().solve(xb_n.transpose()) + q).norm();
}

RiccatiResult solveDare(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                        const Eigen::MatrixXd& q, const Eigen::MatrixXd& r,
                        const Eigen::MatrixXd& n, const RiccatiOptions& options) {
  const auto rllt = checkLqrInputs(a, b, q, r, n);
  const Eigen::Index nx = a.rows();
  // Remove the cross term: Ā = A − BR⁻¹Nᵀ, Q̄ = Q − NR⁻¹Nᵀ, G = BR⁻¹Bᵀ.
  Eigen::MatrixXd ak = a - b * rllt.solve(n.transpose());
  Eigen::MatrixXd gk = symmetrize(b * rllt.solve(b.transpose()));
  Eigen::MatrixXd hk = symmetrize(q - n * rllt.solve(n.transpose()));
  const Eigen::MatrixXd eye = Eigen::MatrixXd::Identity(nx, nx);
  RiccatiResult out;
  bool converged = false;
  for (int it = 1; it <= options.max_iterations; ++it) {
    const Eigen::PartialPivLU<Eigen::MatrixXd> w(eye + gk * hk);
    const Eigen::MatrixXd w_a = w.solve(ak);  // (I + GH)⁻¹A
    const Eigen::MatrixXd w_g = w.solve(gk);  // (I + GH)⁻¹G
    const Eigen::MatrixXd h_next = symmetrize(hk + ak.transpose() * hk * w_a);
    gk = symmetrize(gk + ak * w_g * ak.transpose());
    ak = ak * w_a;
    const double change = (h_next - hk).norm();
    hk = h_next;
    out.iterations = it;
    if (!hk.allFinite()) break;
    if (change <= options.tolerance * std::max(1.0, hk.norm())) {
      converged = true;
      break;
    }
  }
  if (!converged) {
    throw std::runtime_error("solveDare: no stabilising solution after " +
                             std::to_string(out.iterations) +
                             " doubling steps ((A, B) not stabilisable or (A, Q) has unobservable "
                             "modes on the unit circle?)");
  }
  // Newton-Hewer refinement: K from X, then X⁺ − (A − BK)ᵀX⁺(A − BK) = Q + KᵀRK − NK − KᵀNᵀ.
  // Doubling leaves ~1e-8 relative residuals on cheap-control problems; one or two Newton steps
  // bring them to rounding level.
  if (nx <= 30) {
    double res = dareResidual(a, b, q, r, n, hk);
    for (int step = 0; step < 3 && res > 1e-14 * std::max(1.0, hk.norm()); ++step) {
      const Eigen::MatrixXd kk =
          (r + b.transpose() * hk * b).ldlt().solve(b.transpose() * hk * a + n.transpose());
      const Eigen::MatrixXd c =
          q + kk.transpose() * r * kk - n * kk - kk.transpose() * n.transpose();
      const Eigen::MatrixXd cand = symmetrize(solveDiscreteLyapunov(a - b * kk, c));
      const double res_c = dareResidual(a, b, q, r, n, cand);
      if (!(res_c < res)) break;
      hk = cand;
      res = res_c;
    }
  }
  out.x = hk;
  // The stabilising solution makes A − BK Schur stable; check rather than assume.
  const Eigen::MatrixXd k =
      (r + b.transpose() * hk * b).ldlt().solve(b.transpose() * hk * a + n.transpose());
  const double rho = eigenvalues(a - b * k).cwiseAbs().maxCoeff();
  if (!(rho < 1.0)) {
    throw std::runtime_error("solveDare: solution is not stabilising (spectral radius " +
                             std::to_string(rho) + ")");
  }
  out.relative_residual = relative(dareResidual(a, b, q, r, n, hk), hk);
  return out;
}

RiccatiResult solveCare(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                        const Eigen::MatrixXd& q, const Eigen::MatrixXd& r,
                        const Eigen::MatrixXd& n, const RiccatiOptions& options) {
  const auto rllt = checkLqrInputs(a, b, q, r, n);
  const Eigen::Index nx = a.rows();
  const Eigen::MatrixXd abar = a - b * rllt.solve(n.transpose());
  const Eigen::MatrixXd g = symmetrize(b * rllt.solve(b.transpose()));
  const Eigen::MatrixXd qbar = symmetrize(q - n * rllt.solve(n.transpose()));
  Eigen::MatrixXd z(2 * nx, 2 * nx);
  z << abar, -g, -qbar, -abar.transpose();
  RiccatiResult out;
  bool converged = false;
  for (int it = 1; it <= options.max_iterations; ++it) {
    const Eigen::PartialPivLU<Eigen::MatrixXd> lu(z);
    const double det = std::abs(lu.determinant());
    // Determinant scaling speeds the first steps; dropped near convergence so it cannot stall.
    double c = 1.0;
    if (det > 0.0 && std::isfinite(det) && it < 10)
      c = std::pow(det, -1.0 / static_cast<double>(2 * nx));
    const Eigen::MatrixXd z_next = 0.5 * (c * z + lu.inverse() / c);
    const double change = (z_next - z).norm();
    z = z_next;
    out.iterations = it;
    if (!z.allFinite()) break;
    if (change <= 1e-12 * z.norm()) {
      converged = true;
      break;
    }
  }
  if (!converged) {
    throw std::runtime_error(
        "solveCare: sign iteration did not converge (Hamiltonian eigenvalues "
        "on the imaginary axis: (A, B) not stabilisable?)");
  }
  const Eigen::MatrixXd eye = Eigen::MatrixXd::Identity(nx, nx);
  Eigen::MatrixXd lhs(2 * nx, nx);
  Eigen::MatrixXd rhs(2 * nx, nx);
  lhs << z.topRightCorner(nx, nx), z.bottomRightCorner(nx, nx) + eye;
  rhs << -(z.topLeftCorner(nx, nx) + eye), -z.bottomLeftCorner(nx, nx);
  Eigen::MatrixXd x = symmetrize(lhs.colPivHouseholderQr().solve(rhs));
  // Newton-Kleinman refinement: (Ā − GX)ᵀX⁺ + X⁺(Ā − GX) = −(Q̄ + XGX).
  if (nx <= 30) {
    double res = careResidual(a, b, q, r, n, x);
    for (int step = 0; step < 3 && res > options.tolerance * std::max(1.0, x.norm()); ++step) {
      const Eigen::MatrixXd f = abar - g * x;
      const Eigen::MatrixXd cand = symmetrize(solveLyapunov(f, qbar + x * g * x));
      const double res_c = careResidual(a, b, q, r, n, cand);
      if (!(res_c < res)) break;
      x = cand;
      res = res_c;
    }
  }
  const Eigen::MatrixXd k = rllt.solve(b.transpose() * x + n.transpose());
  const double re = eigenvalues(a - b * k).real().maxCoeff();
  if (!(re < 0.0)) {
    throw std::runtime_error("solveCare: solution is not stabilising (max real part " +
                             std::to_string(re) + ")");
  }
  out.x = x;
  out.relative_residual = relative(careResidual(a, b, q, r, n, x), x);
  return out;
}

LqrResult dlqr(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, const Eigen::MatrixXd& q,
               const Eigen::MatrixXd& r, const Eigen::MatrixXd& n) {
  const RiccatiResult ric = solveDare(a, b, q, r, n);
  LqrResult out;
  out.s = ric.x;
  out.k = (r + b.transpose() * ric.x * b).ldlt().solve(b.transpose() * ric.x * a + n.transpose());
  out.relative_residual = ric.relative_residual;
  return out;
}

LqrResult lqr(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, const Eigen::MatrixXd& q,
              const Eigen::MatrixXd& r, const Eigen::MatrixXd& n) {
  const RiccatiResult ric = solveCare(a, b, q, r, n);
  LqrResult out;
  out.s = ric.x;
  out.k = r.ldlt().solve(b.transpose() * ric.x + n.transpose());
  out.relative_residual = ric.relative_residual;
  return out;
}

LqrResult lqrd(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, const Eigen::MatrixXd& q,
               const Eigen::MatrixXd& r, const Eigen::MatrixXd& n, double h) {
  const DiscreteSystem d = c2d(a, b, h);
  const DiscreteCost c = discretizeCost(a, b, q, r, n, h);
  return dlqr(d.phi, d.gamma, c.q, c.r, c.n);
}

KalmanResult dlqe(const Eigen::MatrixXd& phi, const Eigen::MatrixXd& c, const Eigen::MatrixXd& w,
                  const Eigen::MatrixXd& v) {
  // Duality: the filter Riccati equation is the control one for (Φᵀ, Cᵀ, W, V).
  const RiccatiResult ric =
      solveDare(phi.transpose(), c.transpose(), w, v, Eigen::MatrixXd::Zero(phi.rows(), c.rows()));
  KalmanResult out;
  out.p = ric.x;
  const Eigen::MatrixXd innovation = c * ric.x * c.transpose() + v;
  out.m = innovation.ldlt().solve(c * ric.x).transpose();  // PCᵀ(CPCᵀ + V)⁻¹, innovation symmetric
  out.p_updated = (Eigen::MatrixXd::Identity(phi.rows(), phi.rows()) - out.m * c) * ric.x;
  out.relative_residual = ric.relative_residual;
  return out;
}

AugmentedSystem augmentIntegral(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                                const Eigen::MatrixXd& c) {
  const Eigen::Index nx = a.rows();
  expectSize(a, nx, nx, "A");
  if (b.rows() != nx)
    throw std::invalid_argument("B is " + dims(b) + ", expected " + std::to_string(nx) + " rows");
  if (c.cols() != nx)
    throw std::invalid_argument("C is " + dims(c) + ", expected " + std::to_string(nx) +
                                " columns");
  const Eigen::Index ni = c.rows();
  AugmentedSystem s;
  s.a = Eigen::MatrixXd::Zero(nx + ni, nx + ni);
  s.a.topLeftCorner(nx, nx) = a;
  s.a.bottomLeftCorner(ni, nx) = c;
  s.b = Eigen::MatrixXd::Zero(nx + ni, b.cols());
  s.b.topRows(nx) = b;
  return s;
}

Eigen::MatrixXd brysonWeights(const Eigen::VectorXd& max_values) {
  for (Eigen::Index i = 0; i < max_values.size(); ++i) {
    if (!(max_values(i) > 0.0)) {
      throw std::invalid_argument("brysonWeights: entry " + std::to_string(i) +
                                  " expected > 0, got " + std::to_string(max_values(i)));
    }
  }
  return max_values.array().square().inverse().matrix().asDiagonal();
}

GainSchedule::GainSchedule(std::vector<double> parameters, std::vector<Eigen::MatrixXd> gains)
    : parameters_(std::move(parameters)), gains_(std::move(gains)) {
  if (parameters_.empty() || parameters_.size() != gains_.size()) {
    throw std::invalid_argument("GainSchedule: " + std::to_string(parameters_.size()) +
                                " parameters and " + std::to_string(gains_.size()) +
                                " gains; expected the same non-zero count");
  }
  for (std::size_t i = 1; i < parameters_.size(); ++i) {
    if (!(parameters_[i] > parameters_[i - 1])) {
      throw std::invalid_argument("GainSchedule: parameters must increase strictly; entry " +
                                  std::to_string(i) + " is " + std::to_string(parameters_[i]));
    }
    if (gains_[i].rows() != gains_[0].rows() || gains_[i].cols() != gains_[0].cols()) {
      throw std::invalid_argument("GainSchedule: gain " + std::to_string(i) + " is " +
                                  dims(gains_[i]) + ", expected " + dims(gains_[0]));
    }
  }
}

Eigen::MatrixXd GainSchedule::gainAt(double parameter) const {
  if (parameter <= parameters_.front()) return gains_.front();
  if (parameter >= parameters_.back()) return gains_.back();
  const auto it = std::upper_bound(parameters_.begin(), parameters_.end(), parameter);
  const auto hi = static_cast<std::size_t>(it - parameters_.begin());
  const std::size_t lo = hi - 1;
  const double w = (parameter - parameters_[lo]) / (parameters_[hi] - parameters_[lo]);
  return (1.0 - w) * gains_[lo] + w * gains_[hi];
}

double frictionCompensation(double u_tilde, double amplitude, double band) {
  base::require("frictionCompensation amplitude", amplitude, base::Range::nonNegative());
  base::require("frictionCompensation band", band, base::Range::positive());
  return std::clamp(u_tilde * amplitude / band, -amplitude, amplitude);  // eq. 3.10
}

Eigen::VectorXcd eigenvalues(const Eigen::MatrixXd& m) {
  const Eigen::EigenSolver<Eigen::MatrixXd> es(m, false);
  if (es.info() != Eigen::Success) throw std::runtime_error("eigenvalue computation failed");
  return es.eigenvalues();
}

}  // namespace rapid::robots

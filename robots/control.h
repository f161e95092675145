#pragma once
// Control design of chapter 3: zero-order-hold discretisation, discretised LQR costs (MATLAB
// `lqrd` semantics), Riccati solvers with a cross term, LQR gains, integral augmentation
// (eq. 3.11), Bryson weights, gain-schedule tables (section 3.2.2) and the saturated friction
// compensator (eq. 3.10). Gains follow the Drake/MATLAB sign: u = −K x. (The seed's robots print
// u = K x, i.e. the negative; the MIP layer converts.)
//
// Why the Riccati solvers are hand-written: Eigen has none. The discrete one uses the
// structure-preserving doubling algorithm (SDA; Chu, Fan, Lin, Wang 2004), which needs only
// linear solves, converges quadratically and keeps the iterates symmetric; the continuous one
// uses the matrix sign function of the Hamiltonian (Newton iteration with determinant scaling,
// Byers 1987) followed by Newton-Kleinman refinement steps (Lyapunov solves via Kronecker form,
// fine for the small state dimensions of these robots).

#include <vector>

#include <Eigen/Dense>

namespace rapid::robots {

/// Φ = e^{Ah}, Γ = ∫₀ʰ e^{Aη}B dη (section 3.1), from one exponential of [[A, B], [0, 0]]·h.
struct DiscreteSystem {
  Eigen::MatrixXd phi;
  Eigen::MatrixXd gamma;
};
/// @throws std::invalid_argument on size mismatch or h <= 0.
DiscreteSystem c2d(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, double h);

/// The discrete-time weights of a continuous cost ∫ xᵀQx + uᵀRu + 2xᵀNu dt under ZOH:
/// Q_D = ∫₀ʰ ΦᵀQΦ, N_D = ∫₀ʰ Φᵀ(QΘ + N), R_D = ∫₀ʰ (ΘᵀQΘ + ΘᵀN + NᵀΘ + R) dτ (section 3.1 with
/// N_C, as MATLAB lqrd), computed with Van Loan's block exponential.
struct DiscreteCost {
  Eigen::MatrixXd q;
  Eigen::MatrixXd r;
  Eigen::MatrixXd n;
};
DiscreteCost discretizeCost(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                            const Eigen::MatrixXd& q, const Eigen::MatrixXd& r,
                            const Eigen::MatrixXd& n, double h);

struct RiccatiOptions {
  int max_iterations = 100;
  double tolerance = 1e-13;  ///< relative change of the iterate that ends the iteration
};

/// Solution of a Riccati equation with its residual, relative to ‖Q‖ + ‖AᵀXA‖ style scale.
struct RiccatiResult {
  Eigen::MatrixXd x;
  int iterations = 0;
  double relative_residual = 0.0;
};

/// X = AᵀXA − (AᵀXB + N)(R + BᵀXB)⁻¹(BᵀXA + Nᵀ) + Q, stabilising solution.
/// @throws std::invalid_argument on sizes, non-symmetric Q/R, R not positive definite;
/// std::runtime_error if no stabilising solution is found (e.g. (A, B) not stabilisable).
RiccatiResult solveDare(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                        const Eigen::MatrixXd& q, const Eigen::MatrixXd& r,
                        const Eigen::MatrixXd& n, const RiccatiOptions& options = {});
/// AᵀX + XA − (XB + N)R⁻¹(BᵀX + Nᵀ) + Q = 0, stabilising solution. Throws as solveDare.
RiccatiResult solveCare(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                        const Eigen::MatrixXd& q, const Eigen::MatrixXd& r,
                        const Eigen::MatrixXd& n, const RiccatiOptions& options = {});

/// Residuals of the two equations (absolute Frobenius norms), for tests and reports.
double dareResidual(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, const Eigen::MatrixXd& q,
                    const Eigen::MatrixXd& r, const Eigen::MatrixXd& n, const Eigen::MatrixXd& x);
double careResidual(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, const Eigen::MatrixXd& q,
                    const Eigen::MatrixXd& r, const Eigen::MatrixXd& n, const Eigen::MatrixXd& x);

/// u = −K x; S the Riccati solution.
struct LqrResult {
  Eigen::MatrixXd k;
  Eigen::MatrixXd s;
  double relative_residual = 0.0;
};
/// Discrete LQR: K = (R + BᵀSB)⁻¹(BᵀSA + Nᵀ).
LqrResult dlqr(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, const Eigen::MatrixXd& q,
               const Eigen::MatrixXd& r, const Eigen::MatrixXd& n);
/// Continuous LQR: K = R⁻¹(BᵀS + Nᵀ).
LqrResult lqr(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, const Eigen::MatrixXd& q,
              const Eigen::MatrixXd& r, const Eigen::MatrixXd& n);
/// MATLAB lqrd: discrete gain for the continuous cost, sampled with ZOH at h.
LqrResult lqrd(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, const Eigen::MatrixXd& q,
               const Eigen::MatrixXd& r, const Eigen::MatrixXd& n, double h);

/// Steady-state discrete Kalman filter (MATLAB dlqe semantics) for x_{k+1} = Φ x_k + Γ u_k + w_k,
/// y_k = C x_k + v_k with E[w wᵀ] = W, E[v vᵀ] = V: P, the a-priori error covariance, solves the
/// filter Riccati equation P = ΦPΦᵀ − ΦPCᵀ(CPCᵀ + V)⁻¹CPΦᵀ + W, the dual of the LQR's (solveDare
/// on (Φᵀ, Cᵀ)); the measurement update x̂ = x̄ + M(y − C x̄) uses M = PCᵀ(CPCᵀ + V)⁻¹, and its
/// a-posteriori error evolves as e_{k+1} = (I − MC)Φ e_k + … (stable for a stabilising P).
struct KalmanResult {
  Eigen::MatrixXd m;          ///< n_x × n_y measurement-update gain
  Eigen::MatrixXd p;          ///< a-priori error covariance
  Eigen::MatrixXd p_updated;  ///< a-posteriori covariance (I − MC)P
  double relative_residual = 0.0;
};
/// @throws as solveDare: sizes, V not positive definite, (C, Φ) not detectable.
KalmanResult dlqe(const Eigen::MatrixXd& phi, const Eigen::MatrixXd& c, const Eigen::MatrixXd& w,
                  const Eigen::MatrixXd& v);

/// Integral augmentation (eq. 3.11): ξ̇ = C x; returns [[A, 0], [C, 0]] and [[B], [0]].
struct AugmentedSystem {
  Eigen::MatrixXd a;
  Eigen::MatrixXd b;
};
AugmentedSystem augmentIntegral(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                                const Eigen::MatrixXd& c);

/// Bryson's rule: diag(1/max_i²). @throws std::invalid_argument for a non-positive entry.
Eigen::MatrixXd brysonWeights(const Eigen::VectorXd& max_values);

/// Gains K(p) tabulated over a scheduling parameter p, linearly interpolated between adjacent
/// entries and clamped at the ends (section 3.2.2).
class GainSchedule {
 public:
  /// @throws std::invalid_argument unless parameters are strictly increasing and the gains
  /// share one size.
  GainSchedule(std::vector<double> parameters, std::vector<Eigen::MatrixXd> gains);
  [[nodiscard]] Eigen::MatrixXd gainAt(double parameter) const;
  [[nodiscard]] std::size_t size() const { return parameters_.size(); }

 private:
  std::vector<double> parameters_;
  std::vector<Eigen::MatrixXd> gains_;
};

/// Eq. 3.10: u_F = min(max(ũ·a/b, −a), a): a steep line through the origin saturated at the
/// friction level a (a ≤ c/σ); b sets the width of the linear band. @throws for a < 0 or b <= 0.
double frictionCompensation(double u_tilde, double amplitude, double band);

/// Eigenvalues of a square matrix.
Eigen::VectorXcd eigenvalues(const Eigen::MatrixXd& m);

}  // namespace rapid::robots

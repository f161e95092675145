#include "ident/motor_fit_stages.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

#include "ident/signal.h"
#include "ident/simd_clones.h"

namespace rapid::ident::stages {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

using Vec = std::vector<double>;

double signOf(double x) {
  return (x > 0.0) - (x < 0.0);
}

/// `v` through the five-point companion filter `times` times, in place (`scratch` is reused).
void companionFilter(Vec& v, int times, Vec& scratch) {
  for (int t = 0; t < times; ++t) {
    scratch.resize(v.size());
    fivePointCompanion(v, scratch);
    v.swap(scratch);
  }
}

/// The interleaved components (interleave() below) smoothed by `kernel` at `rows`, into `out`
/// (column-major, m × used). Interleaved so each tap updates all C accumulators with one vector
/// operation (a per-output dot product is a serial dependency chain
/// and runs several times slower). The lanes are GCC vector types of four doubles, so each clone
/// below uses its own instruction set for them (two SSE2 registers or one AVX2 register).
template <int C>
inline void smoothInterleavedRows(const double* x, const double* kernel, std::size_t taps,
                                  const std::size_t* rows, std::size_t m, std::size_t used,
                                  double* out) {
  using Quad = double __attribute__((vector_size(4 * sizeof(double))));
  constexpr int kQuads = C / 4;
  const std::size_t half = taps / 2;
  for (std::size_t r = 0; r < m; ++r) {
    Quad acc[kQuads] = {};
    const double* base = x + (rows[r] - half) * C;
    for (std::size_t j = 0; j < taps; ++j) {
      const double w = kernel[j];
      for (int q = 0; q < kQuads; ++q) {
        Quad lane;
        std::memcpy(&lane, base + j * C + 4 * static_cast<std::size_t>(q), sizeof lane);
        acc[q] += w * lane;
      }
    }
    for (std::size_t c = 0; c < used; ++c) out[c * m + r] = acc[c / 4][c % 4];
  }
}

// The hottest loop of identification: compiled for baseline x86-64 and for AVX2 (ident/
// simd_clones.h).
RAPID_SIMD_CLONES void smoothInterleaved4(const double* x, const double* kernel, std::size_t taps,
                                          const std::size_t* rows, std::size_t m, std::size_t used,
                                          double* out) {
  smoothInterleavedRows<4>(x, kernel, taps, rows, m, used, out);
}
RAPID_SIMD_CLONES void smoothInterleaved8(const double* x, const double* kernel, std::size_t taps,
                                          const std::size_t* rows, std::size_t m, std::size_t used,
                                          double* out) {
  smoothInterleavedRows<8>(x, kernel, taps, rows, m, used, out);
}

/// Interleaves the components into C lanes per sample (padding lanes zero) and flags, per
/// sample, whether any component is NaN, in one pass.
template <int C>
void interleave(const std::vector<const Vec*>& raw, Vec& interleaved,
                std::vector<unsigned char>& has_nan) {
  const std::size_t n = raw.front()->size();
  interleaved.resize(n * C);
  has_nan.resize(n);
  std::array<const double*, C> src{};
  for (std::size_t c = 0; c < raw.size(); ++c) src[c] = raw[c]->data();
  double* x = interleaved.data();
  unsigned char* flag = has_nan.data();
  for (std::size_t k = 0; k < n; ++k) {
    double probe = 0.0;
    for (std::size_t c = 0; c < static_cast<std::size_t>(C); ++c) {
      const double v = c < raw.size() ? src[c][k] : 0.0;
      x[k * C + c] = v;
      probe += v;  // NaN if any lane is NaN
    }
    flag[k] = std::isnan(probe) ? 1 : 0;
  }
}

/// The raw components of one balance smoothed by `kernel`, evaluated only at the rows the
/// regression uses: every `stride`-th sample whose kernel window holds no NaN in any component
/// and whose guard window (±guard_radius) moves in one direction. Fills `rows` and
/// `ws.components` (column-major, rows.size() × (raw.size() + ones_column), the last column all
/// ones when `ones_column`); returns the number of rows eligible before the stride.
std::size_t smoothAtUsableRows(const std::vector<const Vec*>& raw, std::span<const double> kernel,
                               const std::vector<signed char>& motion, std::size_t guard_radius,
                               std::size_t stride, bool ones_column, FitWorkspace::Buffers& ws,
                               std::vector<std::size_t>& rows) {
  const std::size_t n = motion.size();
  const std::size_t half = kernel.size() / 2;
  const std::size_t reach = std::max(half, guard_radius);
  if (raw.size() <= 4) {
    interleave<4>(raw, ws.interleaved, ws.has_nan);
  } else if (raw.size() <= 8) {
    interleave<8>(raw, ws.interleaved, ws.has_nan);
  } else {
    throw std::logic_error("smoothAtUsableRows: more than 8 components");
  }
  ws.nan_prefix.resize(n + 1);
  ws.bad_prefix.resize(n + 1);
  ws.nan_prefix[0] = 0;
  ws.bad_prefix[0] = 0;
  for (std::size_t k = 0; k < n; ++k) {
    ws.nan_prefix[k + 1] = ws.nan_prefix[k] + ws.has_nan[k];
    // "bad": still, or moving opposite to the previous sample.
    const bool bad = motion[k] == 0 || (k > 0 && motion[k] != motion[k - 1]);
    ws.bad_prefix[k + 1] = ws.bad_prefix[k] + (bad ? 1 : 0);
  }
  std::size_t eligible = 0;
  rows.clear();
  for (std::size_t k = reach; k + reach < n; k += 1) {
    if (motion[k] == 0) continue;
    if (ws.nan_prefix[k + half + 1] - ws.nan_prefix[k - half] != 0) continue;
    if (guard_radius > 0) {
      const std::size_t lo = k - guard_radius;
      if (motion[lo] != motion[k] ||
          ws.bad_prefix[k + guard_radius + 1] - ws.bad_prefix[lo + 1] != 0) {
        continue;
      }
    }
    ++eligible;
    if (k % stride == 0) rows.push_back(k);
  }
  const std::size_t m = rows.size();
  ws.components.resize(m * (raw.size() + (ones_column ? 1 : 0)));
  (raw.size() <= 4 ? smoothInterleaved4 : smoothInterleaved8)(ws.interleaved.data(), kernel.data(),
                                                              kernel.size(), rows.data(), m,
                                                              raw.size(), ws.components.data());
  if (ones_column)
    std::fill(ws.components.end() - static_cast<std::ptrdiff_t>(m), ws.components.end(), 1.0);
  return eligible;
}

/// The triangular factor of the components smoothAtUsableRows left in `ws` (destroys them).
Eigen::MatrixXd reduceComponents(FitWorkspace::Buffers& ws, std::size_t rows) {
  const auto m = static_cast<Eigen::Index>(rows);
  const auto c = static_cast<Eigen::Index>(ws.components.size() / std::max<std::size_t>(rows, 1));
  Eigen::Map<Eigen::MatrixXd> components(ws.components.data(), m, c);
  return orthogonalReduction(components);
}

}  // namespace

Layout Layout::make(bool k_given, bool offset) {
  Layout l;
  l.k_given = k_given;
  l.offset = offset;
  int next = 0;
  l.r = next++;
  if (!k_given) l.k = next++;
  l.js = next++;
  l.b = next++;
  l.cs = next++;
  if (offset) l.off = next++;
  l.count = next;
  return l;
}

// --- 1. Signals ---------------------------------------------------------------------------------

Signals computeSignals(const FitInput& in, const FitOptions& options, const Corrections& fix,
                       FitWorkspace::Buffers& ws) {
  const std::size_t n = in.time_s.size();
  Signals sig;
  sig.h_s = 1.0 / in.sample_rate_hz;
  sig.tau_s =
      fix.current_filter_lag ? 1.0 / (2.0 * std::numbers::pi * options.current_filter_hz) : 0.0;
  sig.rad_per_count = 2.0 * std::numbers::pi / (4.0 * in.encoder_cpr);
  ws.theta.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    ws.theta[k] = static_cast<double>(in.encoder_counts[k]) * sig.rad_per_count;
  }
  ws.omega5.resize(n);
  fivePointDerivative(ws.theta, sig.h_s, ws.omega5);  // eq. 4.2
  sig.kernel = gaussianKernel(options.smoothing_window_samples, options.smoothing_sigma_samples);
  ws.smoothed_omega5.resize(n);
  smoothCentered(ws.omega5, sig.kernel, ws.smoothed_omega5);
  ws.alpha.resize(n);
  fivePointDerivative(ws.smoothed_omega5, sig.h_s, ws.alpha);  // dω/dt, section 4.2.2
  if (fix.point_speed) {
    ws.omega_point.resize(n);
    fourthOrderDerivative(ws.theta, sig.h_s, ws.omega_point);
  } else {
    ws.omega_point = ws.omega5;
  }
  const double min_speed = options.min_speed_counts_per_sample * sig.rad_per_count / sig.h_s;
  ws.motion.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    const double w = ws.omega5[k];
    ws.motion[k] = std::isfinite(w) && std::abs(w) >= min_speed
                       ? static_cast<signed char>(signOf(w))
                       : static_cast<signed char>(0);
  }

  // A time step far from the nominal period (a missed or late tick the reader reported as a gap)
  // breaks every stencil across it: treat the samples on both sides as unusable.
  for (signed char m : ws.motion) sig.still += m == 0 ? 1 : 0;
  for (std::size_t k = 1; k < n; ++k) {
    const double dt = in.time_s[k] - in.time_s[k - 1];
    if (std::abs(dt - sig.h_s) > 0.5 * sig.h_s) {
      ws.motion[k - 1] = 0;
      ws.motion[k] = 0;
    }
  }
  return sig;
}

// --- 2. Regressor corrections -------------------------------------------------------------------

bool correctsKinks(const Corrections& fix) {
  return fix.point_speed && fix.duty_step_kinks;
}

void computeRegressorCorrections(const FitInput& in, const Signals& sig, const Corrections& fix,
                                 FitWorkspace::Buffers& ws) {
  // The corrections below depend on κ = k/(J_S·r) and ρ = k/r, which come from a pre-fit. They
  // enter every regressor linearly, and smoothing is linear, so each raw component is smoothed
  // once and a refinement pass is only a linear combination of the smoothed components.
  //
  // Point speeds: with point_speed, the fourth-order stencil. Each duty step makes the
  // acceleration jump by δ_m = κ·ΔV̄_m (the current follows the step at once), a kink the stencil
  // misreads by e_k = (h/24)·(4δ_k − δ_{k−1} − δ_{k+1}); so ω(t_k) = ω4_k − κ·E_k with E the same
  // stencil on ΔV̄. The current sample balances the speed at t_k⁻ − τ (RC lag), using the
  // acceleration just before the step, α_k − δ_k/2: ω_read = ω4 − τα + κ·(τ·ΔV̄/2 − E).
  const std::size_t n = in.time_s.size();
  const bool kinks = correctsKinks(fix);
  Vec& dv = ws.dv;  // ΔV̄_m = V̄_m − V̄_{m−1}, the step at t_m (V̄_m = duty_m · supply read at t_{m+1})
  dv.assign(n, 0.0);
  if (kinks) {
    for (std::size_t m = 1; m + 1 < n; ++m) {
      dv[m] = in.duty[m] * in.supply_v[m + 1] - in.duty[m - 1] * in.supply_v[m];
    }
  }
  Vec& kink_e = ws.kink_e;  // E_k
  kink_e.assign(n, 0.0);
  if (kinks) {
    for (std::size_t k = 1; k + 1 < n; ++k) {
      kink_e[k] = sig.h_s / 24.0 * (4.0 * dv[k] - dv[k - 1] - dv[k + 1]);
    }
  }
  Vec& w_read0 = ws.w_read0;
  Vec& w_read1 = ws.w_read1;
  w_read0.resize(n);
  w_read1.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    w_read0[k] = ws.omega_point[k] - sig.tau_s * ws.alpha[k];
    w_read1[k] = kinks ? sig.tau_s * 0.5 * dv[k] - kink_e[k] : 0.0;
  }
}

// --- 3. Balances --------------------------------------------------------------------------------

namespace {

/// Eq. 4.2 speeds carry the stencil's implicit smoothing; with consistent smoothing the other
/// signals of a balance get it too (`companions` times) before the common Gaussian.
void companionPrep(const Corrections& fix, Vec& v, int companions, Vec& scratch) {
  if (fix.consistent_smoothing && !fix.point_speed) companionFilter(v, companions, scratch);
}

/// The window applied to the balances: the Gaussian with consistent smoothing, else none.
std::span<const double> balanceKernel(const Signals& sig, const Corrections& fix) {
  static const std::array<double, 1> no_smoothing{1.0};
  return fix.consistent_smoothing ? std::span<const double>(sig.kernel)
                                  : std::span<const double>(no_smoothing);
}

}  // namespace

std::size_t balanceRowStride(const FitOptions& options, const Corrections& fix) {
  // Striding only makes sense on smoothed (oversampled) balances; unsmoothed rows are all kept.
  return fix.consistent_smoothing ? static_cast<std::size_t>(options.row_stride) : 1;
}

BalanceComponents voltageBalance(const FitInput& in, const Signals& sig, const FitOptions& options,
                                 const Corrections& fix, FitWorkspace::Buffers& ws) {
  const std::size_t n = in.time_s.size();
  BalanceComponents volt;
  Vec& v = ws.v;
  Vec& i = ws.i;
  v.assign(n, kNaN);
  i.assign(in.current_a.begin(), in.current_a.end());
  for (std::size_t k = 0; k < n; ++k) {
    // Row k's sensors are read before duty k is written: they answer to duty k−1.
    if (fix.align_duty) {
      if (k > 0) v[k] = in.duty[k - 1] * in.supply_v[k];
    } else {
      v[k] = in.duty[k] * in.supply_v[k];
    }
  }
  // ω5 carries the five-point stencil's implicit smoothing; V̄ and i get the same (companion)
  // when eq. 4.2 speeds are used, then the same Gaussian goes on all of them.
  companionPrep(fix, v, 1, ws.scratch);
  companionPrep(fix, i, 1, ws.scratch);
  const std::size_t g_half = sig.kernel.size() / 2;
  const std::size_t guard = fix.reversal_guard ? (fix.consistent_smoothing ? g_half + 2 : 2) : 0;
  volt.eligible =
      smoothAtUsableRows({&v, &i, &ws.w_read0, &ws.w_read1}, balanceKernel(sig, fix), ws.motion,
                         guard, balanceRowStride(options, fix), false, ws, ws.volt_rows);
  volt.rows = ws.volt_rows.size();
  if (volt.eligible < kMinRowsPerEquation || volt.rows < kMinRowsPerEquation / 8) {
    throw IdentificationRefused(
        "too few moving samples: " + std::to_string(volt.eligible) + " of " + std::to_string(n) +
        " usable (need " + std::to_string(kMinRowsPerEquation) +
        "); was the motor running? (threshold " +
        std::to_string(options.min_speed_counts_per_sample) + " counts/sample)");
  }
  volt.r = reduceComponents(ws, volt.rows);
  return volt;
}

BalanceComponents torqueBalance(const FitInput& in, const Signals& sig, const FitOptions& options,
                                const Corrections& fix, FitWorkspace::Buffers& ws) {
  const std::size_t n = in.time_s.size();
  const bool kinks = correctsKinks(fix);
  BalanceComponents tq;
  Vec& i0 = ws.i0;
  Vec& i1 = ws.i1;
  Vec& i2 = ws.i2;
  Vec& a0 = ws.a0;
  Vec& a1 = ws.a1;
  Vec& b = ws.b;
  Vec& s = ws.s;
  for (Vec* v : {&i0, &a0, &b, &s}) v->assign(n, kNaN);
  for (Vec* v : {&i1, &i2, &a1}) v->assign(n, 0.0);
  std::vector<signed char>& motion = ws.torque_motion;
  motion = ws.motion;
  if (fix.interval_current) {
    // Integrate eq. 2.10 over the hold interval [t_j, t_{j+1}]: J_S·(ω_{j+1} − ω_j)/h =
    // k·ī_j − b·ω̄_j − c_S·sgn, where ω̄_j = (θ_{j+1} − θ_j)/h exactly. The current is read once
    // per interval, at its end (behind the RC filter): within the interval r·i + k·ω = V̄_j, so
    // ī_j = i(t_{j+1} − τ) + ρ·(ω_read(t_{j+1}) − ω̄_j).
    for (std::size_t j = 0; j + 1 < n; ++j) {
      b[j] = (ws.theta[j + 1] - ws.theta[j]) / sig.h_s;
      a0[j] = (ws.omega_point[j + 1] - ws.omega_point[j]) / sig.h_s;
      if (kinks) a1[j] = -(ws.kink_e[j + 1] - ws.kink_e[j]) / sig.h_s;
      i0[j] = in.current_a[j + 1];
      i1[j] = ws.w_read0[j + 1] - b[j];
      i2[j] = ws.w_read1[j + 1];
      s[j] = signOf(b[j]);
      const bool same = ws.motion[j] != 0 && ws.motion[j] == ws.motion[j + 1];
      motion[j] = same ? ws.motion[j] : static_cast<signed char>(0);
    }
    motion[n - 1] = 0;
    // acc carries the stencil smoothing of ω5 at both ends (eq. 4.2 speeds): the others get it.
    companionPrep(fix, i0, 1, ws.scratch);
    companionPrep(fix, i1, 1, ws.scratch);
    if (kinks) companionPrep(fix, i2, 1, ws.scratch);
    companionPrep(fix, b, 1, ws.scratch);
    companionPrep(fix, s, 1, ws.scratch);
  } else {
    for (std::size_t k = 0; k < n; ++k) {
      i0[k] = in.current_a[k];
      b[k] = ws.omega5[k];
      s[k] = static_cast<double>(ws.motion[k]);
    }
    if (fix.consistent_smoothing) {
      // dω/dt = D5·G·D5·θ = G·(D5·ω5): hand the Gaussian the raw D5·ω5, and give i and sgn ω
      // the stencil smoothing twice and ω once more (it carries one).
      fivePointDerivative(ws.omega5, sig.h_s, a0);
      companionFilter(i0, 2, ws.scratch);
      companionFilter(s, 2, ws.scratch);
      companionFilter(b, 1, ws.scratch);
    } else {
      a0 = ws.alpha;  // the seed's dω/dt: eq. 4.2 on the Gaussian-smoothed ω
    }
  }
  const std::size_t g_half = sig.kernel.size() / 2;
  const std::size_t guard = fix.reversal_guard ? (fix.consistent_smoothing ? g_half + 3 : 3) : 0;
  tq.eligible =
      smoothAtUsableRows({&i0, &i1, &i2, &a0, &a1, &b, &s}, balanceKernel(sig, fix), motion, guard,
                         balanceRowStride(options, fix), options.fit_offset, ws, ws.torque_rows);
  tq.rows = ws.torque_rows.size();
  if (tq.eligible < kMinRowsPerEquation || tq.rows < kMinRowsPerEquation / 8) {
    throw IdentificationRefused("too few usable samples for the torque balance: " +
                                std::to_string(tq.eligible) + " of " + std::to_string(n));
  }
  tq.r = reduceComponents(ws, tq.rows);
  return tq;
}

// --- 4. Assembly and refinement -----------------------------------------------------------------

namespace {
// Component coefficients of each column of A (Mix) and of the right-hand side (Coeffs); at most
// 8 components and 6 unknowns, so they live on the stack.
using Coeffs = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 8, 1>;
using Mix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 8, 6>;
}  // namespace

StackedSystem::StackedSystem(const BalanceComponents& voltage, const BalanceComponents& torque,
                             const Layout& layout, double k_known)
    : volt_r_(voltage.r),
      tq_r_(torque.r),
      lay_(layout),
      k_known_(layout.k_given ? k_known : 0.0),
      m_volt_(static_cast<Eigen::Index>(voltage.rows)),
      m_tq_(static_cast<Eigen::Index>(torque.rows)) {}

Rows StackedSystem::voltageRows(double kappa, double weight) const {
  Mix mix = Mix::Zero(volt_r_.cols(), lay_.count);
  Coeffs rhs = Coeffs::Zero(volt_r_.cols());
  Coeffs w = Coeffs::Zero(volt_r_.cols());
  w(kW0) = 1.0;
  w(kW1) = kappa;
  mix(kI, lay_.r) = 1.0;
  rhs(kV) = 1.0;
  if (lay_.k_given) {
    rhs -= k_known_ * w;
  } else {
    mix.col(lay_.k) = w;
  }
  return Rows{weight * volt_r_ * mix, weight * volt_r_ * rhs};
}

Rows StackedSystem::torqueRows(double kappa, double rho, double weight) const {
  Mix mix = Mix::Zero(tq_r_.cols(), lay_.count);
  Coeffs rhs = Coeffs::Zero(tq_r_.cols());
  Coeffs current = Coeffs::Zero(tq_r_.cols());
  current(kI0) = 1.0;
  current(kI1) = rho;
  current(kI2) = rho * kappa;
  if (lay_.k_given) {
    rhs = k_known_ * current;
  } else {
    mix.col(lay_.k) = -current;
  }
  mix(kA0, lay_.js) = 1.0;
  mix(kA1, lay_.js) = kappa;
  mix(kB, lay_.b) = 1.0;
  mix(kS, lay_.cs) = 1.0;
  if (lay_.offset) mix(kOne, lay_.off) = -1.0;
  return Rows{weight * tq_r_ * mix, weight * tq_r_ * rhs};
}

StackedSolution solveAndRefine(const StackedSystem& system, const Corrections& fix) {
  const Layout& lay = system.layout();
  const double k_known = system.kKnown();
  const Eigen::Index m_volt = system.voltageObservations();
  const Eigen::Index m_tq = system.torqueObservations();
  const bool kinks = correctsKinks(fix);
  StackedSolution sol;

  // Pre-fit of the voltage balance alone: k, r (hence ρ) and the voltage residual scale.
  double k_pre = k_known;
  double sigma_v = 1.0;
  {
    const Rows vr = system.voltageRows(0.0, 1.0);
    std::vector<Eigen::Index> cols{lay.r};
    if (!lay.k_given) cols.push_back(lay.k);
    const LeastSquaresResult pre = solveLeastSquares(vr.a(Eigen::all, cols), vr.rhs, m_volt);
    if (!lay.k_given) k_pre = pre.x(1);
    if (fix.interval_current && pre.x(0) > 0.0) sol.rho = k_pre / pre.x(0);
    sigma_v = std::sqrt(pre.rss / static_cast<double>(m_volt - pre.x.size()));
  }

  if (fix.weight_balances) {
    // Torque residual scale from a fit with the pre-fit k held: the torque balance alone is
    // homogeneous in [k, J_S, b, c_S] and cannot fix the scale.
    const Rows tr = system.torqueRows(0.0, sol.rho, 1.0);
    std::vector<Eigen::Index> cols{lay.js, lay.b, lay.cs};
    if (lay.offset) cols.push_back(lay.off);
    const Eigen::VectorXd rhs = lay.k_given ? tr.rhs : Eigen::VectorXd(-k_pre * tr.a.col(lay.k));
    const LeastSquaresResult tpre = solveLeastSquares(tr.a(Eigen::all, cols), rhs, m_tq);
    const double sigma_t = std::sqrt(tpre.rss / static_cast<double>(m_tq - tpre.x.size()));
    sol.weight_v = sigma_v > 0.0 ? 1.0 / sigma_v : 1.0;
    sol.weight_t = sigma_t > 0.0 ? 1.0 / sigma_t : 1.0;
  }

  const auto solveStacked = [&]() {
    const Rows vr = system.voltageRows(sol.kappa, sol.weight_v);
    const Rows tr = system.torqueRows(sol.kappa, sol.rho, sol.weight_t);
    Eigen::MatrixXd a(vr.a.rows() + tr.a.rows(), lay.count);
    a << vr.a, tr.a;
    Eigen::VectorXd b(vr.rhs.size() + tr.rhs.size());
    b << vr.rhs, tr.rhs;
    sol.fit = solveLeastSquares(a, b, m_volt + m_tq);
  };
  solveStacked();
  // Refinements with the stacked k/r (interval current) and κ = k/(J_S·r) (duty-step kinks); the
  // corrections are small, so two passes settle them far below the noise.
  const bool refine = fix.interval_current || kinks;
  for (int pass = 0; refine && pass < 2; ++pass) {
    const double r_fit = sol.fit.x(lay.r);
    const double k_fit = lay.k_given ? k_known : sol.fit.x(lay.k);
    const double j_fit = sol.fit.x(lay.js);
    if (!(r_fit > 0.0) || !(j_fit > 0.0)) break;
    if (fix.interval_current) sol.rho = k_fit / r_fit;
    if (kinks) sol.kappa = k_fit / (j_fit * r_fit);
    solveStacked();
  }
  return sol;
}

// --- 5. Report ----------------------------------------------------------------------------------

double smoothingVarianceInflation(std::span<const double> kernel, std::size_t stride) {
  // Smoothing every row with the Gaussian correlates the residuals: for slowly varying regressors
  // the variance of the estimates grows by Σ_τ ρ(τ) = (Σg)²/Σg² = 1/Σg² (≈ 2√π·σ, 12.4 for
  // σ = 3.5) over what the i.i.d. formula says. With rows `stride` apart the factor is
  // Σ_{l ≡ 0 mod stride} (g⋆g)(l) / Σg².
  const auto width = static_cast<std::ptrdiff_t>(kernel.size());
  double sum_g2 = 0.0, inflation = 0.0;
  for (std::ptrdiff_t lag = -(width - 1); lag < width; ++lag) {
    double autocorr = 0.0;
    for (std::ptrdiff_t j = std::max<std::ptrdiff_t>(0, -lag); j < std::min(width, width - lag);
         ++j) {
      autocorr += kernel[static_cast<std::size_t>(j)] * kernel[static_cast<std::size_t>(j + lag)];
    }
    if (lag == 0) sum_g2 = autocorr;
    if (lag % static_cast<std::ptrdiff_t>(stride) == 0) inflation += autocorr;
  }
  return inflation / sum_g2;
}

FitReport makeReport(const StackedSystem& system, StackedSolution solution, const Signals& sig,
                     std::size_t n_total, const FitOptions& options, const Corrections& fix,
                     const BalanceComponents& voltage, const BalanceComponents& torque) {
  const Layout& lay = system.layout();
  const std::size_t n = n_total;
  LeastSquaresResult& fit = solution.fit;
  FitReport report;
  report.method = options.method;
  report.n_total = n;
  report.k_was_given = lay.k_given;
  report.condition_number = fit.condition_number;
  report.n_used = voltage.eligible;
  report.n_rows = voltage.rows + torque.rows;
  report.n_still = sig.still;
  report.n_edge = n - sig.still - report.n_used;

  if (!(fit.condition_number < kMaxConditionNumber)) {
    throw IdentificationRefused(
        "insufficient excitation: the regression is ill-conditioned (condition number " +
        std::to_string(fit.condition_number) + " > " + std::to_string(kMaxConditionNumber) +
        "); run a sweep that reverses and varies speed and acceleration");
  }

  // Measured: with this factor the reported standard errors match the seed-to-seed spread on
  // simulated trials (docs/identification.md).
  if (fix.consistent_smoothing) {
    fit.covariance *= smoothingVarianceInflation(sig.kernel, balanceRowStride(options, fix));
  }
  const auto estimate = [&](int idx) {
    return ParameterEstimate{fit.x(idx), std::sqrt(std::max(0.0, fit.covariance(idx, idx)))};
  };
  report.r_ohm = estimate(lay.r);
  report.k_nm_per_a = lay.k_given ? ParameterEstimate{system.kKnown(), 0.0} : estimate(lay.k);
  report.js_kgm2 = estimate(lay.js);
  report.b_nm_s = estimate(lay.b);
  report.cs_nm = estimate(lay.cs);
  if (lay.offset) report.offset_nm = estimate(lay.off);

  if (report.k_nm_per_a.value < 0.0) {
    throw IdentificationRefused(
        "identified k = " + std::to_string(report.k_nm_per_a.value) +
        " N*m/A is negative: the encoder or the current sensor polarity is reversed (positive "
        "current must turn the disc in the direction of increasing counts)");
  }
  if (report.r_ohm.value <= 0.0) {
    throw IdentificationRefused("identified r = " + std::to_string(report.r_ohm.value) +
                                " ohm is not positive: check the current sensor and duty sign");
  }

  // Metrics in physical units on the rows used (section 4.5).
  const Rows vr = system.voltageRows(solution.kappa, 1.0);
  const Rows tr = system.torqueRows(solution.kappa, solution.rho, 1.0);
  // Residual norms of the reduced rows are those of the rows used (orthogonalReduction).
  const Eigen::VectorXd ev = vr.rhs - vr.a * fit.x;
  const Eigen::VectorXd et = tr.rhs - tr.a * fit.x;
  const auto m_volt = static_cast<double>(system.voltageObservations());
  const auto m_tq = static_cast<double>(system.torqueObservations());
  report.mse_v2 = ev.squaredNorm() / m_volt;
  report.rmse_v = std::sqrt(report.mse_v2);
  report.mse_nm2 = et.squaredNorm() / m_tq;
  report.rmse_nm = std::sqrt(report.mse_nm2);
  const double denom = vr.rhs.squaredNorm() + tr.rhs.squaredNorm();
  report.r2 = denom > 0.0 ? 1.0 - (ev.squaredNorm() + et.squaredNorm()) / denom : 0.0;
  return report;
}

}  // namespace rapid::ident::stages

#include "ident/motor_fit.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <numbers>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "ident/least_squares.h"
#include "ident/signal.h"
#include "ident/simd_clones.h"

namespace rapid::ident {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
/// Fewer moving rows than this cannot support five parameters with useful standard errors.
constexpr std::size_t kMinRowsPerEquation = 50;
/// Column-scaled condition number above which the excitation is judged insufficient. A section-4.5
/// sweep gives about 3; a constant-speed run about 3e4 and a slow square wave about 1e4, both with
/// meaningless J_S, b, c_S (measured with the bench model; see docs/identification.md).
constexpr double kMaxConditionNumber = 1e3;

using Vec = std::vector<double>;

void requireOption(bool ok, const char* field, double value, const char* constraint) {
  if (!ok) {
    throw std::invalid_argument(std::string("FitOptions.") + field + " = " + std::to_string(value) +
                                ": expected " + constraint);
  }
}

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

/// Unknown layout: r, k, J_S, b, c_S, [offset]; k is absent when given.
struct Layout {
  bool k_given = false;
  bool offset = false;
  int r = 0, k = -1, js = 1, b = 2, cs = 3, off = -1, count = 4;
  static Layout make(bool k_given, bool offset) {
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
};

struct Rows {
  Eigen::MatrixXd a;
  Eigen::VectorXd rhs;
};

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

}  // namespace

/// Every per-sample buffer of identifyMotor, kept between calls so that identifying a lot of
/// trials allocates nothing once the largest trial has been seen (docs/benchmarks.md,
/// "Identification": fresh heap pages per trial cost more than the arithmetic).
struct FitWorkspace::Buffers {
  Vec theta, omega5, smoothed_omega5, alpha;
  Vec omega_point;                  // speed at the sample instants used in the regressors
  std::vector<signed char> motion;  // sgn ω5 where |ω5| ≥ threshold, else 0
  Vec dv, kink_e, w_read0, w_read1;
  Vec v, i;                      // voltage balance components before smoothing
  Vec i0, i1, i2, a0, a1, b, s;  // torque balance components before smoothing
  std::vector<signed char> torque_motion;
  Vec scratch;
  // smoothAtUsableRows
  std::vector<std::size_t> nan_prefix, bad_prefix, volt_rows, torque_rows;
  std::vector<unsigned char> has_nan;
  Vec interleaved, components;
};

FitWorkspace::FitWorkspace() : buffers_(std::make_unique<Buffers>()) {}
FitWorkspace::~FitWorkspace() = default;
FitWorkspace::FitWorkspace(FitWorkspace&&) noexcept = default;
FitWorkspace& FitWorkspace::operator=(FitWorkspace&&) noexcept = default;

namespace {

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

std::string_view toString(FitMethod m) {
  switch (m) {
    case FitMethod::kPaper:
      return "paper";
    case FitMethod::kWeighted:
      return "weighted";
  }
  return "unknown";
}

FitMethod fitMethodFromString(std::string_view s) {
  if (s == "paper") return FitMethod::kPaper;
  if (s == "weighted") return FitMethod::kWeighted;
  throw std::invalid_argument("unknown identification method '" + std::string(s) +
                              "': expected 'weighted' or 'paper'");
}

void FitOptions::validate() const {
  requireOption(smoothing_window_samples >= 1 && smoothing_window_samples % 2 == 1,
                "smoothing_window_samples", smoothing_window_samples, "an odd number >= 1");
  requireOption(std::isfinite(smoothing_sigma_samples) && smoothing_sigma_samples > 0.0,
                "smoothing_sigma_samples", smoothing_sigma_samples, "a finite number > 0");
  requireOption(std::isfinite(min_speed_counts_per_sample) && min_speed_counts_per_sample > 0.0,
                "min_speed_counts_per_sample", min_speed_counts_per_sample, "> 0");
  requireOption(std::isfinite(current_filter_hz) && current_filter_hz > 0.0, "current_filter_hz",
                current_filter_hz, "> 0");
  requireOption(row_stride >= 1 && row_stride <= 8, "row_stride", row_stride, "in [1, 8]");
  if (known_k_nm_per_a) {
    requireOption(std::isfinite(*known_k_nm_per_a) && *known_k_nm_per_a > 0.0, "known_k_nm_per_a",
                  *known_k_nm_per_a, "> 0");
  }
}

Corrections FitOptions::effectiveCorrections() const {
  if (corrections) return *corrections;
  if (method == FitMethod::kPaper)
    return Corrections{false, false, false, false, false, false, false, false};
  return Corrections{};
}

FitReport identifyMotor(const FitInput& in, const FitOptions& options) {
  // Fresh buffers cost more than the identification itself (first-touch page faults of a few MB:
  // docs/benchmarks.md, "Identification"), so callers without a workspace share one per thread.
  thread_local FitWorkspace workspace;
  return identifyMotor(in, options, workspace);
}

FitReport identifyMotor(const FitInput& in, const FitOptions& options, FitWorkspace& workspace) {
  FitWorkspace::Buffers& ws = *workspace.buffers_;
  options.validate();
  const std::size_t n = in.time_s.size();
  if (in.duty.size() != n || in.supply_v.size() != n || in.current_a.size() != n ||
      in.encoder_counts.size() != n) {
    throw std::invalid_argument("identifyMotor: the five columns differ in length");
  }
  if (!(in.sample_rate_hz > 0.0) || !std::isfinite(in.sample_rate_hz)) {
    throw std::invalid_argument("identifyMotor: sample_rate_hz must be > 0");
  }
  if (in.encoder_cpr <= 0) throw std::invalid_argument("identifyMotor: encoder_cpr must be > 0");
  const Corrections fix = options.effectiveCorrections();
  const Layout lay = Layout::make(options.known_k_nm_per_a.has_value(), options.fit_offset);

  FitReport report;
  report.method = options.method;
  report.n_total = n;
  report.k_was_given = lay.k_given;
  if (n < 2 * kMinRowsPerEquation) {
    throw IdentificationRefused("the trial has " + std::to_string(n) + " samples; at least " +
                                std::to_string(2 * kMinRowsPerEquation) + " are needed");
  }

  // --- Signals common to both balances -------------------------------------------------------
  struct {
    double h_s = 0.0;
    double tau_s = 0.0;  // current-sensor RC time constant (0 when not compensated)
  } sig;
  sig.h_s = 1.0 / in.sample_rate_hz;
  sig.tau_s =
      fix.current_filter_lag ? 1.0 / (2.0 * std::numbers::pi * options.current_filter_hz) : 0.0;
  const double rad_per_count = 2.0 * std::numbers::pi / (4.0 * in.encoder_cpr);
  ws.theta.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    ws.theta[k] = static_cast<double>(in.encoder_counts[k]) * rad_per_count;
  }
  ws.omega5.resize(n);
  fivePointDerivative(ws.theta, sig.h_s, ws.omega5);  // eq. 4.2
  const std::vector<double> kernel =
      gaussianKernel(options.smoothing_window_samples, options.smoothing_sigma_samples);
  const std::size_t g_half = kernel.size() / 2;
  ws.smoothed_omega5.resize(n);
  smoothCentered(ws.omega5, kernel, ws.smoothed_omega5);
  ws.alpha.resize(n);
  fivePointDerivative(ws.smoothed_omega5, sig.h_s, ws.alpha);  // dω/dt, section 4.2.2
  if (fix.point_speed) {
    ws.omega_point.resize(n);
    fourthOrderDerivative(ws.theta, sig.h_s, ws.omega_point);
  } else {
    ws.omega_point = ws.omega5;
  }
  const double min_speed = options.min_speed_counts_per_sample * rad_per_count / sig.h_s;
  ws.motion.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    const double w = ws.omega5[k];
    ws.motion[k] = std::isfinite(w) && std::abs(w) >= min_speed
                       ? static_cast<signed char>(signOf(w))
                       : static_cast<signed char>(0);
  }

  // A time step far from the nominal period (a missed or late tick the reader reported as a gap)
  // breaks every stencil across it: treat the samples on both sides as unusable.
  std::size_t still = 0;
  for (signed char m : ws.motion) still += m == 0 ? 1 : 0;
  for (std::size_t k = 1; k < n; ++k) {
    const double dt = in.time_s[k] - in.time_s[k - 1];
    if (std::abs(dt - sig.h_s) > 0.5 * sig.h_s) {
      ws.motion[k - 1] = 0;
      ws.motion[k] = 0;
    }
  }

  // --- Regressor components ------------------------------------------------------------------
  // The corrections below depend on κ = k/(J_S·r) and ρ = k/r, which come from a pre-fit. They
  // enter every regressor linearly, and smoothing is linear, so each raw component is smoothed
  // once and a refinement pass is only a linear combination of the smoothed components.
  //
  // Point speeds: with point_speed, the fourth-order stencil. Each duty step makes the
  // acceleration jump by δ_m = κ·ΔV̄_m (the current follows the step at once), a kink the stencil
  // misreads by e_k = (h/24)·(4δ_k − δ_{k−1} − δ_{k+1}); so ω(t_k) = ω4_k − κ·E_k with E the same
  // stencil on ΔV̄. The current sample balances the speed at t_k⁻ − τ (RC lag), using the
  // acceleration just before the step, α_k − δ_k/2: ω_read = ω4 − τα + κ·(τ·ΔV̄/2 − E).
  const bool kinks = fix.point_speed && fix.duty_step_kinks;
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
  // Eq. 4.2 speeds carry the stencil's implicit smoothing; with consistent smoothing the other
  // signals of a balance get it too (`companions` times) before the common Gaussian.
  const auto prep = [&](Vec& v, int companions) {
    if (fix.consistent_smoothing && !fix.point_speed) companionFilter(v, companions, ws.scratch);
  };
  const std::vector<double> no_smoothing{1.0};
  const std::span<const double> smoothing = fix.consistent_smoothing
                                                ? std::span<const double>(kernel)
                                                : std::span<const double>(no_smoothing);
  // Striding only makes sense on smoothed (oversampled) balances; unsmoothed rows are all kept.
  const std::size_t stride =
      fix.consistent_smoothing ? static_cast<std::size_t>(options.row_stride) : 1;

  // A balance as smoothed components over its usable rows, reduced to their triangular factor
  // `r` (orthogonalReduction) as soon as they are complete:
  //   voltage [V, I, W0, W1]:  rhs = V,  col_r = I,  col_k = W0 + κ·W1
  //   torque  [I0, I1, I2, A0, A1, B, S, (1)]:  rhs = 0,  col_k = −(I0 + ρ·I1 + ρκ·I2),
  //           col_J = A0 + κ·A1,  col_b = B,  col_c = S,  col_offset = −1
  struct Components {
    std::size_t eligible = 0;
    std::size_t rows = 0;
    Eigen::MatrixXd r;
  };
  enum VoltageComponent : Eigen::Index { kV, kI, kW0, kW1 };
  enum TorqueComponent : Eigen::Index { kI0, kI1, kI2, kA0, kA1, kB, kS, kOne };
  // --- Voltage balance V̄ = r·i + k·ω (eq. 2.7), on the sample grid ----------------------------
  Components volt;
  {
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
    prep(v, 1);
    prep(i, 1);
    const std::size_t guard = fix.reversal_guard ? (fix.consistent_smoothing ? g_half + 2 : 2) : 0;
    volt.eligible = smoothAtUsableRows({&v, &i, &w_read0, &w_read1}, smoothing, ws.motion, guard,
                                       stride, false, ws, ws.volt_rows);
    volt.rows = ws.volt_rows.size();
  }
  const std::size_t n_volt = volt.eligible;
  if (n_volt < kMinRowsPerEquation || volt.rows < kMinRowsPerEquation / 8) {
    throw IdentificationRefused(
        "too few moving samples: " + std::to_string(n_volt) + " of " + std::to_string(n) +
        " usable (need " + std::to_string(kMinRowsPerEquation) +
        "); was the motor running? (threshold " +
        std::to_string(options.min_speed_counts_per_sample) + " counts/sample)");
  }
  volt.r = reduceComponents(ws, volt.rows);

  // --- Torque balance J_S·dω/dt = k·i − b·ω − c_S·sgn ω (eq. 2.10) -----------------------------
  // Written as 0 = −k·i + J_S·dω/dt + b·ω + c_S·sgn ω (− τ_offset), the row of eq. 4.3.
  Components tq;
  {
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
        if (kinks) a1[j] = -(kink_e[j + 1] - kink_e[j]) / sig.h_s;
        i0[j] = in.current_a[j + 1];
        i1[j] = w_read0[j + 1] - b[j];
        i2[j] = w_read1[j + 1];
        s[j] = signOf(b[j]);
        const bool same = ws.motion[j] != 0 && ws.motion[j] == ws.motion[j + 1];
        motion[j] = same ? ws.motion[j] : static_cast<signed char>(0);
      }
      motion[n - 1] = 0;
      // acc carries the stencil smoothing of ω5 at both ends (eq. 4.2 speeds): the others get it.
      prep(i0, 1);
      prep(i1, 1);
      if (kinks) prep(i2, 1);
      prep(b, 1);
      prep(s, 1);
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
    const std::size_t guard = fix.reversal_guard ? (fix.consistent_smoothing ? g_half + 3 : 3) : 0;
    tq.eligible = smoothAtUsableRows({&i0, &i1, &i2, &a0, &a1, &b, &s}, smoothing, motion, guard,
                                     stride, lay.offset, ws, ws.torque_rows);
    tq.rows = ws.torque_rows.size();
  }
  const std::size_t n_torque = tq.eligible;
  if (n_torque < kMinRowsPerEquation || tq.rows < kMinRowsPerEquation / 8) {
    throw IdentificationRefused("too few usable samples for the torque balance: " +
                                std::to_string(n_torque) + " of " + std::to_string(n));
  }
  tq.r = reduceComponents(ws, tq.rows);

  // --- Assembly of the stacked system A·x = b (eq. 4.3) for given κ, ρ and weights -------------
  // Every regressor and right-hand side is a linear combination of a balance's components, with
  // κ, ρ and the weights as coefficients. So each component matrix is reduced once to its
  // triangular factor (orthogonalReduction: ‖C·y‖ = ‖R̃·y‖), and every solve below (pre-fits,
  // weighting, refinement passes, metrics) runs on at most 12 rows with exactly the solution,
  // residual sum of squares, covariance and condition number of the full stacked system.
  const double k_known = lay.k_given ? *options.known_k_nm_per_a : 0.0;
  const Eigen::MatrixXd& volt_r = volt.r;
  const Eigen::MatrixXd& tq_r = tq.r;
  const auto m_volt = static_cast<Eigen::Index>(volt.rows);
  const auto m_tq = static_cast<Eigen::Index>(tq.rows);
  // Component coefficients of each column of A (Mix) and of the right-hand side (Coeffs); at most
  // 8 components and 6 unknowns, so they live on the stack.
  using Coeffs = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 8, 1>;
  using Mix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 8, 6>;
  const auto voltageRows = [&](double kappa, double weight) {
    Mix mix = Mix::Zero(volt_r.cols(), lay.count);
    Coeffs rhs = Coeffs::Zero(volt_r.cols());
    Coeffs w = Coeffs::Zero(volt_r.cols());
    w(kW0) = 1.0;
    w(kW1) = kappa;
    mix(kI, lay.r) = 1.0;
    rhs(kV) = 1.0;
    if (lay.k_given) {
      rhs -= k_known * w;
    } else {
      mix.col(lay.k) = w;
    }
    return Rows{weight * volt_r * mix, weight * volt_r * rhs};
  };
  const auto torqueRows = [&](double kappa, double rho, double weight) {
    Mix mix = Mix::Zero(tq_r.cols(), lay.count);
    Coeffs rhs = Coeffs::Zero(tq_r.cols());
    Coeffs current = Coeffs::Zero(tq_r.cols());
    current(kI0) = 1.0;
    current(kI1) = rho;
    current(kI2) = rho * kappa;
    if (lay.k_given) {
      rhs = k_known * current;
    } else {
      mix.col(lay.k) = -current;
    }
    mix(kA0, lay.js) = 1.0;
    mix(kA1, lay.js) = kappa;
    mix(kB, lay.b) = 1.0;
    mix(kS, lay.cs) = 1.0;
    if (lay.offset) mix(kOne, lay.off) = -1.0;
    return Rows{weight * tq_r * mix, weight * tq_r * rhs};
  };

  // Pre-fit of the voltage balance alone: k, r (hence ρ) and the voltage residual scale.
  double k_pre = k_known;
  double rho = 0.0;
  double sigma_v = 1.0;
  {
    const Rows vr = voltageRows(0.0, 1.0);
    std::vector<Eigen::Index> cols{lay.r};
    if (!lay.k_given) cols.push_back(lay.k);
    const LeastSquaresResult pre = solveLeastSquares(vr.a(Eigen::all, cols), vr.rhs, m_volt);
    if (!lay.k_given) k_pre = pre.x(1);
    if (fix.interval_current && pre.x(0) > 0.0) rho = k_pre / pre.x(0);
    sigma_v = std::sqrt(pre.rss / static_cast<double>(m_volt - pre.x.size()));
  }

  double weight_v = 1.0;
  double weight_t = 1.0;
  if (fix.weight_balances) {
    // Torque residual scale from a fit with the pre-fit k held: the torque balance alone is
    // homogeneous in [k, J_S, b, c_S] and cannot fix the scale.
    const Rows tr = torqueRows(0.0, rho, 1.0);
    std::vector<Eigen::Index> cols{lay.js, lay.b, lay.cs};
    if (lay.offset) cols.push_back(lay.off);
    const Eigen::VectorXd rhs = lay.k_given ? tr.rhs : Eigen::VectorXd(-k_pre * tr.a.col(lay.k));
    const LeastSquaresResult tpre = solveLeastSquares(tr.a(Eigen::all, cols), rhs, m_tq);
    const double sigma_t = std::sqrt(tpre.rss / static_cast<double>(m_tq - tpre.x.size()));
    weight_v = sigma_v > 0.0 ? 1.0 / sigma_v : 1.0;
    weight_t = sigma_t > 0.0 ? 1.0 / sigma_t : 1.0;
  }

  LeastSquaresResult fit;
  double kappa = 0.0;
  const auto solveStacked = [&]() {
    const Rows vr = voltageRows(kappa, weight_v);
    const Rows tr = torqueRows(kappa, rho, weight_t);
    Eigen::MatrixXd a(vr.a.rows() + tr.a.rows(), lay.count);
    a << vr.a, tr.a;
    Eigen::VectorXd b(vr.rhs.size() + tr.rhs.size());
    b << vr.rhs, tr.rhs;
    fit = solveLeastSquares(a, b, m_volt + m_tq);
  };
  solveStacked();
  // Refinements with the stacked k/r (interval current) and κ = k/(J_S·r) (duty-step kinks); the
  // corrections are small, so two passes settle them far below the noise.
  const bool refine = fix.interval_current || kinks;
  for (int pass = 0; refine && pass < 2; ++pass) {
    const double r_fit = fit.x(lay.r);
    const double k_fit = lay.k_given ? k_known : fit.x(lay.k);
    const double j_fit = fit.x(lay.js);
    if (!(r_fit > 0.0) || !(j_fit > 0.0)) break;
    if (fix.interval_current) rho = k_fit / r_fit;
    if (kinks) kappa = k_fit / (j_fit * r_fit);
    solveStacked();
  }

  report.condition_number = fit.condition_number;
  report.n_used = volt.eligible;
  report.n_rows = volt.rows + tq.rows;
  report.n_still = still;
  report.n_edge = n - still - report.n_used;

  if (!(fit.condition_number < kMaxConditionNumber)) {
    throw IdentificationRefused(
        "insufficient excitation: the regression is ill-conditioned (condition number " +
        std::to_string(fit.condition_number) + " > " + std::to_string(kMaxConditionNumber) +
        "); run a sweep that reverses and varies speed and acceleration");
  }

  // Smoothing every row with the Gaussian correlates the residuals: for slowly varying regressors
  // the variance of the estimates grows by Σ_τ ρ(τ) = (Σg)²/Σg² = 1/Σg² (≈ 2√π·σ, 12.4 for
  // σ = 3.5) over what the i.i.d. formula says. Measured: with this factor the reported standard
  // errors match the seed-to-seed spread on simulated trials (docs/identification.md).
  if (fix.consistent_smoothing) {
    // With rows `stride` apart the factor is Σ_{l ≡ 0 mod stride} (g⋆g)(l) / Σg².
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
    fit.covariance *= inflation / sum_g2;
  }
  const auto estimate = [&](int idx) {
    return ParameterEstimate{fit.x(idx), std::sqrt(std::max(0.0, fit.covariance(idx, idx)))};
  };
  report.r_ohm = estimate(lay.r);
  report.k_nm_per_a =
      lay.k_given ? ParameterEstimate{*options.known_k_nm_per_a, 0.0} : estimate(lay.k);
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
  {
    const Rows vr = voltageRows(kappa, 1.0);
    const Rows tr = torqueRows(kappa, rho, 1.0);
    // Residual norms of the reduced rows are those of the rows used (orthogonalReduction).
    const Eigen::VectorXd ev = vr.rhs - vr.a * fit.x;
    const Eigen::VectorXd et = tr.rhs - tr.a * fit.x;
    report.mse_v2 = ev.squaredNorm() / static_cast<double>(m_volt);
    report.rmse_v = std::sqrt(report.mse_v2);
    report.mse_nm2 = et.squaredNorm() / static_cast<double>(m_tq);
    report.rmse_nm = std::sqrt(report.mse_nm2);
    const double denom = vr.rhs.squaredNorm() + tr.rhs.squaredNorm();
    report.r2 = denom > 0.0 ? 1.0 - (ev.squaredNorm() + et.squaredNorm()) / denom : 0.0;
  }
  return report;
}

MotorOwnParameters recoverMotorOwn(const FitReport& fit, const RigCalibration& rig, int bolts,
                                   int nuts) {
  if (bolts < 0 || nuts < 0) {
    throw std::invalid_argument("recoverMotorOwn: negative bolt or nut count");
  }
  const double disc = rig.discInertiaKgm2(bolts, nuts);
  MotorOwnParameters own;
  // eq. 2.9: J_S = J_B + n_b·J_bolt + n_n·J_nut + J_E; the rig terms are taken as exact.
  own.je_kgm2 = {fit.js_kgm2.value - disc, fit.js_kgm2.se};
  // eq. 2.11: c_S = α + β·(J_S − J_E) + c_M, and J_S − J_E is the disc-side inertia.
  own.cm_nm = {fit.cs_nm.value - rig.alpha_nm - rig.beta_per_s2 * disc, fit.cs_nm.se};
  return own;
}

}  // namespace rapid::ident

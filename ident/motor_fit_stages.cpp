#include "ident/motor_fit_stages.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "base/format.h"
#include "base/numeric.h"
#include "ident/lag_model.h"
#include "ident/signal.h"
#include "ident/simd_clones.h"

namespace rapid::ident::stages {
namespace {

using base::kNaN;

using Vec = FitWorkspace::Buffers::Vec;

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
    // Unrolled: the loop's own counting and branching was a third of its instructions at four
    // lanes. Each accumulator still adds its taps in order j = 0, 1, …: the same sums.
#pragma GCC unroll 8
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

/// Four doubles, compiled per clone (two SSE2 registers or one AVX2 register). The helpers
/// below take and give them by reference: GCC warns that passing 32-byte vectors by value
/// without AVX changes the ABI (-Wpsabi), even where the calls are inlined.
using Quad = double __attribute__((vector_size(4 * sizeof(double))));

/// Sample t of the four lane vectors q[0..3] (each over samples t = 0 … 3), i.e. [q[0][t],
/// q[1][t], q[2][t], q[3][t]], stored at x + t·stride: a 4 × 4 transpose.
[[gnu::always_inline]] inline void storeTransposed(const Quad* q, double* x, std::size_t stride) {
  // __builtin_shufflevector: GCC (12 and later) and clang both have it.
  const Quad t0 = __builtin_shufflevector(q[0], q[1], 0, 4, 2, 6);
  const Quad t1 = __builtin_shufflevector(q[0], q[1], 1, 5, 3, 7);
  const Quad t2 = __builtin_shufflevector(q[2], q[3], 0, 4, 2, 6);
  const Quad t3 = __builtin_shufflevector(q[2], q[3], 1, 5, 3, 7);
  const Quad rows[4] = {
      __builtin_shufflevector(t0, t2, 0, 1, 4, 5), __builtin_shufflevector(t1, t3, 0, 1, 4, 5),
      __builtin_shufflevector(t0, t2, 2, 3, 6, 7), __builtin_shufflevector(t1, t3, 2, 3, 6, 7)};
  std::memcpy(x, &rows[0], sizeof(Quad));
  std::memcpy(x + stride, &rows[1], sizeof(Quad));
  std::memcpy(x + 2 * stride, &rows[2], sizeof(Quad));
  std::memcpy(x + 3 * stride, &rows[3], sizeof(Quad));
}

/// interleave<4> of exactly four components (the voltage balance), four samples at a time: the
/// same values and flags (the probe sums the lanes in the same order).
RAPID_SIMD_CLONES void interleaveFour(const double* __restrict c0, const double* __restrict c1,
                                      const double* __restrict c2, const double* __restrict c3,
                                      std::size_t n, double* __restrict x,
                                      unsigned char* __restrict flag) {
  std::size_t k = 0;
  for (; k + 4 <= n; k += 4) {
    Quad q[4];
    std::memcpy(&q[0], c0 + k, sizeof(Quad));
    std::memcpy(&q[1], c1 + k, sizeof(Quad));
    std::memcpy(&q[2], c2 + k, sizeof(Quad));
    std::memcpy(&q[3], c3 + k, sizeof(Quad));
    Quad probe{};
    for (const Quad& lane : q) probe += lane;  // NaN if any lane is NaN
    storeTransposed(q, x + 4 * k, 4);
    for (std::size_t t = 0; t < 4; ++t) flag[k + t] = std::isnan(probe[t]) ? 1 : 0;
  }
  for (; k < n; ++k) {
    const double v[4] = {c0[k], c1[k], c2[k], c3[k]};
    double probe = 0.0;
    for (std::size_t c = 0; c < 4; ++c) {
      x[4 * k + c] = v[c];
      probe += v[c];
    }
    flag[k] = std::isnan(probe) ? 1 : 0;
  }
}

/// Interleaves the components into C lanes per sample (padding lanes zero) and flags, per
/// sample, whether any component is NaN, in one pass.
template <int C>
void interleave(std::span<const std::span<const double>> raw, Vec& interleaved,
                std::vector<unsigned char>& has_nan) {
  const std::size_t n = raw.front().size();
  interleaved.resize(n * C);
  has_nan.resize(n);
  if (C == 4 && raw.size() == 4) {
    interleaveFour(raw[0].data(), raw[1].data(), raw[2].data(), raw[3].data(), n,
                   interleaved.data(), has_nan.data());
    return;
  }
  std::array<const double*, C> src{};
  for (std::size_t c = 0; c < raw.size(); ++c) src[c] = raw[c].data();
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

/// out[j] = a[j] | a[j + shift] for j in [0, len).
RAPID_SIMD_CLONES void orShifted(const unsigned char* __restrict a, std::size_t shift,
                                 std::size_t len, unsigned char* __restrict out) {
  for (std::size_t j = 0; j < len; ++j) out[j] = a[j] | a[j + shift];
}

/// out[j] = flags[j] | … | flags[j + width − 1] for j in [0, n − width] (1 ≤ width ≤ n). A
/// window is the union of two windows of the largest power of two 2ᵖ ≤ width, and those are
/// built by doubling, so that every pass is an elementwise OR of two shifted copies (it
/// vectorises: p + 1 passes over n bytes, where a sliding count tested each sample in turn).
void windowAny(const unsigned char* flags, std::size_t n, std::size_t width,
               std::vector<unsigned char>& out, std::vector<unsigned char>& scratch) {
  out.resize(n);
  scratch.resize(n);
  const unsigned char* any = flags;  // any over [j, j + span)
  unsigned char* dst = out.data();
  unsigned char* spare = scratch.data();
  std::size_t span = 1;
  for (; 2 * span <= width; span *= 2) {
    orShifted(any, span, n - 2 * span + 1, dst);
    any = dst;
    std::swap(dst, spare);
  }
  orShifted(any, width - span, n - width + 1, dst);
  if (dst != out.data()) out.swap(scratch);
}

/// bad[j] = 1 where sample j is still or moves opposite to sample j − 1, for j in [1, n).
RAPID_SIMD_CLONES void badSamples(const signed char* __restrict motion, std::size_t n,
                                  unsigned char* __restrict bad) {
  for (std::size_t j = 1; j < n; ++j) {
    bad[j] = static_cast<unsigned char>((motion[j] == 0) | (motion[j] != motion[j - 1]));
  }
}

/// ok[k] = 1 where row k passes usableRows's tests (before the stride), for k in [first, last);
/// returns how many do.
RAPID_SIMD_CLONES std::size_t rowsOk(const signed char* __restrict motion,
                                     const unsigned char* __restrict any_nan,
                                     const unsigned char* __restrict any_bad, std::size_t half,
                                     std::size_t guard, std::size_t first, std::size_t last,
                                     unsigned char* __restrict ok) {
  std::size_t count = 0;
  if (guard == 0) {
    for (std::size_t k = first; k < last; ++k) {
      const auto pass = static_cast<unsigned char>((motion[k] != 0) & (any_nan[k - half] == 0));
      ok[k] = pass;
      count += pass;
    }
  } else {
    for (std::size_t k = first; k < last; ++k) {
      const auto pass = static_cast<unsigned char>((motion[k] != 0) & (any_nan[k - half] == 0) &
                                                   (motion[k - guard] == motion[k]) &
                                                   (any_bad[k - guard + 1] == 0));
      ok[k] = pass;
      count += pass;
    }
  }
  return count;
}

/// smoothAtUsableRows on components already interleaved into ws.interleaved (`components`
/// lanes used of 4 or 8 per sample, ws.has_nan flagging each sample with a NaN lane), e.g. by
/// a balance that computes its components straight into that layout.
std::size_t smoothInterleavedAtUsableRows(std::size_t components, std::span<const double> kernel,
                                          const std::vector<signed char>& motion,
                                          std::size_t guard_radius, std::size_t stride,
                                          bool ones_column, FitWorkspace::Buffers& ws,
                                          std::vector<std::size_t>& rows) {
  const std::size_t eligible =
      usableRows(ws.has_nan, motion, kernel.size() / 2, guard_radius, stride, ws.row_flags, rows);
  const std::size_t m = rows.size();
  ws.components.resize(m * (components + (ones_column ? 1 : 0)));
  (components <= 4 ? smoothInterleaved4 : smoothInterleaved8)(ws.interleaved.data(), kernel.data(),
                                                              kernel.size(), rows.data(), m,
                                                              components, ws.components.data());
  if (ones_column)
    std::fill(ws.components.end() - static_cast<std::ptrdiff_t>(m), ws.components.end(), 1.0);
  return eligible;
}

/// The raw components of one balance smoothed by `kernel`, evaluated only at the rows the
/// regression uses: every `stride`-th sample whose kernel window holds no NaN in any component
/// and whose guard window (±guard_radius) moves in one direction. Fills `rows` and
/// `ws.components` (column-major, rows.size() × (raw.size() + ones_column), the last column all
/// ones when `ones_column`); returns the number of rows eligible before the stride.
std::size_t smoothAtUsableRows(std::span<const std::span<const double>> raw,
                               std::span<const double> kernel,
                               const std::vector<signed char>& motion, std::size_t guard_radius,
                               std::size_t stride, bool ones_column, FitWorkspace::Buffers& ws,
                               std::vector<std::size_t>& rows) {
  if (raw.size() <= 4) {
    interleave<4>(raw, ws.interleaved, ws.has_nan);
  } else if (raw.size() <= 8) {
    interleave<8>(raw, ws.interleaved, ws.has_nan);
  } else {
    throw std::logic_error("smoothAtUsableRows: more than 8 components");
  }
  return smoothInterleavedAtUsableRows(raw.size(), kernel, motion, guard_radius, stride,
                                       ones_column, ws, rows);
}

/// With ws.keep_rows, a copy of the components smoothAtUsableRows left in `ws` for `rows`.
void keepComponents(FitWorkspace::Buffers& ws, std::size_t rows, Eigen::MatrixXd& kept) {
  if (!ws.keep_rows) return;
  const auto m = static_cast<Eigen::Index>(rows);
  const auto c = static_cast<Eigen::Index>(ws.components.size() / std::max<std::size_t>(rows, 1));
  kept = Eigen::Map<const Eigen::MatrixXd>(ws.components.data(), m, c);
}

/// The triangular factor of the components smoothAtUsableRows left in `ws` (destroys them).
Eigen::MatrixXd reduceComponents(FitWorkspace::Buffers& ws, std::size_t rows) {
  const auto m = static_cast<Eigen::Index>(rows);
  const auto c = static_cast<Eigen::Index>(ws.components.size() / std::max<std::size_t>(rows, 1));
  Eigen::Map<Eigen::MatrixXd> components(ws.components.data(), m, c);
  return orthogonalReduction(components);
}

}  // namespace

std::size_t usableRows(std::span<const unsigned char> has_nan, std::span<const signed char> motion,
                       std::size_t half, std::size_t guard, std::size_t stride,
                       FitWorkspace::Buffers::RowFlags& flags, std::vector<std::size_t>& rows) {
  const std::size_t n = motion.size();
  if (has_nan.size() != n) throw std::logic_error("usableRows: has_nan and motion differ in size");
  const std::size_t reach = std::max(half, guard);
  rows.clear();
  if (reach + reach >= n) return 0;
  // any_nan[k − half]: a NaN in row k's kernel window; any_bad[k − guard + 1]: a still or
  // reversing sample in its guard window.
  windowAny(has_nan.data(), n, 2 * half + 1, flags.any_nan, flags.scratch);
  if (guard > 0) {
    flags.bad.resize(n);
    flags.bad[0] = 1;  // no sample before it (never in a guard window: k − guard + 1 ≥ 1)
    badSamples(motion.data(), n, flags.bad.data());
    windowAny(flags.bad.data(), n, 2 * guard, flags.any_bad, flags.scratch);
  }
  flags.ok.resize(n);
  const std::size_t eligible =
      rowsOk(motion.data(), flags.any_nan.data(), guard > 0 ? flags.any_bad.data() : nullptr, half,
             guard, reach, n - reach, flags.ok.data());
  const std::size_t step = std::max<std::size_t>(stride, 1);
  rows.reserve(eligible / step + 1);
  for (std::size_t k = (reach + step - 1) / step * step; k + reach < n; k += step) {
    if (flags.ok[k] != 0) rows.push_back(k);
  }
  return eligible;
}

Layout Layout::make(bool k_given, bool offset, bool torque_only) {
  Layout l;
  l.k_given = k_given || torque_only;
  l.offset = offset;
  l.torque_only = torque_only;
  int next = 0;
  l.r = torque_only ? -1 : next++;
  if (!l.k_given) l.k = next++;
  l.js = next++;
  l.b = next++;
  l.cs = next++;
  if (offset) l.off = next++;
  if (torque_only) l.lag = next++;
  l.count = next;
  return l;
}

// --- 1. Signals ---------------------------------------------------------------------------------

namespace {

/// r from the voltage balance on unsmoothed samples (every 4th moving one), written with the
/// current as the output, i = V/r − (k/r)·(ω − τ_f·α): good to a fraction of a per cent, enough
/// for τ_e = L/r before the real fit.
double quickResistance(const FitInput& in, const Signals& sig, const FitWorkspace::Buffers& ws) {
  double vv = 0.0, vw = 0.0, ww = 0.0, vy = 0.0, wy = 0.0;
  for (std::size_t k = 1; k < ws.motion.size(); k += 4) {
    if (ws.motion[k] == 0) continue;
    const double v = in.duty[k - 1] * in.supply_v[k];
    if (k < 2 || k + 2 >= ws.motion.size()) continue;
    const double* t = ws.theta.data() + k;
    const double accel =
        (-t[-2] + 16.0 * t[-1] - 30.0 * t[0] + 16.0 * t[1] - t[2]) / (12.0 * sig.h_s * sig.h_s);
    const double w = ws.omega_point[k] - sig.tau_s * accel;
    const double y = in.current_a[k];
    if (!std::isfinite(v) || !std::isfinite(w) || !std::isfinite(y)) continue;
    vv += v * v;
    vw += v * w;
    ww += w * w;
    vy += v * y;
    wy += w * y;
  }
  const double det = vv * ww - vw * vw;
  if (!(det > 0.0)) return kNaN;
  const double inv_r = (vy * ww - wy * vw) / det;
  return inv_r > 0.0 ? 1.0 / inv_r : kNaN;
}

/// motion[k] = sgn ω5_k where ω5_k is finite and |ω5_k| ≥ min_speed, else 0; returns how many
/// are 0. Then, since a time step far from the nominal period (a missed or late tick the reader
/// reported as a gap) breaks every stencil across it, motion is 0 on both sides of a step
/// t_k − t_{k−1} more than h/2 off h. One pass, branch-free so that it vectorises.
RAPID_SIMD_CLONES std::size_t motionFlags(const double* __restrict omega5,
                                          const double* __restrict time_s, std::size_t n,
                                          double min_speed, double h,
                                          signed char* __restrict motion) {
  const double tolerance = 0.5 * h;
  // Bitwise & and | throughout: short-circuit tests would be branches, which do not vectorise.
  const auto offStep = [&](std::size_t k) {  // the step into sample k, 1 ≤ k < n
    return std::abs(time_s[k] - time_s[k - 1] - h) > tolerance;
  };
  const auto moving = [&](std::size_t k) {
    const double w = omega5[k];
    const int sign = (w > 0.0) - (w < 0.0);
    const int fast =
        static_cast<int>(std::isfinite(w)) & static_cast<int>(std::abs(w) >= min_speed);
    return fast != 0 ? sign : 0;
  };
  if (n < 2) {
    if (n == 1) motion[0] = static_cast<signed char>(moving(0));
    return n == 1 && motion[0] == 0 ? 1 : 0;
  }
  std::size_t still = 0;
  int m = moving(0);
  still += m == 0 ? 1 : 0;
  motion[0] = static_cast<signed char>(offStep(1) ? 0 : m);
  for (std::size_t k = 1; k + 1 < n; ++k) {
    m = moving(k);
    still += m == 0 ? 1 : 0;
    const int gap = static_cast<int>(offStep(k)) | static_cast<int>(offStep(k + 1));
    motion[k] = static_cast<signed char>(gap != 0 ? 0 : m);
  }
  m = moving(n - 1);
  still += m == 0 ? 1 : 0;
  motion[n - 1] = static_cast<signed char>(offStep(n - 1) ? 0 : m);
  return still;
}

/// The sums of supplyResistance's fit over k = 1 … n − 1, x_k = duty_{k−1}·i_k, y_k = V_S,k, the
/// pairs with a non-finite x or y left out: [count, Σx, Σy, Σx², Σxy]. Four partial sums each
/// (lane t takes k ≡ t + 1 mod 4), added (0 + 1) + (2 + 3), then the last samples in order: the
/// serial sums' five dependency chains a sample were most of computeSignals's instructions.
/// Compiled per clone with the same operations in the same order, so the sums are the same.
RAPID_SIMD_CLONES void supplySums(const double* __restrict duty, const double* __restrict current,
                                  const double* __restrict supply, std::size_t n,
                                  double* __restrict sums) {
  const Quad zero{}, one = zero + 1.0;
  Quad count{}, sx{}, sy{}, sxx{}, sxy{};
  std::size_t k = 1;
  for (; k + 4 <= n; k += 4) {
    Quad d, i, y;
    std::memcpy(&d, duty + k - 1, sizeof d);
    std::memcpy(&i, current + k, sizeof i);
    std::memcpy(&y, supply + k, sizeof y);
    Quad x = d * i;
    // x − x is 0 exactly for a finite x (NaN for ±∞ and NaN).
    const auto ok = ((x - x) == 0.0) & ((y - y) == 0.0);
    x = ok ? x : zero;
    y = ok ? y : zero;
    count += ok ? one : zero;
    sx += x;
    sy += y;
    sxx += x * x;
    sxy += x * y;
  }
  const auto total = [](const Quad& q) { return (q[0] + q[1]) + (q[2] + q[3]); };
  double s[5] = {total(count), total(sx), total(sy), total(sxx), total(sxy)};
  for (; k < n; ++k) {
    const double x = duty[k - 1] * current[k];
    const double y = supply[k];
    if (!std::isfinite(x) || !std::isfinite(y)) continue;
    s[0] += 1.0;
    s[1] += x;
    s[2] += y;
    s[3] += x * x;
    s[4] += x * y;
  }
  std::memcpy(sums, s, sizeof s);
}

/// R_S from the supply readings, V_S,k = V_0 − R_S·duty_{k−1}·i_k (least squares with an
/// intercept; 0 when the duty·current does not vary, e.g. a supply column held constant).
double supplyResistance(const FitInput& in) {
  double sums[5] = {};
  supplySums(in.duty.data(), in.current_a.data(), in.supply_v.data(), in.supply_v.size(), sums);
  const double n = sums[0], sx = sums[1], sy = sums[2], sxx = sums[3], sxy = sums[4];
  const double var = sxx - sx * sx / std::max(n, 1.0);
  if (!(var > 1e-12 * std::max(sxx, 1e-300))) return 0.0;
  return -(sxy - sx * sy / n) / var;
}

}  // namespace

Signals computeSignals(const FitInput& in, const FitOptions& options, const Corrections& fix,
                       FitWorkspace::Buffers& ws, std::optional<double> r_for_tau_e_ohm) {
  const std::size_t n = in.time_s.size();
  Signals sig;
  sig.h_s = 1.0 / in.sample_rate_hz;
  sig.tau_s =
      fix.current_filter_lag ? 1.0 / (2.0 * std::numbers::pi * options.current_filter_hz) : 0.0;
  sig.rad_per_count = in.units_per_count > 0.0 ? in.units_per_count
                                               : 2.0 * std::numbers::pi / (4.0 * in.encoder_cpr);
  sig.torque_only = options.torque_only;
  sig.sampled = options.sampledAt(in.sample_rate_hz);
  ws.theta.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    ws.theta[k] = static_cast<double>(in.encoder_counts[k]) * sig.rad_per_count;
  }
  ws.omega5.resize(n);
  fivePointDerivative(ws.theta, sig.h_s, ws.omega5);  // eq. 4.2
  sig.kernel = gaussianKernel(sig.sampled.window, sig.sampled.sigma);
  // The seed's dω/dt (eq. 4.2 on the Gaussian-smoothed ω, section 4.2.2), which only the
  // approximations without point speeds or without the interval balance use.
  if (!fix.point_speed || (!fix.interval_current && !fix.consistent_smoothing)) {
    ws.smoothed_omega5.resize(n);
    smoothCentered(ws.omega5, sig.kernel, ws.smoothed_omega5);
    ws.alpha.resize(n);
    fivePointDerivative(ws.smoothed_omega5, sig.h_s, ws.alpha);
  } else {
    ws.alpha.clear();
  }
  if (fix.point_speed) {
    ws.omega_point.resize(n);
    fourthOrderDerivative(ws.theta, sig.h_s, ws.omega_point);
  } else {
    ws.omega_point = ws.omega5;
  }
  const double min_speed = options.min_speed_counts_per_sample * sig.rad_per_count / sig.h_s;
  ws.motion.resize(n);
  sig.still =
      motionFlags(ws.omega5.data(), in.time_s.data(), n, min_speed, sig.h_s, ws.motion.data());
  // The lags and the sag are modelled with the exact (point-speed) regressors only, and matter
  // only with a voltage balance.
  if (!(fix.point_speed && fix.align_duty) || options.torque_only) return sig;
  sig.r_quick_ohm = quickResistance(in, sig, ws);
  if (fix.current_filter_lag && options.inductance_h && *options.inductance_h > 0.0) {
    const double r = r_for_tau_e_ohm ? *r_for_tau_e_ohm : sig.r_quick_ohm;
    if (std::isfinite(r) && r > 0.0) sig.tau_e_s = *options.inductance_h / r;
  }
  if (fix.supply_sag) sig.supply_r_ohm = supplyResistance(in);
  return sig;
}

// --- 2. Regressor signals -----------------------------------------------------------------------

bool correctsKinks(const Corrections& fix) {
  return fix.point_speed && fix.duty_step_kinks;
}

namespace {

// Five-point stencils on θ at k − 2 … k + 2: the 4th-order first derivative (ω), and the second,
// third and fourth derivatives (ω', ω'', ω''').
constexpr std::array<double, 5> kS4{1.0, -8.0, 0.0, 8.0, -1.0};      // / 12h
constexpr std::array<double, 5> kD2{-1.0, 16.0, -30.0, 16.0, -1.0};  // / 12h²
constexpr std::array<double, 5> kD3{-1.0, 2.0, 0.0, -2.0, 1.0};      // / 2h³
constexpr std::array<double, 5> kD4{1.0, -4.0, 6.0, -4.0, 1.0};      // / h⁴

/// The stencil of (H·ω)(t_k) ≈ ω − T1·ω' + T2·ω'' − T3·ω''' on θ, for the lag chain `lags`.
std::array<double, 5> laggedSpeedStencil(const LagChain& lags, double h) {
  const double t1 = lags.moment(1), t2 = lags.moment(2), t3 = lags.moment(3);
  std::array<double, 5> c{};
  for (std::size_t i = 0; i < 5; ++i) {
    c[i] = kS4[i] / (12.0 * h) - t1 * kD2[i] / (12.0 * h * h) + t2 * kD3[i] / (2.0 * h * h * h) -
           t3 * kD4[i] / (h * h * h * h);
  }
  return c;
}

/// ∫h_H(s)·(s mod h) ds = T1 − h·Σ_{m≥1} (1 − S(m·h)), S the lags' step response.
double sawtoothWeight(const LagChain& lags, double h) {
  double slowest = 0.0;
  for (double tau : lags.taus()) slowest = std::max(slowest, tau);
  const int count = 2 + static_cast<int>(std::ceil(40.0 * slowest / h));
  const std::vector<double> step = lags.polynomialResponse(0, h, count);
  double tail = 0.0;
  for (int m = 1; m < count; ++m) tail += 1.0 - step[static_cast<std::size_t>(m)];
  return lags.moment(1) - h * tail;
}

/// out[k] = Σ_i c[i]·x[k + i − 2] for k in [0, n) (x and out pointing at the first centre).
RAPID_SIMD_CLONES void fiveTapStencil(const std::array<double, 5>& c, const double* x,
                                      std::size_t n, double* out) {
  // Indexed from x − 2 (valid: two samples precede the first centre) so that no index is
  // k − 2 in unsigned arithmetic, which would wrap for k < 2 (pointer overflow, UB).
  const double* window = x - 2;
  for (std::size_t k = 0; k < n; ++k) {
    out[k] = c[0] * window[k] + c[1] * window[k + 1] + c[2] * window[k + 2] + c[3] * window[k + 3] +
             c[4] * window[k + 4];
  }
}

/// out[k] = w·x[k − shift] for k in [0, n): the first tap of a convolution (the sum starts
/// with it rather than with 0 + it: equal, but for the sign of a zero).
RAPID_SIMD_CLONES void firstTap(double w, const double* x, std::ptrdiff_t shift, std::size_t n,
                                double* out) {
  const double* src = x - shift;
  for (std::size_t k = 0; k < n; ++k) out[k] = w * src[k];
}

/// out[k] += w·x[k − shift] for k in [0, n): one tap of a convolution, over all samples at once
/// so that it vectorises (each output still sums its taps in the same order).
RAPID_SIMD_CLONES void addTap(double w, const double* x, std::ptrdiff_t shift, std::size_t n,
                              double* out) {
  const double* src = x - shift;
  for (std::size_t k = 0; k < n; ++k) out[k] += w * src[k];
}

/// The steps ΔV̄ with `reach` zeros on both sides (ws.dv), so that every tap of a kernel whose
/// shifts lie within ±(reach − 1) reads in bounds; the kernels of one trial share them.
struct PaddedSteps {
  const double* x = nullptr;  ///< ΔV̄_0
  std::size_t n = 0;
  std::ptrdiff_t reach = 0;
};
/// The reach PaddedSteps needs for the shifts lo … lo + size − 1 of a kernel of `size` taps.
std::ptrdiff_t stepsReach(int lo, std::size_t size) {
  const auto first = static_cast<std::ptrdiff_t>(lo);
  return std::max(std::abs(first), std::abs(first + static_cast<std::ptrdiff_t>(size) - 1)) + 1;
}

/// out[k] = Σ_t kernel[t]·dv[k − lo − t], dv taken as 0 outside [0, size); entries at either
/// end below `negligible` are skipped (most kernels are a few taps wide once the lags decayed).
void convolveSteps(const std::vector<double>& kernel, int lo, double negligible,
                   const PaddedSteps& dv, Vec& out) {
  std::ptrdiff_t first = 0, last = static_cast<std::ptrdiff_t>(kernel.size());
  while (first < last && std::abs(kernel[static_cast<std::size_t>(first)]) <= negligible) ++first;
  while (last > first && std::abs(kernel[static_cast<std::size_t>(last - 1)]) <= negligible) --last;
  if (first == last) {
    out.assign(dv.n, 0.0);
    return;
  }
  if (std::max(std::abs(lo + first), std::abs(lo + last - 1)) + 1 > dv.reach) {
    throw std::logic_error("convolveSteps: the steps are padded too little for the kernel");
  }
  out.resize(dv.n);
  firstTap(kernel[static_cast<std::size_t>(first)], dv.x, lo + first, dv.n, out.data());
  for (std::ptrdiff_t t = first + 1; t < last; ++t) {
    addTap(kernel[static_cast<std::size_t>(t)], dv.x, lo + t, dv.n, out.data());
  }
}

}  // namespace

KinkKernels kinkKernels(double h_s, double tau_e_s, double tau_f_s) {
  const LagChain electrical({tau_e_s});
  const LagChain full({tau_e_s, tau_f_s});
  // A step ΔV̄ at t_m makes the current rise as (ΔV̄/r)·(1 − e^{−t/τ_e}), so the speed responds
  // with κ·ΔV̄·G, G the unit ramp through the electrical lag, and the angle with κ·ΔV̄·Γ, Γ = ∫G.
  // Through the lags, (H·ω) sees κ·ΔV̄·(H_e²H_f ramp), (H_e·ω) κ·ΔV̄·(H_e² ramp).
  const double slowest = std::max(tau_e_s, tau_f_s);
  const int hi = 2 + static_cast<int>(std::ceil(40.0 * slowest / h_s));  // e^{−40}: negligible
  const int count = hi + 3;
  const std::vector<double> g = electrical.polynomialResponse(1, h_s, count);
  const std::vector<double> gamma = electrical.polynomialResponse(2, h_s, count);
  const std::vector<double> hg =
      LagChain({tau_e_s, tau_f_s, tau_e_s}).polynomialResponse(1, h_s, count);
  const std::vector<double> heg = LagChain({tau_e_s, tau_e_s}).polynomialResponse(1, h_s, count);
  std::array<double, 5> s4{};
  for (std::size_t i = 0; i < 5; ++i) s4[i] = kS4[i] / (12.0 * h_s);
  const std::array<double, 5> op_full = laggedSpeedStencil(full, h_s);
  const std::array<double, 5> op_electrical = laggedSpeedStencil(electrical, h_s);
  // Γ at offsets n − 2 … n + 2 from the step (zero before it).
  const auto onGamma = [&](const std::array<double, 5>& c, int n) {
    double sum = 0.0;
    for (int i = -2; i <= 2; ++i) {
      const int idx = n + i;
      if (idx > 0) sum += c[static_cast<std::size_t>(i + 2)] * gamma[static_cast<std::size_t>(idx)];
    }
    return sum;
  };
  KinkKernels kk;
  kk.lo = -1;
  double largest = 0.0;
  for (int n = kk.lo; n <= hi; ++n) {
    const auto at = [&](const std::vector<double>& f) {
      return n > 0 ? f[static_cast<std::size_t>(n)] : 0.0;
    };
    kk.e.push_back(onGamma(s4, n) - at(g));
    kk.cw.push_back(at(hg) - onGamma(op_full, n));
    kk.ce.push_back(at(heg) - onGamma(op_electrical, n));
    largest =
        std::max({largest, std::abs(kk.e.back()), std::abs(kk.cw.back()), std::abs(kk.ce.back())});
  }
  // Drop the tail below 1e-15 of the largest entry (the lags have decayed).
  while (kk.e.size() > 4 && std::max({std::abs(kk.e.back()), std::abs(kk.cw.back()),
                                      std::abs(kk.ce.back())}) < 1e-15 * largest) {
    kk.e.pop_back();
    kk.cw.pop_back();
    kk.ce.pop_back();
  }
  return kk;
}

void computeRegressorSignals(const FitInput& in, const Signals& sig, const Corrections& fix,
                             FitWorkspace::Buffers& ws) {
  // The corrections below depend on κ = k/(J_S·r), ρ = k/r and 1/r, which come from a pre-fit.
  // They enter every regressor linearly, and smoothing is linear, so each raw component is
  // smoothed once and a refinement pass is only a linear combination of the smoothed components.
  const std::size_t n = in.time_s.size();
  const double h = sig.h_s;
  const bool kinks = correctsKinks(fix);
  Vec& vbar = ws.vbar;
  vbar.resize(n);
  for (std::size_t j = 0; j + 1 < n; ++j) vbar[j] = in.duty[j] * in.supply_v[j + 1];
  if (n > 0) vbar.back() = kNaN;
  // The kink kernels fix how far the convolutions reach, so the steps are written straight into
  // their padded buffer (was: written, then copied into it).
  std::optional<KinkKernels> kk;
  if (kinks)
    kk = sig.torque_only ? kinkKernels(h, 0.0, 0.0) : kinkKernels(h, sig.tau_e_s, sig.tau_s);
  // ΔV̄_m = V̄_m − V̄_{m−1}, the step at t_m, at dv[dv_pad + m]; with kinks, 1 ≤ m < n − 1 below.
  Vec& dv = ws.dv;
  ws.dv_pad = kk ? static_cast<std::size_t>(stepsReach(kk->lo, kk->e.size())) : 0;
  const std::size_t pad = ws.dv_pad;
  if (kinks && n > 0) {
    dv.resize(n + 2 * pad);
    std::fill(dv.begin(), dv.begin() + static_cast<std::ptrdiff_t>(pad + 1), 0.0);
    std::fill(dv.end() - static_cast<std::ptrdiff_t>(pad + 1), dv.end(), 0.0);
  } else {
    dv.assign(n + 2 * pad, 0.0);
  }
  double* steps_at = dv.data() + pad;  // ΔV̄_0
  const PaddedSteps steps{steps_at, n, static_cast<std::ptrdiff_t>(pad)};
  if (sig.torque_only) {
    // A current drive: the current held over interval m is read at t_{m+1}; its steps put the
    // kinks in ω (acceleration step (k/J_S)·Δi). No voltage signals.
    if (kinks) {
      for (std::size_t m = 1; m + 1 < n; ++m) steps_at[m] = in.current_a[m + 1] - in.current_a[m];
    }
    for (Vec* v : {&ws.v_read, &ws.ve_read, &ws.q_mean, &ws.w_read1, &ws.he1}) v->assign(n, 0.0);
    ws.w_read0 = ws.omega_point;
    ws.he0.clear();  // no electrical lag: H_e·ω is ω_point itself
    ws.kink_e.assign(n, 0.0);
    if (kinks) convolveSteps(kk->e, kk->lo, 0.0, steps, ws.kink_e);
    return;
  }
  if (kinks) {
    for (std::size_t m = 1; m + 1 < n; ++m) steps_at[m] = vbar[m] - vbar[m - 1];
  }

  // What the current sample answers to: the held voltage through the lags.
  Vec& p = ws.v_read;
  Vec& pe = ws.ve_read;
  Vec& q = ws.q_mean;
  p.resize(n);
  if (!fix.align_duty) {
    // The plain pipeline pairs row k's sensors with the duty of the same row.
    for (std::size_t k = 0; k < n; ++k) p[k] = in.duty[k] * in.supply_v[k];
    pe = p;
    q = vbar;
  } else if (fix.point_speed) {
    LagChain({sig.tau_e_s, sig.tau_s}).staircase(vbar, h, p);
    p[0] = kNaN;  // no interval before the first sample
    if (sig.tau_e_s > 0.0) {
      pe.resize(n);
      q.resize(n);
      LagChain({sig.tau_e_s}).staircase(vbar, h, pe, q);
      pe[0] = kNaN;
    } else {
      // Without an electrical lag the chain is the identity: P^e_{j+1} = V̄_j and Q_j = V̄_j
      // (its last entry NaN as V̄'s), so both are left to V̄ itself (was: two copies of it).
      pe.clear();
      q.clear();
    }
  } else {
    if (n > 0) p[0] = kNaN;
    for (std::size_t k = 1; k < n; ++k) p[k] = vbar[k - 1];
    pe = p;
    q = vbar;
  }

  // The speeds the current sample and the interval-mean current answer to.
  Vec& w_read0 = ws.w_read0;
  Vec& w_read1 = ws.w_read1;
  Vec& he0 = ws.he0;
  Vec& he1 = ws.he1;
  Vec& kink_e = ws.kink_e;
  if (!fix.point_speed) {
    // Eq. 4.2 speeds: the first-order lag ω − τ·α with the smoothed acceleration, no kinks.
    w_read0.resize(n);
    for (std::size_t k = 0; k < n; ++k) w_read0[k] = ws.omega_point[k] - sig.tau_s * ws.alpha[k];
    w_read1.assign(n, 0.0);
    he0.clear();  // no electrical lag: H_e·ω is ω_point itself
    he1.assign(n, 0.0);
    kink_e.assign(n, 0.0);
    return;
  }
  const LagChain full({sig.tau_e_s, sig.tau_s});
  const LagChain electrical({sig.tau_e_s});
  const std::array<double, 5> op_full = laggedSpeedStencil(full, h);
  const std::array<double, 5> op_electrical = laggedSpeedStencil(electrical, h);
  const bool electrical_lag = sig.tau_e_s > 0.0;
  // NaN where the five-point stencils leave the samples (the first and last two), filled below.
  // Without an electrical lag H_e·ω = ω is the point speed itself (NaN at the same ends), so he0
  // is left empty and ω_point read in its place (was: a copy of it).
  w_read0.resize(n);
  if (electrical_lag) {
    he0.resize(n);
  } else {
    he0.clear();
  }
  for (Vec* v : {&w_read0, &he0}) {
    if (v->empty()) continue;
    if (n < 5) {
      std::fill(v->begin(), v->end(), kNaN);
    } else {
      std::fill(v->begin(), v->begin() + 2, kNaN);
      std::fill(v->end() - 2, v->end(), kNaN);
    }
  }
  // Supply sag: within each held interval the armature sees V̄ + duty²·R_S·(i_end − i(t)), with
  // i_end − i(t) ≈ i'·(time to the interval's end) and i' = −(k/r)·ω' while the duty is held. So
  // the sample answers to the speed W + duty²·(R_S/r)·c·ω', c = ∫h_H(s)·(s mod h) ds the lags'
  // weight of that saw-tooth (T1 for lags much shorter than h, h/2 for much longer ones).
  const bool sag =
      sig.supply_r_ohm != 0.0 && std::isfinite(sig.r_quick_ohm) && sig.r_quick_ohm > 0.0;
  const double sag_lag = sag ? sig.supply_r_ohm / sig.r_quick_ohm * sawtoothWeight(full, h) : 0.0;
  std::array<double, 5> d2{};
  for (std::size_t i = 0; i < 5; ++i) d2[i] = kD2[i] / (12.0 * h * h);
  if (n >= 5) {
    const std::size_t inner = n - 4;
    fiveTapStencil(op_full, ws.theta.data() + 2, inner, w_read0.data() + 2);
    if (electrical_lag) {  // else H_e·ω = ω, the point speed
      fiveTapStencil(op_electrical, ws.theta.data() + 2, inner, he0.data() + 2);
    }
    if (sag) {
      ws.scratch.resize(n);
      fiveTapStencil(d2, ws.theta.data() + 2, inner, ws.scratch.data() + 2);
      for (std::size_t k = 2; k + 2 < n; ++k) {
        w_read0[k] += in.duty[k - 1] * in.duty[k - 1] * sag_lag * ws.scratch[k];
      }
    }
  }
  if (kinks) {
    double largest = 0.0;
    for (const std::vector<double>* k : {&kk->e, &kk->cw, &kk->ce}) {
      for (double v : *k) largest = std::max(largest, std::abs(v));
    }
    const double negligible = 1e-10 * largest;  // far below any noise
    // The three kernels have the same taps: dv is padded once for all of them.
    convolveSteps(kk->e, kk->lo, negligible, steps, kink_e);
    convolveSteps(kk->cw, kk->lo, negligible, steps, w_read1);
    if (sig.tau_e_s > 0.0) {
      convolveSteps(kk->ce, kk->lo, negligible, steps, he1);
    } else {
      // Without an electrical lag, H_e·ω = ω: its kink part is the stencil's misreading undone.
      he1.resize(n);
      for (std::size_t k = 0; k < n; ++k) he1[k] = -kink_e[k];
    }
  } else {
    kink_e.assign(n, 0.0);
    w_read1.assign(n, 0.0);
    he1.assign(n, 0.0);
  }
}

// --- 3. Balances --------------------------------------------------------------------------------

namespace {

/// Eq. 4.2 speeds carry the stencil's implicit smoothing; with consistent smoothing the other
/// signals of a balance get it too (`companions` times) before the common Gaussian.
bool needsCompanion(const Corrections& fix) {
  return fix.consistent_smoothing && !fix.point_speed;
}
void companionPrep(const Corrections& fix, Vec& v, int companions, Vec& scratch) {
  if (needsCompanion(fix)) companionFilter(v, companions, scratch);
}

/// The window applied to the balances: the Gaussian with consistent smoothing, else none.
std::span<const double> balanceKernel(const Signals& sig, const Corrections& fix) {
  static const std::array<double, 1> no_smoothing{1.0};
  return fix.consistent_smoothing ? std::span<const double>(sig.kernel)
                                  : std::span<const double>(no_smoothing);
}

}  // namespace

std::size_t balanceRowStride(const Signals& sig, const Corrections& fix) {
  // Striding only makes sense on smoothed (oversampled) balances; unsmoothed rows are all kept.
  return fix.consistent_smoothing ? static_cast<std::size_t>(sig.sampled.stride) : 1;
}

BalanceComponents voltageBalance(const FitInput& in, const Signals& sig, const FitOptions& options,
                                 const Corrections& fix, FitWorkspace::Buffers& ws) {
  const std::size_t n = in.time_s.size();
  BalanceComponents volt;
  // ω5 carries the five-point stencil's implicit smoothing; V̄ and i get the same (companion)
  // when eq. 4.2 speeds are used, then the same Gaussian goes on all of them. Without the
  // companion (point speeds) the components are smoothed where they are, not copied first.
  std::span<const double> v = ws.v_read;
  std::span<const double> i = in.current_a;
  if (needsCompanion(fix)) {
    ws.v = ws.v_read;
    ws.i.assign(in.current_a.begin(), in.current_a.end());
    companionPrep(fix, ws.v, 1, ws.scratch);
    companionPrep(fix, ws.i, 1, ws.scratch);
    v = ws.v;
    i = ws.i;
  }
  const std::size_t g_half = sig.kernel.size() / 2;
  const std::size_t guard = fix.reversal_guard ? (fix.consistent_smoothing ? g_half + 2 : 2) : 0;
  const std::array<std::span<const double>, 4> raw{v, i, ws.w_read0, ws.w_read1};
  volt.eligible = smoothAtUsableRows(raw, balanceKernel(sig, fix), ws.motion, guard,
                                     balanceRowStride(sig, fix), false, ws, ws.volt_rows);
  volt.rows = ws.volt_rows.size();
  if (volt.eligible < kMinRowsPerEquation || volt.rows < kMinRowsPerEquation / 8) {
    throw IdentificationRefused(
        "too few moving samples: " + std::to_string(volt.eligible) + " of " + std::to_string(n) +
        " usable (need " + std::to_string(kMinRowsPerEquation) +
        "); was the motor running? (threshold " +
        base::shortestDecimal(options.min_speed_counts_per_sample) + " counts/sample)");
  }
  keepComponents(ws, volt.rows, ws.kept_voltage);
  volt.r = reduceComponents(ws, volt.rows);
  return volt;
}

namespace {

/// motion[j] = sample_motion[j] where samples j and j + 1 move the same way, else 0 (the last
/// sample has no interval: 0).
RAPID_SIMD_CLONES void intervalMotion(const signed char* __restrict sample_motion, std::size_t n,
                                      signed char* __restrict motion) {
  for (std::size_t j = 0; j + 1 < n; ++j) {
    const signed char m = sample_motion[j];
    motion[j] = ((m != 0) & (m == sample_motion[j + 1])) ? m : static_cast<signed char>(0);
  }
  if (n > 0) motion[n - 1] = 0;
}

/// What the interval components of the torque balance are computed from (torqueBalance).
struct IntervalSignals {
  const double *theta, *omega_point, *kink_e, *current, *duty;
  const double *he0, *he1, *w_read0, *w_read1, *q_mean, *v_read;
  const double* ve_next;   ///< P^e_{j+1} at index j
  double h = 0.0;          ///< sample period
  double lag = 0.0;        ///< τ_e/h
  double sag_ratio = 0.0;  ///< R_S/r
};
struct IntervalFlags {
  bool kinks = false, lag = false, sag = false, torque_only = false;
};
constexpr std::array<double, 4> kZeros{};

[[gnu::always_inline]] inline void loadLanes(const double* p, double& v) {
  v = *p;
}
[[gnu::always_inline]] inline void loadLanes(const double* p, Quad& v) {
  std::memcpy(&v, p, sizeof v);
}
/// base::signOf, per lane (a vector comparison gives −1 where true).
[[gnu::always_inline]] inline void signLanes(const double& v, double& sign) {
  sign = base::signOf(v);
}
[[gnu::always_inline]] inline void signLanes(const Quad& v, Quad& sign) {
  const Quad zero{}, one = zero + 1.0;
  sign = (v > 0.0 ? one : zero) - (v < 0.0 ? one : zero);  // +0 for ±0 and NaN, as signOf
}

/// The components of interval j (… j + 3 for a Quad) in TorqueComponent order [I0, I1, I2, A0,
/// A1, B, S, QP]: one formula for the scalar and the vector loop, so that both perform the same
/// IEEE operations in the same order.
template <typename V>
[[gnu::always_inline]] inline void intervalLanes(const IntervalSignals& in, std::size_t j,
                                                 const IntervalFlags& f, V (&c)[8]) {
  V zero;
  loadLanes(kZeros.data(), zero);
  // Each signal at the interval's start (…0, sample j) and end (…1, sample j + 1).
  V theta0, theta1, omega0, omega1, current0, current1;
  loadLanes(in.theta + j, theta0);
  loadLanes(in.theta + j + 1, theta1);
  loadLanes(in.omega_point + j, omega0);
  loadLanes(in.omega_point + j + 1, omega1);
  loadLanes(in.current + j, current0);
  loadLanes(in.current + j + 1, current1);
  const V mean_speed = (theta1 - theta0) / in.h;
  c[kB] = mean_speed;
  c[kA0] = (omega1 - omega0) / in.h;
  c[kA1] = zero;
  if (f.kinks) {
    V kink0, kink1;
    loadLanes(in.kink_e + j, kink0);
    loadLanes(in.kink_e + j + 1, kink1);
    c[kA1] = -(kink1 - kink0) / in.h;
  }
  c[kI0] = current1;
  V he0_start, he0_end, he1_start, he1_end;
  loadLanes(in.he0 + j, he0_start);
  loadLanes(in.he0 + j + 1, he0_end);
  loadLanes(in.he1 + j, he1_start);
  loadLanes(in.he1 + j + 1, he1_end);
  V m0 = mean_speed, m1 = zero;
  if (f.lag) {
    m0 -= in.lag * (he0_end - he0_start);
    m1 = -in.lag * (he1_end - he1_start);
  }
  // With supply sag the interval's circuit resistance is r + duty²·R_S: the current's
  // deviation within the interval from its end value, ī_e − i_e(t_{j+1}) = (Q_j − P^e_{j+1})/r
  // + ρ·((H_e·ω)_{j+1} − M_j), shrinks by f = r/(r + duty²·R_S); the sensor's lag behind
  // i_e(t_{j+1}) does not.
  V shrink = zero;
  if (f.sag) {
    V duty;
    loadLanes(in.duty + j, duty);
    shrink = 1.0 - 1.0 / (1.0 + duty * duty * in.sag_ratio);
  }
  V w0_end, w1_end;
  loadLanes(in.w_read0 + j + 1, w0_end);
  loadLanes(in.w_read1 + j + 1, w1_end);
  c[kI1] = w0_end - m0 - (shrink != 0.0 ? shrink * (he0_end - m0) : zero);
  c[kI2] = w1_end - m1 - (shrink != 0.0 ? shrink * (he1_end - m1) : zero);
  if (f.torque_only) {
    c[kQP] = current1 - current0;
  } else {
    V q, p_end, pe_end;
    loadLanes(in.q_mean + j, q);
    loadLanes(in.v_read + j + 1, p_end);
    loadLanes(in.ve_next + j, pe_end);
    c[kQP] = q - p_end - (shrink != 0.0 ? shrink * (q - pe_end) : zero);
  }
  signLanes(mean_speed, c[kS]);
}

/// The components of each interval j < n − 1, eight lanes per sample into `x` (the layout
/// smoothAtUsableRows reads), and has_nan[j] = 1 where any lane is NaN. The last sample has no
/// interval (NaN where a value would be needed, 0 elsewhere). Four intervals at a time, each
/// lane a vector over them, transposed into the layout: scalar, with the lanes of one sample
/// side by side, this loop took a fifth of identifyMotor's instructions.
RAPID_SIMD_CLONES void intervalComponents(const IntervalSignals& signals,
                                          const IntervalFlags& flags, std::size_t n, double* x,
                                          unsigned char* has_nan) {
  // Local copies: has_nan's byte stores may alias anything, which would reload every pointer
  // and flag in every iteration.
  const IntervalSignals in = signals;
  const IntervalFlags f = flags;
  const auto storeRow = [&](std::size_t j, const double(&c)[8]) {
    double probe = 0.0;
    for (std::size_t lane = 0; lane < 8; ++lane) {
      x[8 * j + lane] = c[lane];
      probe += c[lane];  // NaN if any lane is NaN, as interleave() flags it
    }
    has_nan[j] = std::isnan(probe) ? 1 : 0;
  };
  const std::size_t intervals = n > 0 ? n - 1 : 0;
  std::size_t j = 0;
  for (; j + 4 <= intervals; j += 4) {
    Quad c[8];
    intervalLanes(in, j, f, c);
    Quad probe{};
    for (const Quad& lane : c) probe += lane;  // the scalar probe's sums, lane by lane
    // Lanes 0-3 and 4-7 of samples j … j + 3: two 4 × 4 transposes.
    storeTransposed(c, x + 8 * j, 8);
    storeTransposed(c + 4, x + 8 * j + 4, 8);
    for (std::size_t t = 0; t < 4; ++t) has_nan[j + t] = std::isnan(probe[t]) ? 1 : 0;
  }
  for (; j < intervals; ++j) {
    double c[8];
    intervalLanes(in, j, f, c);
    storeRow(j, c);
  }
  if (n > 0) storeRow(n - 1, {kNaN, 0.0, 0.0, kNaN, 0.0, kNaN, kNaN, 0.0});
}

}  // namespace

BalanceComponents torqueBalance(const FitInput& in, const Signals& sig, const FitOptions& options,
                                const Corrections& fix, FitWorkspace::Buffers& ws) {
  const std::size_t n = in.time_s.size();
  const double h = sig.h_s;
  const bool kinks = correctsKinks(fix);
  BalanceComponents tq;
  Vec& i0 = ws.i0;
  Vec& i1 = ws.i1;
  Vec& i2 = ws.i2;
  Vec& a0 = ws.a0;
  Vec& a1 = ws.a1;
  Vec& b = ws.b;
  Vec& s = ws.s;
  Vec& qp = ws.qp;
  std::vector<signed char>& motion = ws.torque_motion;
  motion.resize(n);
  const std::size_t g_half = sig.kernel.size() / 2;
  const std::size_t guard = fix.reversal_guard ? (fix.consistent_smoothing ? g_half + 3 : 3) : 0;
  const std::span<const double> kernel = balanceKernel(sig, fix);
  const std::size_t stride = balanceRowStride(sig, fix);
  if (fix.interval_current) {
    // Integrate eq. 2.10 over the hold interval [t_j, t_{j+1}]: J_S·(ω_{j+1} − ω_j)/h =
    // k·ī_j − b·ω̄_j − c_S·sgn, where ω̄_j = (θ_{j+1} − θ_j)/h exactly. The current is read once
    // per interval, at its end, through the lags: ī_j = y_{j+1} + (Q_j − P_{j+1})/r +
    // ρ·(W_{j+1} − M_j), M_j = ω̄_j − (τ_e/h)·((H_e·ω)_{j+1} − (H_e·ω)_j) the interval mean of the
    // speed through the electrical lag (exact, from τ_e·z' + z = ω).
    IntervalSignals iv;
    iv.theta = ws.theta.data();
    iv.omega_point = ws.omega_point.data();
    iv.kink_e = ws.kink_e.data();
    iv.current = in.current_a.data();
    iv.duty = in.duty.data();
    // Without an electrical lag (τ_e = 0) H_e·ω is ω_point, P^e_{j+1} = V̄_j and Q_j = V̄_j
    // (computeRegressorSignals leaves those buffers empty then).
    const bool electrical_lag = sig.tau_e_s > 0.0 && !sig.torque_only;
    iv.he0 = electrical_lag ? ws.he0.data() : ws.omega_point.data();
    iv.he1 = ws.he1.data();
    iv.w_read0 = ws.w_read0.data();
    iv.w_read1 = ws.w_read1.data();
    const bool identity_chain =
        fix.align_duty && fix.point_speed && !sig.torque_only && !electrical_lag;
    iv.q_mean = identity_chain ? ws.vbar.data() : ws.q_mean.data();
    iv.v_read = ws.v_read.data();
    iv.ve_next = identity_chain ? ws.vbar.data() : ws.ve_read.data() + 1;
    iv.h = h;
    iv.lag = sig.tau_e_s / h;
    const bool sag =
        sig.supply_r_ohm != 0.0 && std::isfinite(sig.r_quick_ohm) && sig.r_quick_ohm > 0.0;
    iv.sag_ratio = sag ? sig.supply_r_ohm / sig.r_quick_ohm : 0.0;
    intervalMotion(ws.motion.data(), n, motion.data());
    // The components straight into the layout smoothAtUsableRows interleaves them into (one
    // pass over the samples), by a loop compiled for the corrections in force.
    ws.interleaved.resize(n * 8);
    ws.has_nan.resize(n);
    intervalComponents(iv, IntervalFlags{kinks, iv.lag > 0.0, sag, sig.torque_only}, n,
                       ws.interleaved.data(), ws.has_nan.data());
    if (!needsCompanion(fix)) {
      tq.eligible = smoothInterleavedAtUsableRows(8, kernel, motion, guard, stride,
                                                  options.fit_offset, ws, ws.torque_rows);
    } else {
      for (Vec* v : {&i0, &i1, &i2, &a0, &a1, &b, &s, &qp}) v->resize(n);
      const std::array<Vec*, 8> lanes{&i0, &i1, &i2, &a0, &a1, &b, &s, &qp};
      const double* x = ws.interleaved.data();
      for (std::size_t j = 0; j < n; ++j) {
        for (std::size_t lane = 0; lane < 8; ++lane) (*lanes[lane])[j] = x[8 * j + lane];
      }
      // acc carries the stencil smoothing of ω5 at both ends (eq. 4.2 speeds): the others get
      // it.
      companionPrep(fix, i0, 1, ws.scratch);
      companionPrep(fix, i1, 1, ws.scratch);
      if (kinks) companionPrep(fix, i2, 1, ws.scratch);
      companionPrep(fix, b, 1, ws.scratch);
      companionPrep(fix, s, 1, ws.scratch);
      companionPrep(fix, qp, 1, ws.scratch);
    }
  } else {
    motion = ws.motion;
    for (Vec* v : {&i0, &a0, &b, &s}) v->assign(n, kNaN);
    for (Vec* v : {&i1, &i2, &a1, &qp}) v->assign(n, 0.0);
    for (std::size_t k = 0; k < n; ++k) {
      i0[k] = in.current_a[k];
      b[k] = ws.omega5[k];
      s[k] = static_cast<double>(ws.motion[k]);
    }
    if (fix.consistent_smoothing) {
      // dω/dt = D5·G·D5·θ = G·(D5·ω5): hand the Gaussian the raw D5·ω5, and give i and sgn ω
      // the stencil smoothing twice and ω once more (it carries one).
      fivePointDerivative(ws.omega5, h, a0);
      companionFilter(i0, 2, ws.scratch);
      companionFilter(s, 2, ws.scratch);
      companionFilter(b, 1, ws.scratch);
    } else {
      a0 = ws.alpha;  // the seed's dω/dt: eq. 4.2 on the Gaussian-smoothed ω
    }
  }
  if (!fix.interval_current || needsCompanion(fix)) {
    const std::array<std::span<const double>, 8> raw{i0, i1, i2, a0, a1, b, s, qp};
    tq.eligible = smoothAtUsableRows(raw, kernel, motion, guard, stride, options.fit_offset, ws,
                                     ws.torque_rows);
  }
  tq.rows = ws.torque_rows.size();
  if (tq.eligible < kMinRowsPerEquation || tq.rows < kMinRowsPerEquation / 8) {
    throw IdentificationRefused("too few usable samples for the torque balance: " +
                                std::to_string(tq.eligible) + " of " + std::to_string(n));
  }
  keepComponents(ws, tq.rows, ws.kept_torque);
  tq.r = reduceComponents(ws, tq.rows);
  return tq;
}

// --- 4. Assembly and refinement -----------------------------------------------------------------

namespace {
// Component coefficients of each column of A (Mix) and of the right-hand side (Coeffs); at most
// 9 components and 6 unknowns, so they live on the stack.
using Coeffs = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 9, 1>;
using Mix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 9, 6>;

/// The interval-mean current ī = I0 + ρ·I1 + ρκ·I2 + QP/r as torque-component coefficients.
Coeffs intervalCurrent(Eigen::Index components, const Refinement& c) {
  Coeffs current = Coeffs::Zero(components);
  current(kI0) = 1.0;
  current(kI1) = c.rho;
  current(kI2) = c.rho * c.kappa;
  current(kQP) = c.inv_r - c.current_lag;
  return current;
}

/// The speed through the lags W0 + κ·W1 as voltage-component coefficients.
Coeffs laggedSpeed(Eigen::Index components, const Refinement& c) {
  Coeffs w = Coeffs::Zero(components);
  w(kW0) = 1.0;
  w(kW1) = c.kappa;
  return w;
}
}  // namespace

StackedSystem::StackedSystem(const BalanceComponents& voltage, const BalanceComponents& torque,
                             const Layout& layout, double k_known)
    : volt_r_(voltage.r),
      tq_r_(torque.r),
      lay_(layout),
      k_known_(layout.k_given ? k_known : 0.0),
      m_volt_(static_cast<Eigen::Index>(voltage.rows)),
      m_tq_(static_cast<Eigen::Index>(torque.rows)) {}

Rows StackedSystem::voltageRows(const Refinement& c, double weight) const {
  const Eigen::Index nc = volt_r_.cols();
  Mix mix = Mix::Zero(nc, lay_.count);
  Coeffs rhs = Coeffs::Zero(nc);
  const Coeffs w = laggedSpeed(nc, c);
  mix(kY, lay_.r) = 1.0;
  rhs(kP) = 1.0;
  if (lay_.k_given) {
    rhs -= k_known_ * w;
  } else {
    mix.col(lay_.k) = w;
  }
  return Rows{weight * volt_r_ * mix, weight * volt_r_ * rhs};
}

Rows StackedSystem::voltageCurrentRows(const Refinement& c) const {
  const Eigen::Index nc = volt_r_.cols();
  const Coeffs w = laggedSpeed(nc, c);
  Mix mix = Mix::Zero(nc, lay_.k_given ? 1 : 2);
  Coeffs rhs = Coeffs::Zero(nc);
  rhs(kY) = 1.0;
  mix(kP, 0) = 1.0;
  if (lay_.k_given) {
    mix.col(0) -= k_known_ * w;  // Y = (1/r)·(P − k·W)
  } else {
    mix.col(1) = -w;
  }
  return Rows{volt_r_ * mix, volt_r_ * rhs};
}

Rows StackedSystem::torqueRows(const Refinement& c, double weight) const {
  const Eigen::Index nc = tq_r_.cols();
  Mix mix = Mix::Zero(nc, lay_.count);
  Coeffs rhs = Coeffs::Zero(nc);
  const Coeffs current = intervalCurrent(nc, c);
  if (lay_.k_given) {
    rhs = k_known_ * current;
  } else {
    mix.col(lay_.k) = -current;
  }
  mix(kA0, lay_.js) = 1.0;
  mix(kA1, lay_.js) = c.kappa;
  mix(kB, lay_.b) = 1.0;
  mix(kS, lay_.cs) = 1.0;
  if (lay_.offset) mix(kOne, lay_.off) = -1.0;
  return Rows{weight * tq_r_ * mix, weight * tq_r_ * rhs};
}

void StackedSystem::voltageSides(const Refinement& c, const Eigen::VectorXd& x,
                                 std::vector<double>& measured,
                                 std::vector<double>& estimated) const {
  // The residual of the rows the fit solved, split into its two sides: e = P − model.
  const Rows rows = voltageRows(c, 1.0);
  const Eigen::VectorXd e = rows.rhs - rows.a * x;
  const Eigen::VectorXd p = volt_r_.col(kP);
  measured.assign(p.data(), p.data() + p.size());
  estimated.resize(measured.size());
  for (Eigen::Index i = 0; i < p.size(); ++i) estimated[i] = p(i) - e(i);
}

void StackedSystem::torqueSides(const Refinement& c, const Eigen::VectorXd& x,
                                std::vector<double>& measured,
                                std::vector<double>& estimated) const {
  // e = k·ī − (J_S·α + b·ω̄ + c_S·s − τ_0) whether k is fitted (rhs 0) or given (rhs k·ī).
  const Rows rows = torqueRows(c, 1.0);
  const Eigen::VectorXd e = rows.rhs - rows.a * x;
  const double k = lay_.k_given ? k_known_ : x(lay_.k);
  const Eigen::VectorXd electrical = k * (tq_r_ * intervalCurrent(tq_r_.cols(), c));
  measured.assign(electrical.data(), electrical.data() + electrical.size());
  estimated.resize(measured.size());
  for (Eigen::Index i = 0; i < electrical.size(); ++i) estimated[i] = electrical(i) - e(i);
}

Rows StackedSystem::torqueCurrentRows(const Refinement& c) const {
  const Eigen::Index nc = tq_r_.cols();
  const Eigen::Index columns = (lay_.offset ? 4 : 3) + (lay_.torque_only ? 1 : 0);
  Mix mix = Mix::Zero(nc, columns);
  mix(kA0, 0) = 1.0;
  mix(kA1, 0) = c.kappa;
  mix(kB, 1) = 1.0;
  mix(kS, 2) = 1.0;
  if (lay_.offset) mix(kOne, 3) = -1.0;
  Refinement fixed = c;
  if (lay_.torque_only) {
    mix(kQP, columns - 1) = 1.0;  // λ is estimated here, not carried over
    fixed.current_lag = 0.0;
  }
  return Rows{tq_r_ * mix, tq_r_ * intervalCurrent(nc, fixed)};
}

PhysicalEstimate physicalEstimate(const StackedSolution& solution, const StackedSystem& system) {
  if (solution.estimator == Estimator::kStacked) {
    return PhysicalEstimate{solution.fit.x, solution.fit.covariance};
  }
  // θ = [1/r, (k/r), J_S/k, b/k, c_S/k, (τ_0/k)] → [r, (k), J_S, b, c_S, (τ_0)]:
  // r = 1/a, k = β/a (or given), each torque parameter = k·u (delta method for the covariance;
  // the two stages' estimates are taken as independent).
  const Layout& lay = system.layout();
  const LeastSquaresResult& v = solution.voltage_fit;
  const LeastSquaresResult& t = solution.torque_fit;
  if (lay.torque_only) {
    // Each torque parameter = k·u with k given; λ (the last) as it is.
    const double k = system.kKnown();
    Eigen::VectorXd scale = Eigen::VectorXd::Constant(t.x.size(), k);
    scale(lay.lag) = 1.0;
    return PhysicalEstimate{scale.asDiagonal() * t.x,
                            scale.asDiagonal() * t.covariance * scale.asDiagonal()};
  }
  const Eigen::Index nv = v.x.size();
  const Eigen::Index nt = t.x.size();
  Eigen::MatrixXd cov_theta = Eigen::MatrixXd::Zero(nv + nt, nv + nt);
  cov_theta.topLeftCorner(nv, nv) = v.covariance;
  cov_theta.bottomRightCorner(nt, nt) = t.covariance;
  const double a = v.x(0);
  const double beta = lay.k_given ? system.kKnown() * a : v.x(1);
  const double k = beta / a;
  PhysicalEstimate e;
  e.x = Eigen::VectorXd::Zero(lay.count);
  Eigen::MatrixXd jac = Eigen::MatrixXd::Zero(lay.count, nv + nt);
  e.x(lay.r) = 1.0 / a;
  jac(lay.r, 0) = -1.0 / (a * a);
  if (!lay.k_given) {
    e.x(lay.k) = k;
    jac(lay.k, 0) = -beta / (a * a);
    jac(lay.k, 1) = 1.0 / a;
  }
  std::vector<int> torque_positions{lay.js, lay.b, lay.cs};
  if (lay.offset) torque_positions.push_back(lay.off);
  for (Eigen::Index i = 0; i < nt; ++i) {
    const int pos = torque_positions[static_cast<std::size_t>(i)];
    const double u = t.x(i);
    e.x(pos) = k * u;
    jac(pos, nv + i) = k;
    if (!lay.k_given) {
      jac(pos, 0) = -beta * u / (a * a);
      jac(pos, 1) = u / a;
    }
  }
  e.covariance = jac * cov_theta * jac.transpose();
  return e;
}

namespace {

StackedSolution solveStackedAndRefine(const StackedSystem& system, const Corrections& fix) {
  const Layout& lay = system.layout();
  const double k_known = system.kKnown();
  const Eigen::Index m_volt = system.voltageObservations();
  const Eigen::Index m_tq = system.torqueObservations();
  const bool kinks = correctsKinks(fix);
  StackedSolution sol;
  sol.estimator = Estimator::kStacked;

  // Pre-fit of the voltage balance alone: k, r (hence ρ and 1/r) and the voltage residual scale.
  double k_pre = k_known;
  double sigma_v = 1.0;
  {
    const Rows vr = system.voltageRows(sol.refinement, 1.0);
    std::vector<Eigen::Index> cols{lay.r};
    if (!lay.k_given) cols.push_back(lay.k);
    const LeastSquaresResult pre = solveLeastSquares(vr.a(Eigen::all, cols), vr.rhs, m_volt);
    if (!lay.k_given) k_pre = pre.x(1);
    if (fix.interval_current && pre.x(0) > 0.0) {
      sol.refinement.rho = k_pre / pre.x(0);
      sol.refinement.inv_r = 1.0 / pre.x(0);
    }
    sigma_v = std::sqrt(pre.rss / static_cast<double>(m_volt - pre.x.size()));
  }

  if (fix.weight_balances) {
    // Torque residual scale from a fit with the pre-fit k held: the torque balance alone is
    // homogeneous in [k, J_S, b, c_S] and cannot fix the scale.
    const Rows tr = system.torqueRows(sol.refinement, 1.0);
    std::vector<Eigen::Index> cols{lay.js, lay.b, lay.cs};
    if (lay.offset) cols.push_back(lay.off);
    const Eigen::VectorXd rhs = lay.k_given ? tr.rhs : Eigen::VectorXd(-k_pre * tr.a.col(lay.k));
    const LeastSquaresResult tpre = solveLeastSquares(tr.a(Eigen::all, cols), rhs, m_tq);
    const double sigma_t = std::sqrt(tpre.rss / static_cast<double>(m_tq - tpre.x.size()));
    sol.weight_v = sigma_v > 0.0 ? 1.0 / sigma_v : 1.0;
    sol.weight_t = sigma_t > 0.0 ? 1.0 / sigma_t : 1.0;
  }

  const auto solveStacked = [&]() {
    const Rows vr = system.voltageRows(sol.refinement, sol.weight_v);
    const Rows tr = system.torqueRows(sol.refinement, sol.weight_t);
    Eigen::MatrixXd a(vr.a.rows() + tr.a.rows(), lay.count);
    a << vr.a, tr.a;
    Eigen::VectorXd b(vr.rhs.size() + tr.rhs.size());
    b << vr.rhs, tr.rhs;
    sol.fit = solveLeastSquares(a, b, m_volt + m_tq);
  };
  solveStacked();
  // Refinements with the stacked k/r, 1/r (interval current) and κ = k/(J_S·r) (duty-step
  // kinks); the corrections are small, so two passes settle them far below the noise.
  const bool refine = fix.interval_current || kinks;
  for (int pass = 0; refine && pass < 2; ++pass) {
    const double r_fit = sol.fit.x(lay.r);
    const double k_fit = lay.k_given ? k_known : sol.fit.x(lay.k);
    const double j_fit = sol.fit.x(lay.js);
    if (!(r_fit > 0.0) || !(j_fit > 0.0)) break;
    if (fix.interval_current) {
      sol.refinement.rho = k_fit / r_fit;
      sol.refinement.inv_r = 1.0 / r_fit;
    }
    if (kinks) sol.refinement.kappa = k_fit / (j_fit * r_fit);
    solveStacked();
  }
  sol.condition_number = sol.fit.condition_number;
  return sol;
}

StackedSolution solveCurrentOutputAndRefine(const StackedSystem& system, const Corrections& fix) {
  const Layout& lay = system.layout();
  const bool kinks = correctsKinks(fix);
  StackedSolution sol;
  sol.estimator = Estimator::kCurrentOutput;
  if (lay.torque_only) {
    // The torque stage alone; the kinks come from the current steps, κ = k/J_S = 1/(J_S/k).
    for (int pass = 0; pass < 3; ++pass) {
      if (pass > 0 && kinks) {
        const double js_over_k = sol.torque_fit.x(0);
        if (!(js_over_k > 0.0)) break;
        sol.refinement.kappa = 1.0 / js_over_k;
      }
      const Rows tr = system.torqueCurrentRows(sol.refinement);
      sol.torque_fit = solveLeastSquares(tr.a, tr.rhs, system.torqueObservations());
      sol.refinement.current_lag = sol.torque_fit.x(lay.lag);
    }
    sol.condition_number = sol.torque_fit.condition_number;
    return sol;
  }
  // Three passes, as the stacked estimator's pre-fit and two refinements: κ from the pass
  // before, ρ and 1/r from this pass's voltage stage.
  for (int pass = 0; pass < 3; ++pass) {
    if (pass > 0 && kinks) {
      const double a = sol.voltage_fit.x(0);
      const double k = lay.k_given ? system.kKnown() : sol.voltage_fit.x(1) / a;
      const double js = k * sol.torque_fit.x(0);
      if (!(a > 0.0) || !(js > 0.0)) break;
      sol.refinement.kappa = k * a / js;
    }
    const Rows vr = system.voltageCurrentRows(sol.refinement);
    sol.voltage_fit = solveLeastSquares(vr.a, vr.rhs, system.voltageObservations());
    const double a = sol.voltage_fit.x(0);
    if (fix.interval_current && a > 0.0) {
      const double k = lay.k_given ? system.kKnown() : sol.voltage_fit.x(1) / a;
      sol.refinement.rho = k * a;
      sol.refinement.inv_r = a;
    }
    const Rows tr = system.torqueCurrentRows(sol.refinement);
    sol.torque_fit = solveLeastSquares(tr.a, tr.rhs, system.torqueObservations());
  }
  sol.condition_number =
      std::max(sol.voltage_fit.condition_number, sol.torque_fit.condition_number);
  return sol;
}

}  // namespace

StackedSolution solveAndRefine(const StackedSystem& system, const Corrections& fix) {
  return fix.current_as_output || system.layout().torque_only
             ? solveCurrentOutputAndRefine(system, fix)
             : solveStackedAndRefine(system, fix);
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

namespace {

/// What the trial cannot support well, each with its reason (docs/identification.md, "Any
/// bench"): the numbers are still reported.
/// "J_S = -0.00049 ± 0.0013": an estimate as the refusals quote it.
std::string quoted(const char* name, const ParameterEstimate& e) {
  return std::string(name) + " = " + base::shortestDecimal(e.value) + " ± " +
         base::shortestDecimal(e.se);
}

/// Refuses what the data cannot support (issue 17): a model with a non-positive inertia or
/// viscous friction, a Coulomb friction negative beyond its 95 % interval, a parameter whose
/// standard error exceeds its magnitude (the data does not even fix its sign), or fewer regression
/// rows than kMinRowsPerParameter per fitted parameter. A Coulomb friction within its
/// uncertainty of zero is physical (a nearly frictionless axis) and is not refused.
void requireSupported(const FitReport& report, const Layout& lay) {
  const auto parameters = static_cast<std::size_t>(lay.count);
  if (report.n_rows < kMinRowsPerParameter * parameters) {
    throw IdentificationRefused(
        "too few moving samples for " + std::to_string(parameters) +
        " parameters: " + std::to_string(report.n_used) + " of " + std::to_string(report.n_total) +
        " samples usable, " + std::to_string(report.n_rows) + " regression rows (need " +
        std::to_string(kMinRowsPerParameter * parameters) +
        "); record a longer sweep (a trial cut short by an abort rarely holds enough)");
  }
  if (!(report.js_kgm2.value > 0.0)) {
    throw IdentificationRefused(quoted("identified J_S", report.js_kgm2) +
                                " is not positive: an inertia cannot be; the trial does not "
                                "excite the acceleration enough (too short, or the motor barely "
                                "moved)");
  }
  if (!(report.b_nm_s.value > 0.0)) {
    throw IdentificationRefused(quoted("identified b", report.b_nm_s) +
                                " is not positive: viscous friction cannot be; the trial does "
                                "not span enough speeds to separate b from c_S");
  }
  if (report.cs_nm.ci95High() < 0.0) {
    throw IdentificationRefused(quoted("identified c_S", report.cs_nm) +
                                " is negative beyond its 95 % interval: Coulomb friction cannot "
                                "be; check the current sensor's offset");
  }
  struct Named {
    const char* name;
    const ParameterEstimate* e;
  };
  const Named sign_fixed[] = {{"r", &report.r_ohm},
                              {"k", &report.k_nm_per_a},
                              {"J_S", &report.js_kgm2},
                              {"b", &report.b_nm_s}};
  for (const Named& p : sign_fixed) {
    if (!std::isfinite(p.e->value)) continue;  // not identified (r of a torque-only fit)
    if (p.e->se > std::abs(p.e->value)) {
      throw IdentificationRefused(
          quoted(p.name, *p.e) +
          ": the standard error exceeds the estimate, so the data does not even fix its sign; "
          "record a longer sweep, or one with more current and speed");
    }
  }
}

void addWarnings(FitReport& report, const FitOptions& options, const Corrections& fix) {
  char buf[256];
  if (!report.torque_only && fix.current_filter_lag && fix.point_speed && !options.inductance_h) {
    // An unmodelled lag τ between voltage and current trades against the resistance:
    // δr ≈ −k²·τ/J_S (docs/identification.md, "The electrical time constant").
    const double k = report.k_nm_per_a.value;
    const double per_100us = 100.0 * k * k * 1e-4 / (report.js_kgm2.value * report.r_ohm.value);
    std::snprintf(buf, sizeof buf,
                  "armature inductance not given: L/r is taken as 0; each 0.1 ms of L/r would "
                  "lower r by about %.2g %% (give the motor's inductance)",
                  per_100us);
    report.warnings.emplace_back(buf);
  }
  struct Checked {
    const char* name;
    const ParameterEstimate* e;
    double target;
  };
  const Checked checked[] = {{"r", &report.r_ohm, 0.005},
                             {"k", &report.k_nm_per_a, 0.005},
                             {"J_S", &report.js_kgm2, 0.01},
                             {"b", &report.b_nm_s, 0.05},
                             {"c_S", &report.cs_nm, 0.05}};
  for (const Checked& c : checked) {
    if (!std::isfinite(c.e->value) || c.e->se == 0.0) continue;  // not identified, or given
    const double half_width = 1.959963984540054 * c.e->se / std::abs(c.e->value);
    if (half_width > c.target) {
      std::snprintf(buf, sizeof buf,
                    "%s: the 95 %% interval (±%.2g %%) is wider than the %.2g %% accuracy "
                    "target; a longer sweep, or one with more current and speed, narrows it",
                    c.name, 100.0 * half_width, 100.0 * c.target);
      report.warnings.emplace_back(buf);
    }
  }
  if (report.n_used * 4 < report.n_total) {
    std::snprintf(buf, sizeof buf,
                  "only %zu of %zu samples are usable (%zu not moving): the motor stood still "
                  "or crept below one encoder count per sample for most of the trial",
                  report.n_used, report.n_total, report.n_still);
    report.warnings.emplace_back(buf);
  }
}

}  // namespace

FitReport makeReport(const StackedSystem& system, const StackedSolution& solution,
                     const Signals& sig, std::size_t n_total, const FitOptions& options,
                     const Corrections& fix, const BalanceComponents& voltage,
                     const BalanceComponents& torque) {
  const Layout& lay = system.layout();
  const std::size_t n = n_total;
  FitReport report;
  report.method = options.method;
  report.n_total = n;
  report.k_was_given = lay.k_given;
  report.torque_only = lay.torque_only;
  report.condition_number = solution.condition_number;
  report.n_used = lay.torque_only ? torque.eligible : voltage.eligible;
  report.n_rows = voltage.rows + torque.rows;
  report.n_still = sig.still;
  report.n_edge = n - sig.still - report.n_used;
  report.electrical_tau_s = sig.tau_e_s;
  report.current_filter_tau_s = sig.tau_s;
  report.supply_r_ohm = sig.supply_r_ohm;

  if (!(solution.condition_number < kMaxConditionNumber)) {
    throw IdentificationRefused(
        "insufficient excitation: the regression is ill-conditioned (condition number " +
        base::shortestDecimal(solution.condition_number) + " > " +
        base::shortestDecimal(kMaxConditionNumber) +
        "); run a sweep that reverses and varies speed and acceleration");
  }

  PhysicalEstimate phys = physicalEstimate(solution, system);
  // Measured: with this factor the reported standard errors match the seed-to-seed spread on
  // simulated trials (docs/identification.md).
  if (fix.consistent_smoothing) {
    phys.covariance *= smoothingVarianceInflation(sig.kernel, balanceRowStride(sig, fix));
  }
  const auto estimate = [&](int idx) {
    return ParameterEstimate{phys.x(idx), std::sqrt(std::max(0.0, phys.covariance(idx, idx)))};
  };
  constexpr double kNotIdentified = std::numeric_limits<double>::quiet_NaN();
  if (lay.torque_only) {
    report.r_ohm = {kNotIdentified, kNotIdentified};
    report.not_identified.push_back("r_ohm");
  } else {
    report.r_ohm = estimate(lay.r);
  }
  report.k_nm_per_a = lay.k_given ? ParameterEstimate{system.kKnown(), 0.0} : estimate(lay.k);
  report.js_kgm2 = estimate(lay.js);
  report.b_nm_s = estimate(lay.b);
  report.cs_nm = estimate(lay.cs);
  if (lay.offset) report.offset_nm = estimate(lay.off);
  if (lay.torque_only) {
    const ParameterEstimate lag = estimate(lay.lag);
    report.current_lag_s = ParameterEstimate{lag.value * sig.h_s, lag.se * sig.h_s};
  }

  if (report.k_nm_per_a.value < 0.0) {
    throw IdentificationRefused(
        "identified k = " + base::shortestDecimal(report.k_nm_per_a.value) +
        " N*m/A is negative: the encoder or the current sensor polarity is reversed (positive "
        "current must turn the disc in the direction of increasing counts)");
  }
  if (!lay.torque_only && report.r_ohm.value <= 0.0) {
    throw IdentificationRefused("identified r = " + base::shortestDecimal(report.r_ohm.value) +
                                " ohm is not positive: check the current sensor and duty sign");
  }
  if (lay.torque_only && report.js_kgm2.value <= 0.0) {
    throw IdentificationRefused(
        "identified J_S = " + base::shortestDecimal(report.js_kgm2.value) +
        " is not positive: the encoder or the current polarity is reversed, or k has the wrong "
        "sign (positive current must move the axis in the direction of increasing counts)");
  }

  requireSupported(report, lay);
  addWarnings(report, options, fix);

  // Metrics in physical units on the rows used (section 4.5). Residual norms of the reduced rows
  // are those of the rows used (orthogonalReduction).
  const Rows tr = system.torqueRows(solution.refinement, 1.0);
  const Eigen::VectorXd et = tr.rhs - tr.a * phys.x;
  const auto m_tq = static_cast<double>(system.torqueObservations());
  report.mse_nm2 = et.squaredNorm() / m_tq;
  report.rmse_nm = std::sqrt(report.mse_nm2);
  if (lay.torque_only) {
    report.mse_v2 = report.rmse_v = kNotIdentified;
    const double denom = tr.rhs.squaredNorm();
    report.r2 = denom > 0.0 ? 1.0 - et.squaredNorm() / denom : 0.0;
    return report;
  }
  const Rows vr = system.voltageRows(solution.refinement, 1.0);
  const Eigen::VectorXd ev = vr.rhs - vr.a * phys.x;
  const auto m_volt = static_cast<double>(system.voltageObservations());
  report.mse_v2 = ev.squaredNorm() / m_volt;
  report.rmse_v = std::sqrt(report.mse_v2);
  const double denom = vr.rhs.squaredNorm() + tr.rhs.squaredNorm();
  report.r2 = denom > 0.0 ? 1.0 - (ev.squaredNorm() + et.squaredNorm()) / denom : 0.0;
  return report;
}

}  // namespace rapid::ident::stages

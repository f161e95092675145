// Each stage of identifyMotor on its own (ident/motor_fit_stages.h), against analytic truth:
// polynomial angles, exact balances built from the stage's own grid, a random stacked system with
// known parameters, and a Monte-Carlo check of the smoothing variance inflation.
#include "ident/motor_fit_stages.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "ident/lag_model.h"
#include "ident/least_squares.h"
#include "ident/signal.h"

namespace rapid::ident::stages {
namespace {

/// The columns of a trial, owned, with FitInput views of them.
struct Columns {
  std::vector<double> time_s, duty, supply_v, current_a;
  std::vector<std::int64_t> counts;
  double rate_hz = 100.0;
  int cpr = 2500;
  explicit Columns(std::size_t n)
      : time_s(n), duty(n, 0.0), supply_v(n, 10.0), current_a(n, 0.0), counts(n, 0) {
    for (std::size_t k = 0; k < n; ++k) time_s[k] = static_cast<double>(k) / rate_hz;
  }
  [[nodiscard]] FitInput input() const {
    return FitInput{time_s, duty, supply_v, current_a, counts, rate_hz, cpr};
  }
};

Corrections noCorrections() {
  return Corrections::none();
}

TEST(Signals, SpeedsAndAccelerationOfAQuadraticAngleAreExact) {
  // counts_k = 3k² + 40k: θ = c·rad, ω(t_k) = (6k + 40)·rad/h, dω/dt = 6·rad/h² everywhere.
  Columns c(400);
  for (std::size_t k = 0; k < c.counts.size(); ++k) {
    const auto kk = static_cast<std::int64_t>(k);
    c.counts[k] = 3 * kk * kk + 40 * kk;
  }
  FitWorkspace::Buffers ws;
  const FitOptions options;
  const Signals sig = computeSignals(c.input(), options, Corrections{}, ws);
  const double rad = 2.0 * std::numbers::pi / (4.0 * c.cpr);
  const double h = 1.0 / c.rate_hz;
  EXPECT_DOUBLE_EQ(sig.h_s, h);
  EXPECT_DOUBLE_EQ(sig.rad_per_count, rad);
  EXPECT_DOUBLE_EQ(sig.tau_s, 1.0 / (2.0 * std::numbers::pi * options.current_filter_hz));
  EXPECT_EQ(sig.kernel.size(), static_cast<std::size_t>(options.sampledAt(c.rate_hz).window));
  EXPECT_EQ(sig.kernel.size(), 21u);  // 0.21 s at 100 Hz
  EXPECT_EQ(sig.sampled.stride, 4);   // 0.04 s
  for (std::size_t k = 20; k < 380; ++k) {
    const double omega = (6.0 * static_cast<double>(k) + 40.0) * rad / h;
    EXPECT_NEAR(ws.omega5[k], omega, 1e-9 * omega) << k;
    EXPECT_NEAR(ws.omega_point[k], omega, 1e-9 * omega) << k;
    EXPECT_EQ(ws.motion[k], 1);
  }
  EXPECT_TRUE(std::isnan(ws.omega5[0]));
  EXPECT_EQ(ws.motion[0], 0);  // no stencil at the edge: not moving
  EXPECT_EQ(sig.still, 4u);    // the first and last two samples
  // The seed's smoothed acceleration, computed for the variants without point speeds.
  Corrections eq42;
  eq42.point_speed = false;
  (void)computeSignals(c.input(), options, eq42, ws);
  for (std::size_t k = 20; k < 380; ++k) {
    EXPECT_NEAR(ws.alpha[k], 6.0 * rad / (h * h), 1e-6 * 6.0 * rad / (h * h)) << k;
  }
  // Without the RC-lag correction there is no lag.
  EXPECT_EQ(computeSignals(c.input(), options, noCorrections(), ws).tau_s, 0.0);
}

TEST(Signals, SlowMotionAndTimeGapsAreNotMoving) {
  Columns c(300);
  // Half a count per sample for the first half (below the 1-count threshold), then 5 per sample,
  // backwards.
  for (std::size_t k = 1; k < c.counts.size(); ++k) {
    c.counts[k] = c.counts[k - 1] - (k < 150 ? (k % 2) : 5);
  }
  for (std::size_t k = 200; k < c.time_s.size(); ++k) c.time_s[k] += 0.006;  // a 1.6-period step
  FitWorkspace::Buffers ws;
  const Signals sig = computeSignals(c.input(), FitOptions{}, Corrections{}, ws);
  for (std::size_t k = 10; k < 140; ++k) EXPECT_EQ(ws.motion[k], 0) << k;
  for (std::size_t k = 160; k < 290; ++k) {
    EXPECT_EQ(ws.motion[k], (k == 199 || k == 200) ? 0 : -1) << k;
  }
  EXPECT_GE(sig.still, 130u);
}

TEST(RegressorSignals, KinkErrorIsTheStencilsMisreadingOfAnAccelerationStep) {
  // An acceleration step δ at t_m0 (ω = δ·(t − t_m0)⁺, θ = δ/2·((t − t_m0)⁺)²): the 4th-order
  // stencil misreads ω near t_m0 by exactly δ·E_k/ΔV̄ (with ΔV̄ the voltage step behind δ).
  Columns c(200);
  const std::size_t m0 = 100;
  for (std::size_t k = m0; k < c.duty.size(); ++k) c.duty[k] = 0.5;  // V̄ steps by 5 V at t_m0
  FitWorkspace::Buffers ws;
  const Signals sig = computeSignals(c.input(), FitOptions{}, Corrections{}, ws);
  computeRegressorSignals(c.input(), sig, Corrections{}, ws);
  const double h = sig.h_s;
  EXPECT_DOUBLE_EQ(ws.dv[ws.dv_pad + m0], 5.0);
  EXPECT_DOUBLE_EQ(ws.dv[ws.dv_pad + m0 + 1], 0.0);
  EXPECT_NEAR(ws.kink_e[m0], h / 24.0 * 20.0, 1e-15);
  EXPECT_NEAR(ws.kink_e[m0 - 1], -h / 24.0 * 5.0, 1e-15);
  EXPECT_NEAR(ws.kink_e[m0 + 3], 0.0, 1e-15);

  const double delta = 30.0;  // rad/s²
  std::vector<double> theta(c.duty.size()), omega4(c.duty.size());
  for (std::size_t k = 0; k < theta.size(); ++k) {
    const double t = std::max(0.0, (static_cast<double>(k) - static_cast<double>(m0)) * h);
    theta[k] = 0.5 * delta * t * t;
  }
  fourthOrderDerivative(theta, h, omega4);
  for (std::size_t k = m0 - 4; k <= m0 + 4; ++k) {
    const double omega = delta * std::max(0.0, (static_cast<double>(k) - 100.0) * h);
    EXPECT_NEAR(omega4[k] - omega, delta * ws.kink_e[k] / ws.dv[ws.dv_pad + m0], 1e-12) << k;
  }
  // The sample at t_m0 is read just before the step: through the RC lag it sees the speed of
  // the acceleration before it, so W1 = −(stencil of the lagged speed on Γ) = τ/2 − h/6 − τ²/2h
  // per volt (the T1 and T2 terms of the lag on the parabola's one-sided values).
  const double tau = sig.tau_s;
  EXPECT_NEAR(ws.w_read1[m0], 5.0 * (tau / 2.0 - h / 6.0 - tau * tau / (2.0 * h)), 1e-12);
  EXPECT_DOUBLE_EQ(ws.w_read0[m0], 0.0);  // the motor does not move
  EXPECT_DOUBLE_EQ(ws.v_read[m0], 0.0);   // the step after the sample is not seen yet
  EXPECT_NEAR(ws.v_read[m0 + 1], 5.0 * (1.0 - std::exp(-h / tau)), 1e-12);
  // Without kinks there is nothing to correct.
  Corrections no_kinks;
  no_kinks.duty_step_kinks = false;
  computeRegressorSignals(c.input(), sig, no_kinks, ws);
  EXPECT_EQ(ws.dv[ws.dv_pad + m0], 0.0);
  EXPECT_EQ(ws.w_read1[m0], 0.0);
}

/// (H·x)(t_end) for the samples x[i] at a fine step dt, H the lags `taus` (starting at rest), by
/// the trapezoidal rule on τ·y' + y = input: the reference for the lagged-speed kernels.
double lagged(const std::vector<double>& taus, const std::vector<double>& x, double dt) {
  std::vector<double> state(taus.size(), 0.0);
  for (std::size_t i = 0; i + 1 < x.size(); ++i) {
    double in0 = x[i], in1 = x[i + 1];
    for (std::size_t l = 0; l < taus.size(); ++l) {
      const double a = dt / taus[l];
      const double before = state[l];
      const double next = (before * (1.0 - a / 2.0) + a * 0.5 * (in0 + in1)) / (1.0 + a / 2.0);
      state[l] = next;
      in0 = before;
      in1 = next;
    }
  }
  return state.empty() ? x.back() : state.back();
}

TEST(KinkKernels, LaggedSpeedOfAStepResponseMatchesAFineIntegration) {
  // ω = G(t − t_m), the response to a unit voltage step through the electrical lag, sampled on
  // the 100 Hz grid as θ = Γ(t − t_m): the kernels say what (H·ω)(t_k), (H_e·ω)(t_k) and ω(t_k)
  // are beyond what the smooth-function stencils read from θ.
  const double h = 0.01, tau_e = 0.004, tau_f = 0.0017;
  const KinkKernels kk = kinkKernels(h, tau_e, tau_f);
  const auto big_g = [&](double t) {
    return t > 0.0 ? t - tau_e * (1.0 - std::exp(-t / tau_e)) : 0.0;
  };
  const auto big_gamma = [&](double t) {
    return t > 0.0 ? t * t / 2.0 - tau_e * t + tau_e * tau_e * (1.0 - std::exp(-t / tau_e)) : 0.0;
  };
  const LagChain full({tau_e, tau_f}), electrical({tau_e});
  const auto stencil = [&](const LagChain& lags, int n) {
    // The smooth-part estimate ω − T1·ω' + T2·ω'' − T3·ω''' from the five samples of Γ.
    const double t1 = lags.moment(1), t2 = lags.moment(2), t3 = lags.moment(3);
    double g[5];
    for (int i = 0; i < 5; ++i) g[i] = big_gamma((n + i - 2) * h);
    const double d1 = (g[0] - 8 * g[1] + 8 * g[3] - g[4]) / (12 * h);
    const double d2 = (-g[0] + 16 * g[1] - 30 * g[2] + 16 * g[3] - g[4]) / (12 * h * h);
    const double d3 = (-g[0] + 2 * g[1] - 2 * g[3] + g[4]) / (2 * h * h * h);
    const double d4 = (g[0] - 4 * g[1] + 6 * g[2] - 4 * g[3] + g[4]) / (h * h * h * h);
    return d1 - t1 * d2 + t2 * d3 - t3 * d4;
  };
  const int fine = 40000;
  for (int n = kk.lo; n < kk.lo + static_cast<int>(kk.e.size()); ++n) {
    const std::size_t idx = static_cast<std::size_t>(n - kk.lo);
    const double t_end = n * h;
    const double t0 = -0.05;
    const double dt = (t_end - t0) / fine;
    std::vector<double> omega;
    for (int i = 0; i <= fine; ++i) omega.push_back(big_g(t0 + i * dt));
    EXPECT_NEAR(kk.cw[idx], lagged({tau_e, tau_f}, omega, dt) - stencil(full, n), 1e-8) << n;
    EXPECT_NEAR(kk.ce[idx], lagged({tau_e}, omega, dt) - stencil(electrical, n), 1e-8) << n;
    EXPECT_NEAR(kk.e[idx], stencil(LagChain({}), n) - big_g(t_end), 1e-12) << n;
  }
  // Long after the step the kernels vanish.
  EXPECT_LT(std::abs(kk.cw.back()), 1e-15);
}

/// A moving trial (ω = 30 + 10·sin, forwards only) whose columns satisfy `balance` exactly on the
/// stages' own grid; Signals and regressor signals already computed into `ws`.
struct ExactTrial {
  Columns c{3000};
  FitWorkspace::Buffers ws;
  Signals sig;
  FitOptions options;
  Corrections fix;
  ExactTrial() {
    c.cpr = 1000000;  // fine enough that the speed varies smoothly
    const double rad = 2.0 * std::numbers::pi / (4.0 * c.cpr);
    for (std::size_t k = 0; k < c.counts.size(); ++k) {
      const double t = c.time_s[k];
      const double theta = 30.0 * t + 10.0 * (1.0 - std::cos(1.3 * t)) / 1.3;
      c.counts[k] = static_cast<std::int64_t>(std::floor(theta / rad));
    }
    fix.current_filter_lag = false;
    fix.duty_step_kinks = false;
  }
  void computeSignals() {
    sig = stages::computeSignals(c.input(), options, fix, ws);
    computeRegressorSignals(c.input(), sig, fix, ws);
  }
};

TEST(VoltageBalance, ReducedComponentsSolveToTheTrueParameters) {
  const double r = 3.85, k = 0.361;
  ExactTrial x;
  x.computeSignals();
  // i arbitrary; duty_{k−1} = (r·i_k + k·ω_k)/supply_k, so V̄_k = r·i_k + k·ω_point,k exactly.
  for (std::size_t j = 0; j < x.c.current_a.size(); ++j) {
    x.c.current_a[j] = 0.3 * std::sin(0.7 * x.c.time_s[j]) + 0.05;
  }
  for (std::size_t j = 1; j < x.c.duty.size(); ++j) {
    const double w = std::isfinite(x.ws.omega_point[j]) ? x.ws.omega_point[j] : 0.0;
    x.c.duty[j - 1] = (r * x.c.current_a[j] + k * w) / x.c.supply_v[j];
  }
  x.computeSignals();
  const BalanceComponents volt = voltageBalance(x.c.input(), x.sig, x.options, x.fix, x.ws);
  EXPECT_EQ(volt.rows, x.ws.volt_rows.size());
  EXPECT_GT(volt.eligible, 2900u);
  EXPECT_NEAR(static_cast<double>(volt.rows), static_cast<double>(volt.eligible) / 4.0, 1.0);
  ASSERT_EQ(volt.r.cols(), 4);
  const LeastSquaresResult fit =
      solveLeastSquares(volt.r(Eigen::all, std::vector<Eigen::Index>{kY, kW0}), volt.r.col(kP),
                        static_cast<Eigen::Index>(volt.rows));
  EXPECT_NEAR(fit.x(0), r, 1e-9 * r);
  EXPECT_NEAR(fit.x(1), k, 1e-9 * k);
}

TEST(VoltageBalance, AStillMotorIsRefused) {
  Columns c(400);
  FitWorkspace::Buffers ws;
  const FitOptions options;
  const Signals sig = computeSignals(c.input(), options, Corrections{}, ws);
  computeRegressorSignals(c.input(), sig, Corrections{}, ws);
  EXPECT_THROW(voltageBalance(c.input(), sig, options, Corrections{}, ws), IdentificationRefused);
}

/// usableRows's rule for one sample, written out as the header states it (each window scanned).
bool usableByDefinition(const std::vector<unsigned char>& has_nan,
                        const std::vector<signed char>& motion, std::size_t half, std::size_t guard,
                        std::size_t k) {
  if (motion[k] == 0) return false;
  for (std::size_t j = k - half; j <= k + half; ++j) {
    if (has_nan[j] != 0) return false;
  }
  if (guard == 0) return true;
  if (motion[k - guard] != motion[k]) return false;
  for (std::size_t j = k - guard + 1; j <= k + guard; ++j) {
    if (motion[j] == 0 || motion[j] != motion[j - 1]) return false;
  }
  return true;
}

TEST(UsableRows, MatchTheRuleSampleBySampleOnRandomRunsOfMotionAndNaNs) {
  // Runs of forward, backward and still samples with scattered NaN flags, at the balances'
  // windows (half 10, guards 12 and 13), no guard, windows of one sample, strides 1 to 5, and
  // trials shorter than the windows.
  std::mt19937_64 rng(15);
  FitWorkspace::Buffers::RowFlags flags;
  std::vector<std::size_t> rows;
  std::size_t rows_seen = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const std::size_t n = std::uniform_int_distribution<std::size_t>(1, 700)(rng);
    const std::size_t run = std::uniform_int_distribution<std::size_t>(1, 80)(rng);
    const double nan_rate = std::uniform_real_distribution<double>(0.0, 0.02)(rng);
    std::vector<signed char> motion(n);
    std::vector<unsigned char> has_nan(n);
    signed char m = 1;
    for (std::size_t k = 0; k < n; ++k) {
      if (std::uniform_int_distribution<std::size_t>(0, run)(rng) == 0) {
        m = static_cast<signed char>(std::uniform_int_distribution<int>(-1, 1)(rng));
      }
      motion[k] = m;
      has_nan[k] = std::bernoulli_distribution(nan_rate)(rng) ? 1 : 0;
    }
    const std::size_t half = std::array<std::size_t, 4>{10, 10, 0, 3}[trial % 4];
    const std::size_t guard = std::array<std::size_t, 5>{12, 13, 0, 1, 2}[trial % 5];
    const std::size_t stride = 1 + static_cast<std::size_t>(trial % 5);
    const std::size_t eligible = usableRows(has_nan, motion, half, guard, stride, flags, rows);
    std::size_t expected_eligible = 0;
    std::vector<std::size_t> expected_rows;
    const std::size_t reach = std::max(half, guard);
    for (std::size_t k = reach; k + reach < n; ++k) {
      if (!usableByDefinition(has_nan, motion, half, guard, k)) continue;
      ++expected_eligible;
      if (k % stride == 0) expected_rows.push_back(k);
    }
    ASSERT_EQ(eligible, expected_eligible) << "trial " << trial << ", n " << n;
    ASSERT_EQ(rows, expected_rows) << "trial " << trial << ", n " << n;
    rows_seen += rows.size();
  }
  EXPECT_GT(rows_seen, 5000u);  // the runs are long enough that many rows pass
}

TEST(TorqueBalance, IntervalComponentsSolveToTheTrueParameters) {
  const double k = 0.361, js = 1.934e-3, b = 9.5e-4, cs = 7.45e-3;
  ExactTrial x;
  x.computeSignals();
  // The interval balance J·(ω_{j+1} − ω_j)/h = k·i_{j+1} − b·ω̄_j − c·sgn ω̄_j, solved for i.
  const double h = x.sig.h_s;
  for (std::size_t j = 0; j + 1 < x.c.current_a.size(); ++j) {
    const double w0 = x.ws.omega_point[j], w1 = x.ws.omega_point[j + 1];
    const double mean = (x.ws.theta[j + 1] - x.ws.theta[j]) / h;
    if (std::isfinite(w0) && std::isfinite(w1)) {
      x.c.current_a[j + 1] = (js * (w1 - w0) / h + b * mean + cs) / k;
    }
  }
  const BalanceComponents tq = torqueBalance(x.c.input(), x.sig, x.options, x.fix, x.ws);
  ASSERT_EQ(tq.r.cols(), 8);
  EXPECT_GT(tq.eligible, 2900u);
  // With k held: k·I0 = J·A0 + b·B + c·S.
  const LeastSquaresResult fit =
      solveLeastSquares(tq.r(Eigen::all, std::vector<Eigen::Index>{kA0, kB, kS}), k * tq.r.col(kI0),
                        static_cast<Eigen::Index>(tq.rows));
  EXPECT_NEAR(fit.x(0), js, 1e-8 * js);
  EXPECT_NEAR(fit.x(1), b, 1e-6 * b);
  EXPECT_NEAR(fit.x(2), cs, 1e-6 * cs);
  // With the offset, a column of ones is appended.
  x.options.fit_offset = true;
  EXPECT_EQ(torqueBalance(x.c.input(), x.sig, x.options, x.fix, x.ws).r.cols(), 9);
}

/// Random full component matrices satisfying both balances exactly with κ = k/(J·r), ρ = k/r
/// and 1/r, plus `noise_a` of current noise (the measured output of both balances), as
/// BalanceComponents.
struct RandomSystem {
  double r = 3.85, k = 0.361, js = 1.934e-3, b = 9.5e-4, cs = 7.45e-3;
  Eigen::MatrixXd volt_full, tq_full;
  BalanceComponents volt, tq;
  explicit RandomSystem(double noise_a, std::uint64_t seed = 7) {
    std::mt19937_64 gen(seed);
    std::normal_distribution<double> n01(0.0, 1.0);
    const Eigen::Index m = 600;
    const double kappa = k / (js * r), rho = k / r;
    volt_full.resize(m, 4);
    tq_full.resize(m, 8);
    for (Eigen::Index row = 0; row < m; ++row) {
      const double p = 3.0 * n01(gen), w0 = 5.0 * n01(gen), w1 = 1e-4 * n01(gen);
      const double y = (p - k * (w0 + kappa * w1)) / r + noise_a * n01(gen);
      volt_full.row(row) << p, y, w0, w1;
      const double i1 = 1e-2 * n01(gen), i2 = 1e-7 * n01(gen), qp = 1e-2 * n01(gen);
      const double a0 = 50.0 * n01(gen), a1 = 1e-6 * n01(gen), w = 20.0 * n01(gen);
      const double s = w > 0 ? 1.0 : -1.0;
      const double mean_current = (js * (a0 + kappa * a1) + b * w + cs * s) / k;
      const double i0 = mean_current - rho * i1 - rho * kappa * i2 - qp / r + noise_a * n01(gen);
      tq_full.row(row) << i0, i1, i2, a0, a1, w, s, qp;
    }
    volt = {static_cast<std::size_t>(m), static_cast<std::size_t>(m), reduce(volt_full)};
    tq = {static_cast<std::size_t>(m), static_cast<std::size_t>(m), reduce(tq_full)};
  }
  static Eigen::MatrixXd reduce(const Eigen::MatrixXd& c) {
    Eigen::MatrixXd copy = c;
    return orthogonalReduction(copy);
  }
};

TEST(StackedSystem, ReducedRowsHaveTheGramMatrixOfTheFullRows) {
  const RandomSystem s(0.01);
  const StackedSystem system(s.volt, s.tq, Layout::make(false, false), 0.0);
  const Refinement c{12.0, 0.09, 0.26};
  const Rows vr = system.voltageRows(c, 2.0);
  const Rows tr = system.torqueRows(c, 3.0);
  // The full voltage rows: [Y, W0 + κ·W1, 0, 0, 0] against P, weighted.
  Eigen::MatrixXd va = Eigen::MatrixXd::Zero(s.volt_full.rows(), 5);
  va.col(0) = s.volt_full.col(kY);
  va.col(1) = s.volt_full.col(kW0) + 12.0 * s.volt_full.col(kW1);
  va *= 2.0;
  const Eigen::VectorXd vb = 2.0 * s.volt_full.col(kP);
  EXPECT_LT(((vr.a.transpose() * vr.a) - (va.transpose() * va)).norm(), 1e-9 * va.squaredNorm());
  EXPECT_LT(((vr.a.transpose() * vr.rhs) - (va.transpose() * vb)).norm(),
            1e-9 * va.norm() * vb.norm());
  const Eigen::VectorXd current = s.tq_full.col(kI0) + 0.09 * s.tq_full.col(kI1) +
                                  0.09 * 12.0 * s.tq_full.col(kI2) + 0.26 * s.tq_full.col(kQP);
  Eigen::MatrixXd ta = Eigen::MatrixXd::Zero(s.tq_full.rows(), 5);
  ta.col(1) = -current;
  ta.col(2) = s.tq_full.col(kA0) + 12.0 * s.tq_full.col(kA1);
  ta.col(3) = s.tq_full.col(kB);
  ta.col(4) = s.tq_full.col(kS);
  ta *= 3.0;
  EXPECT_LT(((tr.a.transpose() * tr.a) - (ta.transpose() * ta)).norm(), 1e-9 * ta.squaredNorm());
  EXPECT_LT(tr.rhs.norm(), 1e-12);  // the torque balance is homogeneous
  // The current-output rows: Y against [P, −W] and ī against [α, ω̄, s].
  const Rows vc = system.voltageCurrentRows(c);
  Eigen::MatrixXd vca(s.volt_full.rows(), 2);
  vca.col(0) = s.volt_full.col(kP);
  vca.col(1) = -(s.volt_full.col(kW0) + 12.0 * s.volt_full.col(kW1));
  EXPECT_LT(((vc.a.transpose() * vc.rhs) - (vca.transpose() * s.volt_full.col(kY))).norm(),
            1e-9 * vca.norm() * s.volt_full.col(kY).norm());
  const Rows tc = system.torqueCurrentRows(c);
  EXPECT_NEAR(tc.rhs.squaredNorm(), current.squaredNorm(), 1e-9 * current.squaredNorm());
  // With k given, its terms move to the right-hand side and the layout loses the k column.
  const StackedSystem given(s.volt, s.tq, Layout::make(true, false), s.k);
  EXPECT_EQ(given.voltageRows(Refinement{}, 1.0).a.cols(), 4);
  EXPECT_EQ(given.voltageCurrentRows(Refinement{}).a.cols(), 1);
  EXPECT_GT(given.torqueRows(c, 1.0).rhs.norm(), 0.0);
}

TEST(SolveAndRefine, BothEstimatorsRecoverAnExactSystemWithKinksAndIntervalCurrent) {
  const RandomSystem s(0.0);
  const StackedSystem system(s.volt, s.tq, Layout::make(false, false), 0.0);
  Corrections stacked;
  stacked.current_as_output = false;
  for (const Corrections& fix : {Corrections{}, stacked}) {
    const StackedSolution sol = solveAndRefine(system, fix);
    const PhysicalEstimate e = physicalEstimate(sol, system);
    EXPECT_NEAR(e.x(0), s.r, 1e-9 * s.r);
    EXPECT_NEAR(e.x(1), s.k, 1e-9 * s.k);
    EXPECT_NEAR(e.x(2), s.js, 1e-9 * s.js);
    EXPECT_NEAR(e.x(3), s.b, 1e-7 * s.b);
    EXPECT_NEAR(e.x(4), s.cs, 1e-7 * s.cs);
    EXPECT_NEAR(sol.refinement.rho, s.k / s.r, 1e-9);
    EXPECT_NEAR(sol.refinement.inv_r, 1.0 / s.r, 1e-9);
    EXPECT_NEAR(sol.refinement.kappa, s.k / (s.js * s.r), 1e-6 * sol.refinement.kappa);
  }
  // Without the refinement corrections, κ and ρ stay zero.
  const StackedSolution plain = solveAndRefine(system, noCorrections());
  EXPECT_EQ(plain.refinement.kappa, 0.0);
  EXPECT_EQ(plain.refinement.rho, 0.0);
  EXPECT_EQ(plain.weight_v, 1.0);
}

TEST(SolveAndRefine, StackedWeightsAreTheInverseResidualScalesOfTheBalances) {
  const RandomSystem s(0.005);
  const StackedSystem system(s.volt, s.tq, Layout::make(false, false), 0.0);
  Corrections stacked;
  stacked.current_as_output = false;
  const StackedSolution sol = solveAndRefine(system, stacked);
  // Current noise 5 mA: r·5 mA in the voltage rows, k·5 mA in the torque rows.
  EXPECT_NEAR(sol.weight_v, 1.0 / (s.r * 0.005), 0.1 / (s.r * 0.005));
  EXPECT_NEAR(sol.weight_t, 1.0 / (s.k * 0.005), 0.1 / (s.k * 0.005));
}

TEST(PhysicalEstimate, CurrentOutputStandardErrorsMatchTheMonteCarloSpread) {
  // The delta method maps the two stages' covariances to r, k, J_S, b, c_S: its standard errors
  // must be the spread of the estimates over noise realisations.
  const int reps = 300;
  std::vector<double> sum(5, 0.0), sum2(5, 0.0), se(5, 0.0);
  for (int rep = 0; rep < reps; ++rep) {
    const RandomSystem s(0.05, 100 + static_cast<std::uint64_t>(rep));
    const StackedSystem system(s.volt, s.tq, Layout::make(false, false), 0.0);
    Corrections fix;
    fix.duty_step_kinks = false;  // κ refined from a noisy J would add its own (tiny) spread
    const PhysicalEstimate e = physicalEstimate(solveAndRefine(system, fix), system);
    for (int i = 0; i < 5; ++i) {
      sum[i] += e.x(i);
      sum2[i] += e.x(i) * e.x(i);
      se[i] += std::sqrt(e.covariance(i, i)) / reps;
    }
  }
  const double truth[5] = {3.85, 0.361, 1.934e-3, 9.5e-4, 7.45e-3};
  for (int i = 0; i < 5; ++i) {
    const double mean = sum[i] / reps;
    const double sd = std::sqrt((sum2[i] - reps * mean * mean) / (reps - 1));
    EXPECT_NEAR(sd, se[i], 0.15 * se[i]) << i;
    EXPECT_NEAR(mean, truth[i], 4.0 * sd / std::sqrt(reps)) << i;  // and no bias
  }
}

TEST(SmoothingVarianceInflation, MatchesTheMonteCarloVarianceOfASmoothedMean) {
  const std::vector<double> g = gaussianKernel(21, 3.5);
  double sum = 0.0, sum2 = 0.0;
  for (double w : g) {
    sum += w;
    sum2 += w * w;
  }
  EXPECT_NEAR(smoothingVarianceInflation(g, 1), sum * sum / sum2, 1e-12);
  EXPECT_NEAR(smoothingVarianceInflation(g, 21), 1.0, 1e-15);  // rows farther apart than the window
  // Monte Carlo: the variance of the mean of smoothed white noise at every 4th row, over what the
  // i.i.d. formula says for that many rows of that variance.
  std::mt19937_64 gen(11);
  std::normal_distribution<double> n01(0.0, 1.0);
  const std::size_t n = 4000, stride = 4, trials = 1500;
  std::vector<double> e(n), y(n);
  double var_sum = 0.0;
  for (std::size_t t = 0; t < trials; ++t) {
    for (double& v : e) v = n01(gen);
    smoothCentered(e, g, y);
    double mean = 0.0;
    std::size_t m = 0;
    for (std::size_t k = 10; k + 10 < n; k += stride, ++m) mean += y[k];
    mean /= static_cast<double>(m);
    var_sum += mean * mean * static_cast<double>(m) / sum2;  // ratio to σ_y²/m
  }
  EXPECT_NEAR(var_sum / static_cast<double>(trials), smoothingVarianceInflation(g, stride),
              0.1 * smoothingVarianceInflation(g, stride));
}

TEST(MakeReport, EstimatesMetricsAndRowCounts) {
  const RandomSystem s(0.005);
  const StackedSystem system(s.volt, s.tq, Layout::make(false, false), 0.0);
  const StackedSolution sol = solveAndRefine(system, Corrections{});
  Signals sig;
  sig.kernel = gaussianKernel(21, 3.5);
  sig.sampled.stride = 4;
  sig.still = 100;
  const FitOptions options;
  const FitReport report = makeReport(system, sol, sig, 2000, options, Corrections{}, s.volt, s.tq);
  const PhysicalEstimate e = physicalEstimate(sol, system);
  EXPECT_EQ(report.r_ohm.value, e.x(0));
  EXPECT_EQ(report.cs_nm.value, e.x(4));
  EXPECT_NEAR(report.js_kgm2.se,
              std::sqrt(e.covariance(2, 2) * smoothingVarianceInflation(sig.kernel, 4)),
              1e-12 * report.js_kgm2.se);
  EXPECT_EQ(report.n_total, 2000u);
  EXPECT_EQ(report.n_used, 600u);
  EXPECT_EQ(report.n_rows, 1200u);
  EXPECT_EQ(report.n_edge, 2000u - 100u - 600u);
  // The voltage RMSE of the full rows in volts, computed without the reduction.
  const Eigen::VectorXd ev =
      s.volt_full.col(kP) - report.r_ohm.value * s.volt_full.col(kY) -
      report.k_nm_per_a.value *
          (s.volt_full.col(kW0) + sol.refinement.kappa * s.volt_full.col(kW1));
  EXPECT_NEAR(report.rmse_v, std::sqrt(ev.squaredNorm() / 600.0), 1e-9);
  EXPECT_NEAR(report.rmse_v, s.r * 0.005, 0.1 * s.r * 0.005);
}

TEST(MakeReport, RefusesReversedPolarityAndIllConditioning) {
  RandomSystem s(0.005);
  s.volt.r.col(kW0) *= -1.0;  // speed reversed: k comes out negative
  s.tq.r.col(kA0) *= -1.0;
  s.tq.r.col(kB) *= -1.0;
  s.tq.r.col(kS) *= -1.0;
  const StackedSystem reversed(s.volt, s.tq, Layout::make(false, false), 0.0);
  Signals sig;
  sig.kernel = gaussianKernel(21, 3.5);
  try {
    (void)makeReport(reversed, solveAndRefine(reversed, noCorrections()), sig, 2000, FitOptions{},
                     noCorrections(), s.volt, s.tq);
    FAIL() << "expected a refusal";
  } catch (const IdentificationRefused& e) {
    EXPECT_NE(std::string(e.what()).find("polarity"), std::string::npos) << e.what();
  }
  RandomSystem collinear(0.005);
  collinear.tq.r.col(kS) = collinear.tq.r.col(kB) * 1e-3;  // sgn ω proportional to ω
  const StackedSystem ill(collinear.volt, collinear.tq, Layout::make(false, false), 0.0);
  for (const Corrections& fix : {noCorrections(), Corrections{}}) {
    try {
      (void)makeReport(ill, solveAndRefine(ill, fix), sig, 2000, FitOptions{}, fix, collinear.volt,
                       collinear.tq);
      FAIL() << "expected a refusal";
    } catch (const IdentificationRefused& e) {
      EXPECT_NE(std::string(e.what()).find("insufficient excitation"), std::string::npos)
          << e.what();
    }
  }
}

}  // namespace
}  // namespace rapid::ident::stages

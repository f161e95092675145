#include "robots/encoder_velocity.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>
#include <string>

#include "base/check.h"
#include "base/numeric.h"

namespace rapid::robots {

namespace {

using base::kPi;
constexpr double kTwoPi = 2.0 * kPi;

using base::Range;
using base::require;

/// Edge kinds in their order within a cycle (the simulator's indexing).
enum EdgeKind : int { kARise = 0, kBRise = 1, kAFall = 2, kBFall = 3 };

}  // namespace

void QuadratureSignalModel::validate() const {
  const char* o = "QuadratureSignalModel.";
  require(std::string(o) + "slots_per_rev", slots_per_rev, Range::atLeast(1).integer());
  // A rise, B rise, A fall, B fall in that order within a cycle.
  require(std::string(o) + "duty_a", duty_a, Range::leftOpen(0.0, 1.0));
  require(std::string(o) + "phase_b", phase_b, Range::above(0.0));
  base::requireThat(phase_b < duty_a, std::string(o) + "phase_b", phase_b,
                    "< duty_a (B rises before A falls)");
  require(std::string(o) + "duty_b", duty_b, Range::above(0.0));
  base::requireThat(phase_b + duty_b > duty_a && phase_b + duty_b < 1.0, std::string(o) + "duty_b",
                    duty_b, "duty_a < phase_b + duty_b < 1 (B falls after A, within the cycle)");
  const double gaps[] = {phase_b, duty_a - phase_b, phase_b + duty_b - duty_a,
                         1.0 - phase_b - duty_b};
  const double min_gap = *std::min_element(std::begin(gaps), std::end(gaps));
  // Jitter is clipped at ±3σ; edges must not pass each other.
  require(std::string(o) + "edge_jitter", edge_jitter, Range::rightOpen(0.0, min_gap / 6.0));
  require(std::string(o) + "clock_hz", clock_hz, Range::nonNegative());
}

QuadratureSimulator::QuadratureSimulator(const QuadratureSignalModel& model, std::uint32_t seed,
                                         double t0_s, double angle0_rad)
    : model_(model), t_s_(t0_s), cycles_(angle0_rad * model.slots_per_rev / kTwoPi) {
  model_.validate();
  jitter_.assign(static_cast<std::size_t>(model_.slots_per_rev), {0.0, 0.0, 0.0, 0.0});
  if (model_.edge_jitter > 0.0) {
    std::mt19937 rng(seed);
    std::normal_distribution<double> n(0.0, model_.edge_jitter);
    const double cap = 3.0 * model_.edge_jitter;
    for (auto& slot : jitter_) {
      for (double& j : slot) j = std::clamp(n(rng), -cap, cap);
    }
  }
  levelsAt(cycles_);
}

double QuadratureSimulator::edgePosition(long long n, int kind) const {
  const double base[4] = {0.0, model_.phase_b, model_.duty_a, model_.phase_b + model_.duty_b};
  const long long slots = model_.slots_per_rev;
  const auto slot = static_cast<std::size_t>(((n % slots) + slots) % slots);
  return static_cast<double>(n) + base[kind] + jitter_[slot][static_cast<std::size_t>(kind)];
}

double QuadratureSimulator::stamp(double t_s) const {
  if (!(model_.clock_hz > 0.0)) return t_s;
  return std::floor(t_s * model_.clock_hz) / model_.clock_hz;
}

void QuadratureSimulator::levelsAt(double cycles) {
  // Each channel's level is set by its most recent edge position at or below `cycles`.
  const auto n = static_cast<long long>(std::floor(cycles));
  double best_a = -1e300, best_b = -1e300;
  for (long long k = n - 1; k <= n + 1; ++k) {
    for (int kind = 0; kind < 4; ++kind) {
      const double pos = edgePosition(k, kind);
      if (pos > cycles) continue;
      const bool is_a = kind == kARise || kind == kAFall;
      double& best = is_a ? best_a : best_b;
      if (pos > best) {
        best = pos;
        (is_a ? level_a_ : level_b_) = kind == kARise || kind == kBRise;
      }
    }
  }
}

void QuadratureSimulator::advance(double t_s, double angle_rad,
                                  std::vector<QuadratureEdge>& edges) {
  if (!(t_s > t_s_)) {
    throw std::invalid_argument("QuadratureSimulator::advance: time " + std::to_string(t_s) +
                                " s is not after " + std::to_string(t_s_) + " s");
  }
  const double c0 = cycles_, c1 = angle_rad * model_.slots_per_rev / kTwoPi;
  if (std::abs(c1 - c0) > 1e6) {
    throw std::invalid_argument("QuadratureSimulator::advance: more than 1e6 cycles in one step");
  }
  const double t0 = t_s_;
  struct Crossing {
    double pos;
    int kind;
  };
  std::vector<Crossing> crossings;
  const double lo = std::min(c0, c1), hi = std::max(c0, c1);
  const bool forward = c1 > c0;
  for (auto n = static_cast<long long>(std::floor(lo)) - 1;
       n <= static_cast<long long>(std::floor(hi)) + 1; ++n) {
    for (int kind = 0; kind < 4; ++kind) {
      const double pos = edgePosition(n, kind);
      // Forward crosses (c0, c1]; backward crosses [c1, c0).
      if (forward ? (pos > c0 && pos <= c1) : (pos >= c1 && pos < c0)) {
        crossings.push_back({pos, kind});
      }
    }
  }
  std::sort(crossings.begin(), crossings.end(), [forward](const Crossing& a, const Crossing& b) {
    return forward ? a.pos < b.pos : a.pos > b.pos;
  });
  for (const Crossing& c : crossings) {
    const double t = t0 + (c.pos - c0) / (c1 - c0) * (t_s - t0);
    QuadratureEdge e;
    e.t_s = stamp(t);
    const bool is_a = c.kind == kARise || c.kind == kAFall;
    e.channel = is_a ? QuadratureChannel::kA : QuadratureChannel::kB;
    // Crossing a rise position backwards is a fall, and the other way round.
    const bool rise_position = c.kind == kARise || c.kind == kBRise;
    e.rising = forward ? rise_position : !rise_position;
    (is_a ? level_a_ : level_b_) = e.rising;
    edges.push_back(e);
  }
  cycles_ = c1;
  t_s_ = t_s;
}

const char* methodName(EncoderVelocityMethod m) {
  switch (m) {
    case EncoderVelocityMethod::kTickCount:
      return "tick counting";
    case EncoderVelocityMethod::kAnyEdge:
      return "any-edge timing";
    case EncoderVelocityMethod::kLikeEdge:
      return "like-edge timing";
  }
  return "?";
}

void EncoderVelocityOptions::validate() const {
  require("EncoderVelocityOptions.slots_per_rev", slots_per_rev, Range::atLeast(1).integer());
  require("EncoderVelocityOptions.sample_time_s", sample_time_s, Range::positive());
}

EncoderVelocityEstimator::EncoderVelocityEstimator(const EncoderVelocityOptions& options,
                                                   bool level_a, bool level_b)
    : o_(options), level_a_(level_a), level_b_(level_b) {
  o_.validate();
  cycle_rad_ = kTwoPi / o_.slots_per_rev;
  tick_rad_ = cycle_rad_ / 4.0;
}

void EncoderVelocityEstimator::edge(const QuadratureEdge& e) {
  const bool is_a = e.channel == QuadratureChannel::kA;
  bool& level = is_a ? level_a_ : level_b_;
  if (e.rising == level) return;  // no transition (a glitch or a duplicate): nothing moved
  level = e.rising;
  // Quadrature direction from the other channel's level (A leads B going forward).
  const int direction = is_a ? (level_a_ != level_b_ ? 1 : -1) : (level_b_ == level_a_ ? 1 : -1);
  count_ += direction;
  const std::size_t like = (is_a ? 0u : 2u) + (e.rising ? 0u : 1u);
  if (have_edge_ && direction != last_direction_) {
    // A reversal: no period spans it, and the average speed since the last edge is zero.
    reversed_ = true;
    like_valid_.fill(false);
    follow_valid_.fill(false);
    next_gap_cycles_ = 0.0;
    period_sum_s_ = 0.0;
    midpoint_sum_s_ = 0.0;
    period_count_ = 0;
  } else if (have_edge_) {
    follow_t_[last_kind_] = e.t_s;
    follow_valid_[last_kind_] = true;
    // The gap after this kind of edge, as a fraction of the cycle, from the previous cycle.
    next_gap_cycles_ = 0.0;
    if (like_valid_[like] && follow_valid_[like] && follow_t_[like] > last_like_t_[like] &&
        follow_t_[like] < e.t_s) {
      next_gap_cycles_ = (follow_t_[like] - last_like_t_[like]) / (e.t_s - last_like_t_[like]);
    }
    double period = 0.0;
    bool valid = false;
    if (o_.method == EncoderVelocityMethod::kAnyEdge) {
      period = e.t_s - last_edge_t_;
      valid = true;
    } else if (o_.method == EncoderVelocityMethod::kLikeEdge && like_valid_[like]) {
      period = e.t_s - last_like_t_[like];
      valid = true;
    }
    if (valid && period > 0.0) {
      period_sum_s_ += period;
      midpoint_sum_s_ += e.t_s - 0.5 * period;
      ++period_count_;
      last_period_s_ = period;
    }
  }
  last_like_t_[like] = e.t_s;
  like_valid_[like] = true;
  follow_valid_[like] = false;
  last_kind_ = like;
  last_edge_t_ = e.t_s;
  last_direction_ = direction;
  have_edge_ = true;
}

double EncoderVelocityEstimator::sample(double t_s) {
  estimate_t_s_ = t_s;
  if (o_.method == EncoderVelocityMethod::kTickCount) {
    estimate_ = static_cast<double>(count_ - count_at_sample_) * tick_rad_ / o_.sample_time_s;
  } else {
    const double span = o_.method == EncoderVelocityMethod::kLikeEdge ? cycle_rad_ : tick_rad_;
    if (period_count_ > 0) {
      const double period =
          o_.average_within_sample ? period_sum_s_ / period_count_ : last_period_s_;
      estimate_ = last_direction_ * span / period;
      estimate_t_s_ = o_.average_within_sample ? midpoint_sum_s_ / period_count_
                                               : last_edge_t_ - 0.5 * last_period_s_;
    } else if (reversed_) {
      estimate_ = 0.0;
    } else if (o_.decaying_bound && have_edge_ && t_s > last_edge_t_) {
      // No edge: |ω| < the speed that would have produced the next one (𝓜 < 1).
      const bool known_gap =
          o_.method == EncoderVelocityMethod::kLikeEdge && next_gap_cycles_ > 0.0;
      const double gap_rad = known_gap ? next_gap_cycles_ * cycle_rad_ : tick_rad_;
      const double bound = gap_rad / (t_s - last_edge_t_);
      estimate_ = std::copysign(std::min(std::abs(estimate_), bound), estimate_);
    }
  }
  count_at_sample_ = count_;
  period_sum_s_ = 0.0;
  midpoint_sum_s_ = 0.0;
  period_count_ = 0;
  reversed_ = false;
  return estimate_;
}

std::vector<EncoderStudyRow> encoderVelocityStudy(const EncoderStudyOptions& o) {
  o.signal.validate();
  require("EncoderStudyOptions.sample_time_s", o.sample_time_s, Range::positive());
  require("EncoderStudyOptions.settle_s", o.settle_s, Range::nonNegative());
  require("EncoderStudyOptions.duration_s", o.duration_s, Range::above(o.settle_s));
  require("EncoderStudyOptions.ripple", o.ripple, Range::rightOpen(0.0, 1.0));
  require("EncoderStudyOptions.ripple_hz", o.ripple_hz, Range::nonNegative());
  const int cpr = o.signal.slots_per_rev;
  const double h = o.sample_time_s;
  std::vector<EncoderStudyRow> rows;
  for (const double m : o.ticks_per_sample) {
    require("EncoderStudyOptions.ticks_per_sample", m, Range::positive());
    const double w0 = m * kPi / (2.0 * h * cpr);  // eq. 4.1 solved for ω
    const double wf = kTwoPi * o.ripple_hz;
    const double angle0 = 0.123 * kTwoPi / cpr;  // not on an edge
    auto angle = [&](double t) {
      if (o.ripple == 0.0 || wf == 0.0) return angle0 + w0 * t;
      return angle0 + w0 * (t - o.ripple / wf * (std::cos(wf * t) - 1.0));
    };
    auto speed = [&](double t) { return w0 * (1.0 + o.ripple * std::sin(wf * t)); };
    QuadratureSimulator sim(o.signal, o.seed, 0.0, angle0);
    std::array<EncoderVelocityEstimator, 3> est{
        EncoderVelocityEstimator({EncoderVelocityMethod::kTickCount, cpr, h}, sim.levelA(),
                                 sim.levelB()),
        EncoderVelocityEstimator({EncoderVelocityMethod::kAnyEdge, cpr, h}, sim.levelA(),
                                 sim.levelB()),
        EncoderVelocityEstimator({EncoderVelocityMethod::kLikeEdge, cpr, h}, sim.levelA(),
                                 sim.levelB())};
    const int fine = o.ripple > 0.0 ? 20 : 1;  // linear motion is exact at constant speed
    const auto samples = static_cast<long>(std::llround(o.duration_s / h));
    std::array<double, 3> sum2{}, worst{};
    long scored = 0;
    std::vector<QuadratureEdge> edges;
    for (long k = 1; k <= samples; ++k) {
      edges.clear();
      for (int i = 1; i <= fine; ++i) {
        const double t = (static_cast<double>(k - 1) + static_cast<double>(i) / fine) * h;
        sim.advance(t, angle(t), edges);
      }
      const double t = static_cast<double>(k) * h;
      for (auto& e : est) {
        for (const QuadratureEdge& edge : edges) e.edge(edge);
      }
      const double truth = speed(t);
      for (std::size_t j = 0; j < 3; ++j) {
        const double err = 100.0 * (est[j].sample(t) - truth) / w0;
        if (t >= o.settle_s) {
          sum2[j] += err * err;
          worst[j] = std::max(worst[j], std::abs(err));
        }
      }
      if (t >= o.settle_s) ++scored;
    }
    EncoderStudyRow row;
    row.ticks_per_sample = m;
    row.speed_rad_s = w0;
    for (std::size_t j = 0; j < 3; ++j) {
      row.rms_error_pct[j] = std::sqrt(sum2[j] / static_cast<double>(std::max(1L, scored)));
      row.max_error_pct[j] = worst[j];
    }
    rows.push_back(row);
  }
  return rows;
}

}  // namespace rapid::robots

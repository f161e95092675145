// The encoder-velocity study of docs/estimation.md (section 4.2.1), and the bench's low-speed
// speed signal of docs/identification.md: a program, not a test (the claims it prints are
// checked at a smaller scale by tests/robots/estimation_test.cpp).
//
//   build/tests/encoder_study            the quadrature-signal tables (robot-sized encoder)
//   build/tests/encoder_study --bench    like-edge timing on the simulated RAPID bench
#include <cmath>
#include <cstdio>
#include <cstring>
#include <numbers>
#include <vector>

#include "daq/bench_model.h"
#include "daq/sweep.h"
#include "ident/signal.h"
#include "robots/encoder_velocity.h"

namespace {

using rapid::robots::EncoderStudyOptions;
using rapid::robots::EncoderVelocityEstimator;
using rapid::robots::EncoderVelocityMethod;
using rapid::robots::QuadratureEdge;
using rapid::robots::QuadratureSignalModel;
using rapid::robots::QuadratureSimulator;

/// The imperfect signals of Fig. 4.1 on a 100-slot disc read at 100 Hz with a 20 MHz capture
/// clock: A high 45 % of a cycle, B 55 %, B rising 79° after A, each edge ±0.5 % of a cycle.
QuadratureSignalModel robotEncoder() {
  QuadratureSignalModel m;
  m.slots_per_rev = 100;
  m.duty_a = 0.45;
  m.duty_b = 0.55;
  m.phase_b = 0.22;
  m.edge_jitter = 0.005;
  m.clock_hz = 20e6;
  return m;
}

void quadratureTables() {
  EncoderStudyOptions o;
  o.signal = robotEncoder();
  o.sample_time_s = 0.01;
  o.ticks_per_sample = {0.25, 0.5, 0.75, 1.5, 2.5, 3.5, 7.5, 15.5, 31.5, 63.5};
  o.duration_s = 10.0;
  o.settle_s = 1.0;
  for (const double ripple : {0.0, 0.2}) {
    o.ripple = ripple;
    o.ripple_hz = ripple > 0.0 ? 2.0 : 0.0;
    std::printf("\n%s speed%s: RMS (max) error in %% of the mean speed, %d slots, h = %g s\n\n",
                ripple > 0.0 ? "Varying" : "Constant",
                ripple > 0.0 ? " (±20 % at 2 Hz, against the speed at the sample)" : "",
                o.signal.slots_per_rev, o.sample_time_s);
    std::printf(
        "| 𝓜 (eq. 4.1) | speed (rad/s) | tick counting | any-edge timing | like-edge "
        "timing |\n|---|---|---|---|---|\n");
    for (const auto& r : rapid::robots::encoderVelocityStudy(o)) {
      std::printf("| %.2f | %.4f |", r.ticks_per_sample, r.speed_rad_s);
      for (int j = 0; j < 3; ++j) {
        std::printf(" %.3g (%.3g) |", r.rms_error_pct[static_cast<std::size_t>(j)],
                    r.max_error_pct[static_cast<std::size_t>(j)]);
      }
      std::printf("\n");
    }
  }
}

/// The RAPID bench (daq/bench_model.h, its default plant) held at a constant low duty: its
/// 2500-slot encoder sampled at 100 Hz as the bench does, against like-edge timing of the same
/// shaft with an 80 MHz capture clock, on signals as imperfect as robotEncoder()'s (the bench's
/// own encoder has not been measured).
void benchTable() {
  const rapid::daq::BenchPlantParameters bp;
  const double h = 0.01, sub = 2e-5;
  const int cpr = bp.encoder_cpr;
  const double rad_per_count = 2.0 * std::numbers::pi / (4.0 * cpr);
  std::printf(
      "\nRAPID bench model at constant duty, %d-slot encoder, 100 Hz, 5 s after a 3 s "
      "spin-up: RMS error in %% of the true speed\n\n",
      cpr);
  std::printf(
      "| duty | speed (rad/s) | 𝓜 | counts/h | eq. 4.2 on counts | 4th-order on counts "
      "| like-edge timing |\n|---|---|---|---|---|---|---|\n");
  for (const double duty : {0.0116, 0.0125, 0.014, 0.017, 0.02, 0.03, 0.05, 0.1}) {
    rapid::daq::BenchPlant plant(bp, 7);
    plant.hold(duty, 3.0);
    QuadratureSignalModel signal = robotEncoder();
    signal.slots_per_rev = cpr;
    signal.clock_hz = 80e6;
    QuadratureSimulator sim(signal, 7, plant.timeS(), plant.angleRad());
    EncoderVelocityEstimator like({EncoderVelocityMethod::kLikeEdge, cpr, h}, sim.levelA(),
                                  sim.levelB());
    const int n = 500;
    std::vector<double> angle(n), truth(n), like_est(n);
    std::vector<QuadratureEdge> edges;
    const int subs = static_cast<int>(std::lround(h / sub));
    for (int k = 0; k < n; ++k) {
      edges.clear();
      for (int i = 0; i < subs; ++i) {
        plant.hold(duty, sub);
        sim.advance(plant.timeS(), plant.angleRad(), edges);
      }
      for (const auto& e : edges) like.edge(e);
      like_est[static_cast<std::size_t>(k)] = like.sample(plant.timeS());
      angle[static_cast<std::size_t>(k)] =
          std::floor(plant.angleRad() / rad_per_count) * rad_per_count;  // the bench's count
      truth[static_cast<std::size_t>(k)] = plant.speedRadS();
    }
    std::vector<double> eq42(n), fourth(n), diff(n, 0.0);
    rapid::ident::fivePointDerivative(angle, h, eq42);
    rapid::ident::fourthOrderDerivative(angle, h, fourth);
    for (int k = 1; k < n; ++k) {
      diff[static_cast<std::size_t>(k)] =
          (angle[static_cast<std::size_t>(k)] - angle[static_cast<std::size_t>(k - 1)]) / h;
    }
    double mean = 0.0;
    for (const double w : truth) mean += w / n;
    auto rms = [&](const std::vector<double>& est) {
      double s2 = 0.0;
      int used = 0;
      for (int k = 10; k < n - 10; ++k) {
        const auto i = static_cast<std::size_t>(k);
        s2 += (est[i] - truth[i]) * (est[i] - truth[i]);
        ++used;
      }
      return 100.0 * std::sqrt(s2 / used) / std::abs(mean);
    };
    const double m_ticks = mean * h / rad_per_count;
    std::printf("| %.4f | %.4f | %.2f | %.3g | %.3g | %.3g | %.3g |\n", duty, mean, m_ticks,
                rms(diff), rms(eq42), rms(fourth), rms(like_est));
  }
}

/// The identification sweep of section 4.5 (daq/sweep.h defaults) on the same bench: speed
/// errors binned by the true ticks per sample.
void benchSweepTable() {
  const rapid::daq::BenchPlantParameters bp;
  const rapid::daq::Sweep sweep{rapid::daq::SweepOptions{}};
  const std::vector<double> duties = sweep.duties();
  const double h = 1.0 / sweep.options().sample_rate_hz, sub = 2e-5;
  const int cpr = bp.encoder_cpr;
  const double rad_per_count = 2.0 * std::numbers::pi / (4.0 * cpr);
  rapid::daq::BenchPlant plant(bp, 7);
  QuadratureSignalModel signal = robotEncoder();
  signal.slots_per_rev = cpr;
  signal.clock_hz = 80e6;
  QuadratureSimulator sim(signal, 7, plant.timeS(), plant.angleRad());
  EncoderVelocityEstimator like({EncoderVelocityMethod::kLikeEdge, cpr, h}, sim.levelA(),
                                sim.levelB());
  const std::size_t n = duties.size();
  std::vector<double> angle(n), truth(n), time(n), like_est(n);
  std::vector<double> centred_t, centred_w;  // post-processing: each estimate at its midpoint
  std::vector<QuadratureEdge> edges;
  const int subs = static_cast<int>(std::lround(h / sub));
  for (std::size_t k = 0; k < n; ++k) {
    angle[k] = std::floor(plant.angleRad() / rad_per_count) * rad_per_count;
    truth[k] = plant.speedRadS();
    time[k] = plant.timeS();
    like_est[k] = like.sample(plant.timeS());
    if (like.estimateTimeS() < plant.timeS()) {
      centred_t.push_back(like.estimateTimeS());
      centred_w.push_back(like_est[k]);
    }
    edges.clear();
    for (int i = 0; i < subs; ++i) {
      plant.hold(duties[k], sub);
      sim.advance(plant.timeS(), plant.angleRad(), edges);
    }
    for (const auto& e : edges) like.edge(e);
  }
  std::vector<double> eq42(n), fourth(n), centred(n, 0.0);
  rapid::ident::fivePointDerivative(angle, h, eq42);
  rapid::ident::fourthOrderDerivative(angle, h, fourth);
  // Linear interpolation of the centred estimates at the sample times (0 before the first).
  for (std::size_t k = 0, j = 0; k < n; ++k) {
    while (j + 1 < centred_t.size() && centred_t[j + 1] <= time[k]) ++j;
    if (j + 1 < centred_t.size() && centred_t[j] <= time[k]) {
      const double f = (time[k] - centred_t[j]) / (centred_t[j + 1] - centred_t[j]);
      centred[k] = centred_w[j] + f * (centred_w[j + 1] - centred_w[j]);
    }
  }
  std::printf(
      "\nThe section 4.5 sweep (60 s, 6 V peak) on the bench model: RMS speed error "
      "(rad/s) by true ticks per sample\n\n");
  std::printf(
      "| 𝓜 | samples | eq. 4.2 on counts | 4th-order on counts | like-edge, causal | "
      "like-edge, centred |\n|---|---|---|---|---|---|\n");
  const double edges_m[] = {0.0, 1.0, 4.0, 16.0, 64.0, 1e4};
  for (int b = 0; b < 5; ++b) {
    double s42 = 0.0, s4 = 0.0, sl = 0.0, sc = 0.0;
    int used = 0;
    for (std::size_t k = 2; k + 2 < n; ++k) {
      const double m = std::abs(truth[k]) * h / rad_per_count;
      if (m < edges_m[b] || m >= edges_m[b + 1]) continue;
      s42 += (eq42[k] - truth[k]) * (eq42[k] - truth[k]);
      s4 += (fourth[k] - truth[k]) * (fourth[k] - truth[k]);
      sl += (like_est[k] - truth[k]) * (like_est[k] - truth[k]);
      sc += (centred[k] - truth[k]) * (centred[k] - truth[k]);
      ++used;
    }
    if (used == 0) continue;
    std::printf("| %g–%g | %d | %.3g | %.3g | %.3g | %.3g |\n", edges_m[b], edges_m[b + 1], used,
                std::sqrt(s42 / used), std::sqrt(s4 / used), std::sqrt(sl / used),
                std::sqrt(sc / used));
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc > 2 || (argc == 2 && std::strcmp(argv[1], "--bench") != 0)) {
    std::fprintf(stderr, "usage: encoder_study [--bench]\n");
    return 2;
  }
  if (argc == 2) {
    benchTable();
    benchSweepTable();
  } else {
    quadratureTables();
  }
  return 0;
}

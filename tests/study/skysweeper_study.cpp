// Two studies of docs/skysweeper.md, a program, not a test:
// 1. What the Ṡν term of eq. 2.65 is worth: each configuration whose basis depends on q, swung
//    for 1 s with the motor coasting and no rolling resistance, once with the completed equation
//    and once as the seed prints (2.67); energy should stay constant
//    (tests/robots/skysweeper_test.cpp checks the same at fixed thresholds).
// 2. How much margin the backflip's open-loop swing duties have: the outcome of two flips for a
//    grid of flip A and flip B duties around the tuned 0.2 and 0.22.
// 3. Swing & roll: how far one roll goes for each time clamp 1 pivots before it rolls.
//
//   build/tests/skysweeper_study
#include <cmath>
#include <cstdio>
#include <iterator>
#include <string>

#include "robots/skysweeper.h"
#include "robots/skysweeper_sim.h"

int main() {
  using namespace rapid::robots;
  constexpr double kPi = 3.14159265358979323846;
  const SkySweeperModel m(skySweeperPrototype());
  const double l = m.parameters().half_length_m;
  std::printf(
      "| configuration | energy drift over 1 s, eq. 2.65 with SᵀMṠν | as printed (2.67) | "
      "relative change of q̈ at the start |\n|---|---|---|---|\n");
  for (const char* name : {"OR", "OP", "RP", "PR", "RR"}) {
    const ClampConfig c = parseClampConfig(name);
    SkyVec q;
    q << 0.0, 0.0, 0.9, 0.0, kPi - 0.5;
    if (c.clamp1 != ClampState::kOpen) {
      q(4) = kPi - 0.9;  // both clamps on the cable: the V
    } else {
      q(1) = 2.0 * l * (std::cos(q(2)) + std::cos(q(4)));  // hanging from clamp 2
    }
    const SkyBasis s = m.nullSpaceBasis(c, q);
    const SkyVec qd0 = s * Eigen::VectorXd::LinSpaced(s.cols(), 0.5, 2.0);
    double drift[2] = {0.0, 0.0};
    for (const bool full : {true, false}) {
      SkyVec x = q, v = qd0;
      const double e0 = m.kineticEnergy(x, v) + m.potentialEnergy(x);
      auto f = [&](const SkyVec& a, const SkyVec& b) {
        return m.dynamics(c, a, b, {0.0, true}, false, full).qdd;
      };
      const double h = 1e-3;  // RK4
      for (int k = 0; k < 1000; ++k) {
        const SkyVec a1 = f(x, v);
        const SkyVec x2 = x + 0.5 * h * v, v2 = v + 0.5 * h * a1;
        const SkyVec a2 = f(x2, v2);
        const SkyVec x3 = x + 0.5 * h * v2, v3 = v + 0.5 * h * a2;
        const SkyVec a3 = f(x3, v3);
        const SkyVec x4 = x + h * v3, v4 = v + h * a3;
        const SkyVec a4 = f(x4, v4);
        x += h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4);
        v += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
        drift[full ? 0 : 1] = std::max(drift[full ? 0 : 1],
                                       std::abs(m.kineticEnergy(x, v) + m.potentialEnergy(x) - e0));
      }
    }
    const SkyVec a = m.dynamics(c, q, qd0, {0.0, true}, false, true).qdd;
    const SkyVec b = m.dynamics(c, q, qd0, {0.0, true}, false, false).qdd;
    std::printf("| %s | %.2g J | %.2g J | %.2g |\n", name, drift[0], drift[1],
                (a - b).norm() / a.norm());
  }

  std::printf(
      "\nBackflip, 2 flips, default sensors: outcome by swing duty (flip A down, flip B "
      "across)\n\n| A \\ B |");
  const double duties[] = {0.1, 0.15, 0.2, 0.22, 0.25, 0.3};
  for (const double b : duties) std::printf(" %.2f |", b);
  std::printf("\n|---|");
  for (std::size_t i = 0; i < std::size(duties); ++i) std::printf("---|");
  std::printf("\n");
  for (const double a : duties) {
    std::printf("| %.2f |", a);
    for (const double b : duties) {
      SkySimOptions o;
      o.maneuver = SkyManeuver::kBackflip;
      o.cycles = 2;
      o.tuning.flip_swing_duty = a;
      o.tuning.flip_swing_duty_b = b;
      const SkySimResult r = simulateSkySweeper(m, o);
      const char* outcome = r.reached                                             ? "ok"
                            : r.reason.find("struck") != std::string::npos        ? "struck"
                            : r.reason.find("folded") != std::string::npos        ? "folded"
                            : r.reason.find("did not reach") != std::string::npos ? "short"
                                                                                  : "missed";
      std::printf(" %s |", outcome);
    }
    std::printf("\n");
  }

  std::printf(
      "\nSwing & roll, one roll: travel by pivot time before clamp 1 rolls\n\n"
      "| pivot time (s) | travel (m) | reached |\n|---|---|---|\n");
  for (const double release : {0.3, 0.35, 0.4, 0.45, 0.5, 0.6}) {
    SkySimOptions o;
    o.maneuver = SkyManeuver::kSwingAndRoll;
    o.tuning.roll_release_s = release;
    const SkySimResult r = simulateSkySweeper(m, o);
    std::printf("| %.2f | %.3f | %s |\n", release, r.travel_m, r.reached ? "yes" : "no");
  }
  return 0;
}

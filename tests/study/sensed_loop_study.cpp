// The balancing designs' discrete closed loops with the sensing's lags in them (docs/
// estimation.md, "Why the sensed loops failed"): the largest |z| of each gain-schedule point's
// linear closed loop when the controller sees the true state, and when it sees
//   raw      the gyro as it comes and each joint's rate as the backward difference of its reading
//            (the sensing before this study),
//   mixed    the gyro through the 60 rad/s low-pass of section 4.1 but the joint rates not,
//   one-lp   the gyro and every joint rate through the same low-pass (the sensing now).
// An absolute rate is the gyro's plus the joint rates below it (section 4.4); the study models
// the differenced rates exactly (q(k) − q(k−1))/h and the low-pass as y += μ(x − y). Switchblade's
// rotation joint α − θ is exact (behind 192:1); its tread joint's like-edge timed rate is
// modelled as a difference (both report the mean over the last period). A program, not a test:
//   build/tests/sensed_loop_study
#include <cstdio>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "robots/control.h"
#include "robots/robot_eval.h"
#include "robots/switchblade.h"
#include "robots/switchbot.h"

namespace {

using namespace rapid::robots;

enum class Sensing { kTruth, kRaw, kMixed, kOneLowPass };

/// Largest |z| of the loop u = K_q q + K_v v̂ on the c2d model at (q_r*, u*). v̂ = E·g + D·Δq/h
/// with g the gyro-derived rates (E picks the tilt's) and D the measured joints' differences.
double spectralRadius(const ReducedSystem& red, const GainPoint& g, double h,
                      const Eigen::MatrixXd& e, const Eigen::MatrixXd& d, Sensing sensing) {
  const Equilibrium eq = red.equilibriumInput(g.qr);
  const Linearization lin = red.linearize(g.qr, eq.u);
  const DiscreteSystem sys = c2d(lin.a, lin.b, h);
  const auto n = static_cast<int>(g.qr.size());
  const Eigen::MatrixXd kq = g.k.leftCols(n), kv = g.k.middleCols(n, n);
  if (sensing == Sensing::kTruth)
    return eigenvalues(sys.phi + sys.gamma * g.k).cwiseAbs().maxCoeff();
  const double mu = h / (1.0 / 60.0 + h);  // section 4.1's 60 rad/s low-pass
  // z = [q, q̇, q(k−1), w(k−1)]: w is the low-passed rate vector.
  const int m = 4 * n;
  const Eigen::MatrixXd i = Eigen::MatrixXd::Identity(n, n), o = Eigen::MatrixXd::Zero(n, n);
  auto rows = [&](const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, const Eigen::MatrixXd& c,
                  const Eigen::MatrixXd& w) {
    Eigen::MatrixXd r(n, m);
    r << a, b, c, w;
    return r;
  };
  const Eigen::MatrixXd diff = rows(d / h, o, -d / h, o);  // D Δq / h
  Eigen::MatrixXd rate, w_next = rows(o, o, o, o);         // w unused: no mode
  switch (sensing) {
    case Sensing::kRaw:
      rate = diff + rows(o, e, o, o);
      break;
    case Sensing::kMixed:
      w_next = rows(o, mu * i, o, (1.0 - mu) * i);  // the gyro low-passed
      rate = diff + e * w_next;
      break;
    default:
      w_next = diff + rows(o, e, o, o);  // every rate through the one low-pass
      w_next = mu * w_next + rows(o, o, o, (1.0 - mu) * i);
      rate = w_next;
      break;
  }
  const Eigen::MatrixXd u = kq * rows(i, o, o, o) + kv * rate;
  Eigen::MatrixXd x(2 * n, m);
  x << Eigen::MatrixXd::Identity(2 * n, 2 * n), Eigen::MatrixXd::Zero(2 * n, 2 * n);
  Eigen::MatrixXd loop(m, m);
  loop << sys.phi * x + sys.gamma * u, rows(i, o, o, o), w_next;
  return eigenvalues(loop).cwiseAbs().maxCoeff();
}

void row(const char* name, const ReducedSystem& red, const ScheduledController& c,
         const Eigen::MatrixXd& e, const Eigen::MatrixXd& d) {
  std::printf("| %s |", name);
  for (const Sensing s : {Sensing::kTruth, Sensing::kRaw, Sensing::kMixed, Sensing::kOneLowPass}) {
    double worst = 0.0;
    for (const GainPoint& g : c.points) {
      worst = std::max(worst, spectralRadius(red, g, c.sample_time_s, e, d, s));
    }
    std::printf(" %.4f |", worst);
  }
  std::printf("\n");
}

std::string params(const char* file) {
  return std::string(RAPID_SOURCE_DIR) + "/robots/params/" + file;
}

}  // namespace

int main() {
  std::printf(
      "Largest |z| over each design's schedule points (< 1: stable), h = 0.01 s\n\n"
      "| design | true state | raw | mixed | one low-pass |\n|---|---|---|---|---|\n");
  // Switchblade q_r = (φ, α, θ): θ̇ gyro, α̇ = θ̇ + exact α̇ − θ̇, φ̇ = α̇ + Δ(φ − α)/h.
  Eigen::MatrixXd e3 = Eigen::MatrixXd::Zero(3, 3), d3 = Eigen::MatrixXd::Zero(3, 3);
  e3(0, 1) = e3(1, 1) = e3(2, 2) = 1.0;  // exactly known rates enter like the gyro's
  d3(0, 0) = 1.0;
  d3(0, 1) = -1.0;
  const SwitchbladeBalanceModel v(
      switchbladeVParametersFrom(readRobotParameterFile(params("switchblade-v.json"))),
      BalanceMode::kV);
  const SwitchbladeBalanceModel c(
      switchbladeCParametersFrom(readRobotParameterFile(params("switchblade-c.json"))),
      BalanceMode::kC);
  row("Switchblade V (upright)", v.reduced(), designVBalance(v), e3, d3);
  row("Switchblade C (c-rotate, 7 points)", c.reduced(), designCBalance(c), e3, d3);
  // Switchbot q_r = (φ, α, γ, θ): every rate = θ̇ + Δ(q_i − θ)/h.
  Eigen::MatrixXd e4 = Eigen::MatrixXd::Zero(4, 4);
  e4.col(3).setOnes();
  const Eigen::MatrixXd d4 = Eigen::MatrixXd::Identity(4, 4) - e4;
  const SwitchbotParameters sb =
      switchbotParametersFrom(readRobotParameterFile(params("switchbot.json")));
  const Switchbot4Model full(sb), half(sb, true);
  row("Switchbot stand (6 points)", full.reduced(), designStand(full), e4, d4);
  row("Switchbot moonwalk, half model (5 points)", half.reduced(), designMoonwalk(half), e4, d4);
  return 0;
}

// The robot simulations' right-hand sides and steps do not touch the heap (issue 15). Every heap
// allocation of this program is counted: operator new is replaced, and malloc, calloc and realloc
// are wrapped by the linker (-Wl,--wrap, tests/CMakeLists.txt), because Eigen allocates with
// std::malloc, which a replaced operator new does not see. Its own executable so the wrapping
// touches no other suite.
#include <gtest/gtest.h>

#include <atomic>
#include <cstddef>
#include <cstdlib>
#include <new>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "robots/backlash.h"
#include "robots/lagrangian.h"
#include "robots/lagrangian_switched.h"
#include "robots/mip.h"
#include "robots/mip_sim.h"
#include "robots/projected_dynamics.h"
#include "robots/robot_eval.h"
#include "robots/skysweeper.h"
#include "robots/switchblade.h"
#include "robots/switchbot.h"
#include "robots/switched_sim.h"

namespace {
std::atomic<long> g_allocations{0};
}  // namespace

extern "C" {
void* __real_malloc(std::size_t size);
void* __real_calloc(std::size_t count, std::size_t size);
void* __real_realloc(void* p, std::size_t size);
void* __wrap_malloc(std::size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __real_malloc(size);
}
void* __wrap_calloc(std::size_t count, std::size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __real_calloc(count, size);
}
void* __wrap_realloc(void* p, std::size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __real_realloc(p, size);
}
}

// This is the replacement allocator: its delete frees what its new took from malloc (GCC's
// -Wmismatched-new-delete cannot see that at -O1, the sanitizer build).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void* operator new(std::size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = __real_malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) {
  return ::operator new(size);
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete[](void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::size_t) noexcept {
  std::free(p);
}
#pragma GCC diagnostic pop

namespace rapid::robots {
namespace {

/// Heap allocations made by f().
template <class F>
long allocationsOf(F&& f) {
  const long before = g_allocations.load();
  f();
  return g_allocations.load() - before;
}

TEST(NoHeap, TheCounterSeesEigenAndNew) {
  // The counter itself: a dynamic Eigen vector and a std::string beyond the small buffer.
  EXPECT_GE(allocationsOf([] {
              Eigen::VectorXd v = Eigen::VectorXd::Ones(100);
              EXPECT_EQ(v.sum(), 100.0);
            }),
            1);
  EXPECT_GE(allocationsOf([] {
              std::string s(200, 'x');
              EXPECT_EQ(s.size(), 200u);
            }),
            1);
}

TEST(NoHeap, MipRightHandSide) {
  const MipModel model(eyeFlingParameters());
  Eigen::Vector4d x(0.3, 0.2, -1.0, 0.5), acc = Eigen::Vector4d::Zero();
  const long n = allocationsOf([&] {
    for (int i = 0; i < 1000; ++i) {
      x(1) = 0.2 * std::sin(0.01 * i);
      acc += model.derivative(x, 0.3, i % 2 == 0 ? 0.0 : 2.0);  // with and without a push
    }
  });
  EXPECT_EQ(n, 0);
  EXPECT_TRUE(acc.allFinite());
}

TEST(NoHeap, MipClosedLoopAllocatesNothingPerStep) {
  // The result's sample vector is reserved once; a run ten times longer allocates no more.
  const MipModel model(eyeFlingParameters());
  const MipController c = designMipController(model);
  for (const bool ideal : {true, false}) {
    for (const MipScenario scenario : {MipScenario::kTilt, MipScenario::kPush}) {
      MipSimOptions o;
      o.scenario = scenario;
      o.ideal_sensors = ideal;
      o.duration_s = 1.0;
      const long short_run = allocationsOf([&] { EXPECT_FALSE(simulateMip(model, c, o).fell); });
      o.duration_s = 10.0;
      const long long_run = allocationsOf([&] { EXPECT_FALSE(simulateMip(model, c, o).fell); });
      EXPECT_EQ(long_run, short_run) << "ideal " << ideal << ", " << scenarioName(scenario);
    }
  }
}

TEST(NoHeap, EngineMassAndBiasCompiledAndRuntimeSized) {
  // Switchbot with both legs (7 coordinates, Dof<7>: the compiled kernel) and a runtime-sized
  // declaration of a double pendulum (the generic pass), both returning std::array poses.
  const Switchbot7Model bot(switchbotParametersFrom(
      readRobotParameterFile(std::string(RAPID_SOURCE_DIR) + "/robots/params/switchbot.json")));
  auto pendulum = [](const auto& q) {
    using std::cos;
    using std::sin;
    using S = typename std::decay_t<decltype(q)>::Scalar;
    const S x1 = sin(q(0)), y1 = -cos(q(0));
    return std::array<PlanarPose<S>, 2>{
        {{x1, y1, q(0)}, {x1 + sin(q(0) + q(1)), y1 - cos(q(0) + q(1)), q(0) + q(1)}}};
  };
  const LagrangianSystem runtime(2, {{"upper", 1.0, 0.1}, {"lower", 0.5, 0.05}}, pendulum);
  for (const LagrangianSystem* system : {&bot.system(), &runtime}) {
    const int n = system->dof();
    DofVector q = DofVector::LinSpaced(n, 0.1, 0.7), qd = DofVector::LinSpaced(n, -1.0, 1.0);
    DofMatrix m;
    DofVector f;
    double trace = 0.0;
    const long count = allocationsOf([&] {
      for (int i = 0; i < 200; ++i) {
        q(0) = 0.001 * i;
        system->massAndBias(q, qd, m, f);
        trace += m.trace() + f.sum();
      }
    });
    EXPECT_EQ(count, 0) << n << " coordinates";
    EXPECT_TRUE(std::isfinite(trace));
  }
}

std::string params(const char* name) {
  return std::string(RAPID_SOURCE_DIR) + "/robots/params/" + name;
}

/// Steps `plant` from `s` for 300 steps of 1 ms under a duty varying on every motor, then checks
/// that neither the steps (RK4 and resolve) nor the allocation-free accelerations touched the heap.
void expectStepsWithoutHeap(const SwitchedSystem& plant, SwitchedState s, const char* what,
                            bool expect_switching) {
  const int nu = plant.system().inputCount();
  Eigen::VectorXd u = Eigen::VectorXd::Zero(nu);
  const Eigen::VectorXd none(0);
  DofVector qdd;
  long mode_changes = 0;
  double sum = 0.0;
  const long count = allocationsOf([&] {
    for (int i = 0; i < 300; ++i) {
      for (int k = 0; k < nu; ++k) u(k) = 0.6 * std::sin(0.05 * i + k);
      mode_changes += plant.step(s, u, none, 0.001).mode_changes;
      plant.accelerations(s, s.q, s.qd, u, none, qdd);
      sum += qdd.sum() + plant.velocityResidual(s);
    }
  });
  EXPECT_EQ(count, 0) << what;
  EXPECT_TRUE(std::isfinite(sum)) << what;
  if (expect_switching) {
    EXPECT_GT(mode_changes, 0) << what;
  }
}

TEST(NoHeap, SwitchedPlatformsStepAllocatesNothing) {
  // Every switched platform's plant, each kind of switching exercised: Switchblade V (tread
  // contact), C (no-slip only), perching (two stiction pairs), Switchbot 4-DOF (knee contact) and
  // 7-DOF (Udwadia-Kalaba loop constraint), the MIP with backlash.
  constexpr double kPi = 3.14159265358979323846;
  const SwitchbladeBalanceModel v(
      switchbladeVParametersFrom(readRobotParameterFile(params("switchblade-v.json"))),
      BalanceMode::kV);
  expectStepsWithoutHeap(v.plant(),
                         v.plant().restState(v.fullPositions({0.0, kPi / 2, -0.26}), true),
                         "Switchblade V", true);
  const SwitchbladeBalanceModel c(
      switchbladeCParametersFrom(readRobotParameterFile(params("switchblade-c.json"))),
      BalanceMode::kC);
  expectStepsWithoutHeap(c.plant(), c.plant().restState(c.fullPositions({0.0, 0.1, 0.2}), false),
                         "Switchblade C", false);
  const SwitchbladePerchModel perch(
      switchbladePerchParametersFrom(readRobotParameterFile(params("switchblade-perch.json"))));
  expectStepsWithoutHeap(perch.plant(),
                         perch.plant().restState(perch.fullPositions({0.3, 2.6, 1.4}), true),
                         "Switchblade perching", true);
  const SwitchbotParameters bot =
      switchbotParametersFrom(readRobotParameterFile(params("switchbot.json")));
  const Switchbot4Model four(bot);
  expectStepsWithoutHeap(
      four.plant(),
      four.plant().restState(four.fullPositions(Eigen::Vector4d(0.0, kPi / 2, -1.0, -kPi / 2)),
                             true),
      "Switchbot 4-DOF", true);
  const Switchbot7Model seven(bot);
  expectStepsWithoutHeap(seven.plant(), seven.plant().restState(Eigen::VectorXd::Zero(7), false),
                         "Switchbot 7-DOF", false);
  const MipModel mip(eyeFlingParameters());
  const SwitchedSystem backlash = mipBacklashPlant(mip, kPi / 180.0);
  expectStepsWithoutHeap(backlash, backlash.restState(Eigen::Vector4d(0.0, 0.0, 0.0, 0.05), true),
                         "MIP with backlash", true);
}

TEST(NoHeap, SwitchedClosedLoopAllocatesNothingPerIntegratorStep) {
  // The loop allocates per control period (the law's duty, the recorded sample), never per RK4
  // step: four times the steps per period, the same count.
  const SwitchbladeBalanceModel v(
      switchbladeVParametersFrom(readRobotParameterFile(params("switchblade-v.json"))),
      BalanceMode::kV);
  const ScheduledController design = designVBalance(v);
  const GainPoint g = design.points.front();
  const ControlLaw law = [&g](double, const Measurement& m, Eigen::VectorXd&) {
    Eigen::VectorXd x(6);
    x << m.q.tail<3>() - g.qr, m.qd.tail<3>();
    return Eigen::VectorXd(g.k * x + g.u);
  };
  const SwitchedState s0 =
      v.plant().restState(v.fullPositions({0.0, 3.14159265358979323846 / 2, -0.26}), true);
  auto allocations = [&](int substeps) {
    ClosedLoopOptions o;
    o.duration_s = 1.0;
    o.substeps = substeps;
    return allocationsOf([&] { EXPECT_GT(runClosedLoop(v.plant(), s0, law, o).mode_changes, 0); });
  };
  (void)allocations(10);  // first-use allocations (e.g. the duty's static storage) out of the way
  EXPECT_EQ(allocations(40), allocations(10));
}

TEST(NoHeap, SkySweeperRightHandSideAndProjections) {
  // Every clamp configuration: the dynamics with multipliers, the simulation's accelerations, the
  // basis and the drift projection of each control period.
  const SkySweeperModel model(skySweeperPrototype());
  SkyVec q;
  q << 0.0, 0.0, 0.9, 2.1, 3.14159265358979323846 - 0.9;
  double sum = 0.0;
  for (const ClampConfig c : allClampConfigs()) {
    const long count = allocationsOf([&] {
      for (int i = 0; i < 50; ++i) {
        q(3) = 2.1 + 0.01 * i;
        const SkyBasis s = model.nullSpaceBasis(c, q);
        const SkyVec qd =
            s * Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 5, 1>::LinSpaced(s.cols(), 0.2, 1.0);
        const SkySweeperDynamics d = model.dynamics(c, q, qd, {0.4, false});
        const SkyVec a = model.accelerations(c, q, qd, {0.4, false});
        const SkyVec v = inelasticSwitchVelocity(model.massMatrix(q), s, qd, 0.85);
        sum += d.qdd.sum() + d.lambda.sum() + a.sum() + v.sum();
      }
    });
    EXPECT_EQ(count, 0) << clampConfigName(c);
  }
  EXPECT_TRUE(std::isfinite(sum));
}

}  // namespace
}  // namespace rapid::robots

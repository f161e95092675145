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

#include <Eigen/Dense>

#include "robots/lagrangian.h"
#include "robots/mip.h"
#include "robots/mip_sim.h"
#include "robots/robot_eval.h"
#include "robots/switchbot.h"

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

}  // namespace
}  // namespace rapid::robots

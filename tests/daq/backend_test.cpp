// The sim and replay backends on their own: life-cycle errors, and the sim's readings against
// the plant's truth (the plant itself is tested with the bench model).

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "daq/backend_replay.h"
#include "daq/backend_sim.h"

namespace rapid::daq {
namespace {

using ::testing::HasSubstr;

TEST(SimBackend, LifeCycleErrorsAreDeviceErrors) {
  SimBackend sim({});
  EXPECT_THROW((void)sim.read(), DeviceError);
  EXPECT_THROW(sim.start(), DeviceError) << "start before configure";
  EXPECT_THROW(sim.configure({0.0}), DeviceError);
  sim.configure({100.0});
  sim.start();
  EXPECT_NO_THROW(sim.stop());
  EXPECT_NO_THROW(sim.stop()) << "idempotent";
}

TEST(SimBackend, InvalidPlantIsRefusedAtConstruction) {
  SimBackendOptions o;
  o.plant.r_ohm = -1.0;
  EXPECT_THROW(SimBackend{o}, std::invalid_argument);
}

TEST(SimBackend, ReadingsFollowThePlantAtNominalTickTimes) {
  SimBackendOptions o;
  o.seed = 11;
  SimBackend sim(o);
  sim.configure({100.0});
  sim.start();
  const double counts_per_rad = 4.0 * o.plant.encoder_cpr / (2.0 * std::numbers::pi);
  const BenchPlant* plant = sim.plant();
  ASSERT_NE(plant, nullptr);
  for (int k = 0; k < 300; ++k) {
    const Sample s = sim.read();
    EXPECT_DOUBLE_EQ(s.time_s, k * 0.01);
    EXPECT_EQ(s.duty, 0.0);
    // Encoder: floor of the true angle in counts (quantised, never off by more than a count).
    EXPECT_NEAR(static_cast<double>(s.encoder_counts), plant->angleRad() * counts_per_rad, 1.0);
    EXPECT_NEAR(s.supply_v, o.plant.supply_nominal_v, 0.5);
    sim.write(0.6);
  }
  EXPECT_GT(plant->speedRadS(), 1.0) << "60 % duty for 3 s spins the disc up";
  TrialMetadata m;
  sim.describe(m);
  EXPECT_EQ(m.get("backend"), "sim");
  EXPECT_EQ(m.get("sim_seed"), "11");
}

TEST(ReplayBackend, ReturnsRecordedRowsAndStopsAtTheEnd) {
  Trial t;
  t.metadata.set("sample_rate_hz", "50");
  t.metadata.set("motor", "M");
  t.metadata.set("aborted", "old reason");
  for (int i = 0; i < 3; ++i) t.append({i * 0.02, 0.1 * i, 9.0 + i, 0.5 * i, 10 * i});
  ReplayBackend r(t, "rec.csv");
  const auto caps = r.capabilities();
  EXPECT_EQ(caps.fixed_sample_rate_hz, 50.0);
  EXPECT_EQ(caps.max_ticks, 3U);
  EXPECT_FALSE(caps.needs_wall_clock);
  EXPECT_THROW(r.configure({100.0}), DeviceError);
  r.configure({50.0});
  r.start();
  for (int i = 0; i < 3; ++i) {
    const Sample s = r.read();
    EXPECT_DOUBLE_EQ(s.supply_v, 9.0 + i);
    EXPECT_EQ(s.encoder_counts, 10 * i);
    r.write(0.1 * i);
  }
  EXPECT_THAT([&] { (void)r.read(); },
              ::testing::ThrowsMessage<DeviceError>(HasSubstr("end of recording after 3 rows")));
  TrialMetadata m;
  r.describe(m);
  EXPECT_EQ(m.get("motor"), "M");
  EXPECT_EQ(m.get("aborted"), "old reason") << "a replay of an aborted run is still cut short";
  EXPECT_EQ(m.get("replay_source"), "rec.csv");
  EXPECT_EQ(m.get("backend"), "replay");
  EXPECT_FALSE(m.get("source_backend").has_value()) << "the recording named no backend";
}

}  // namespace
}  // namespace rapid::daq

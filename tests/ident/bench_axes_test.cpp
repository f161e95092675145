// The fast part of the bench-axes study (tests/study/ident_study.cpp axes, docs/identification.md
// "Any bench"): the hardest value of each axis, one seed each, identified as `rapid identify`
// does (the trial's metadata: current filter, inductance), against the plant's truth.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "daq/sweep.h"
#include "ident/motor_fit.h"
#include "tests/study/bench_axes.h"

namespace rapid::ident {
namespace {

using study::BenchCase;

struct Target {
  const char* name;
  double truth, estimate, se, target;
};

void expectOnTarget(const BenchCase& c, std::uint64_t seed) {
  daq::BenchPlant plant(c.plant, seed);
  const daq::Trial t =
      daq::simulateTrial(plant, daq::Sweep(c.sweep).duties(), c.sweep.sample_rate_hz);
  const FitInput in{t.time_s,           t.duty,           t.supply_v,
                    t.current_a,        t.encoder_counts, c.sweep.sample_rate_hz,
                    c.plant.encoder_cpr};
  FitOptions o;
  o.current_filter_hz = std::stod(*t.metadata.get("current_filter_hz"));
  o.inductance_h = std::stod(*t.metadata.get("motor_inductance_h"));
  const FitReport r = identifyMotor(in, o);
  const Target targets[] = {{"r", c.plant.r_ohm, r.r_ohm.value, r.r_ohm.se, 0.005},
                            {"k", c.plant.k_nm_per_a, r.k_nm_per_a.value, r.k_nm_per_a.se, 0.005},
                            {"J_S", c.plant.js_kgm2, r.js_kgm2.value, r.js_kgm2.se, 0.01},
                            {"b", c.plant.b_nm_s, r.b_nm_s.value, r.b_nm_s.se, 0.05},
                            {"c_S", c.plant.cs_nm, r.cs_nm.value, r.cs_nm.se, 0.05}};
  for (const Target& p : targets) {
    const double err = std::abs(p.estimate - p.truth);
    // The accuracy target where the trial is precise enough for it, and always within a few
    // reported standard errors of the truth.
    if (3.0 * p.se < p.target * p.truth) {
      EXPECT_LT(err, p.target * p.truth) << c.axis << " " << c.value << ": " << p.name;
    }
    EXPECT_LT(err, 4.0 * p.se) << c.axis << " " << c.value << ": " << p.name;
  }
}

TEST(BenchAxes, TheHardestValueOfEachAxisMeetsTheTargets) {
  for (const BenchCase& c :
       {study::rateCase(50.0), study::rateCase(1000.0), study::encoderCase(500),
        study::supplyCase(48.0), study::smallCurrentCase(), study::largeCurrentCase(),
        study::inductanceCase(0.5), study::inductanceCase(0.5, 1000.0), study::stictionCase(3.0),
        study::durationCase(20.0)}) {
    expectOnTarget(c, 11);
  }
}

TEST(BenchAxes, AnUnmodelledInductanceIsNamedWithItsEffect) {
  const BenchCase c = study::defaultBench();
  daq::BenchPlant plant(c.plant, 1);
  const daq::Trial t = daq::simulateTrial(plant, daq::Sweep(c.sweep).duties(), 100.0);
  const FitInput in{t.time_s, t.duty, t.supply_v, t.current_a, t.encoder_counts, 100.0, 2500};
  const FitReport without = identifyMotor(in, {});
  bool named = false;
  for (const std::string& w : without.warnings) named |= w.find("inductance") != std::string::npos;
  EXPECT_TRUE(named);
  FitOptions with;
  with.inductance_h = c.plant.inductance_h;
  for (const std::string& w : identifyMotor(in, with).warnings) {
    EXPECT_EQ(w.find("inductance"), std::string::npos) << w;
  }
}

}  // namespace
}  // namespace rapid::ident

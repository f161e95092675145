#pragma once
// A check shared by the platforms' sensing tests: a run through the sensor models differs from
// the true state's, differs between seeds, and is the same for the same seed.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstddef>

#include "robots/switched_sim.h"

namespace rapid::robots {

/// `a` and `b` ran with one seed, `other` with another, `ideal` on the true state.
inline void expectSensedAndReproducible(const ScenarioResult& ideal, const ScenarioResult& a,
                                        const ScenarioResult& b, const ScenarioResult& other) {
  ASSERT_EQ(a.run.samples.size(), ideal.run.samples.size());
  ASSERT_EQ(a.run.samples.size(), b.run.samples.size());
  ASSERT_EQ(a.run.samples.size(), other.run.samples.size());
  double from_ideal = 0.0, from_seed = 0.0, same_seed = 0.0;
  for (std::size_t i = 0; i < a.run.samples.size(); ++i) {
    from_ideal = std::max(from_ideal, (a.run.samples[i].u - ideal.run.samples[i].u).norm());
    from_seed = std::max(from_seed, (a.run.samples[i].u - other.run.samples[i].u).norm());
    same_seed = std::max(same_seed, (a.run.samples[i].u - b.run.samples[i].u).norm());
  }
  EXPECT_GT(from_ideal, 1e-3);  // the controller saw the sensors, not the truth
  EXPECT_GT(from_seed, 1e-3);   // and their noise
  EXPECT_EQ(same_seed, 0.0);    // reproducible from its seed
}

}  // namespace rapid::robots

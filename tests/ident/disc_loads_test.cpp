#include "ident/disc_loads.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <set>
#include <stdexcept>
#include <utility>

#include "base/error.h"

namespace rapid::ident {
namespace {

// The M8 x 60 bolt and M8 nuts of mechanical/rapid_params.scad, in SI units.
BoltNutGeometry m8() {
  BoltNutGeometry g;
  g.hole_count = 8;
  g.max_nuts_per_bolt = 3;
  g.disc_radius_m = 0.02625;
  g.hole_depth_m = 0.010;
  g.bolt_length_m = 0.060;
  g.bolt_pitch_diameter_m = 0.007188;
  g.bolt_head_af_m = 0.013;
  g.bolt_head_height_m = 0.0053;
  g.nut_af_m = 0.013;
  g.nut_height_m = 0.0068;
  g.steel_density_kg_m3 = 7850;
  return g;
}

// Independent calculation: slice the radial axis into thin slabs; a slab of cross-section area A
// and second moment ∫y²dA (about the bolt axis, in the direction tangent to rotation) at radius x
// contributes ρ·dx·(A·x² + ∫y²dA). ∫y²dA of a hexagon is obtained by 2-D midpoint quadrature over
// its cross-section, not from the closed form. The hexagons' own-inertia terms are 0.08 % (head)
// and 0.3 % (nut) of the totals, so the 1e-4 tolerance checks them too.
struct Section {
  double area = 0.0, iyy = 0.0;
};
Section hexSection(double s, double hole_d, double step) {
  Section out;
  const double half = s / std::sqrt(3.0);  // circumradius
  for (double y = -half + step / 2; y < half; y += step) {
    for (double z = -half + step / 2; z < half; z += step) {
      bool inside = y * y + z * z >= hole_d * hole_d / 4.0;
      for (int k = 0; k < 3 && inside; ++k) {
        const double a = 0.3 + k * std::numbers::pi / 3.0;  // arbitrary orientation
        inside = std::abs(y * std::cos(a) + z * std::sin(a)) <= s / 2.0;
      }
      if (inside) {
        out.area += step * step;
        out.iyy += y * y * step * step;
      }
    }
  }
  return out;
}
Section circleSection(double d, double step) {
  Section out;
  for (double y = -d / 2 + step / 2; y < d / 2; y += step) {
    for (double z = -d / 2 + step / 2; z < d / 2; z += step) {
      if (y * y + z * z <= d * d / 4.0) {
        out.area += step * step;
        out.iyy += y * y * step * step;
      }
    }
  }
  return out;
}
double sliced(const Section& sec, double rho, double x0, double x1) {
  // exact in x: ∫ (A x² + Iyy) dx
  return rho * (sec.area * (x1 * x1 * x1 - x0 * x0 * x0) / 3.0 + sec.iyy * (x1 - x0));
}

TEST(DiscLoads, BoltAndNutInertiaMatchSlicedIntegration) {
  const BoltNutGeometry g = m8();
  const BoltNutInertia got = boltNutInertia(g);
  const double step = 2e-5;
  const double rho = g.steel_density_kg_m3;
  const double tip = g.disc_radius_m - g.hole_depth_m;
  const double under = tip + g.bolt_length_m;
  const Section shank = circleSection(g.bolt_pitch_diameter_m, step);
  const Section head = hexSection(g.bolt_head_af_m, 0.0, step);
  const Section nut = hexSection(g.nut_af_m, g.bolt_pitch_diameter_m, step);
  const double jbolt =
      sliced(shank, rho, tip, under) + sliced(head, rho, under, under + g.bolt_head_height_m);
  EXPECT_NEAR(got.jbolt_kgm2, jbolt, 1e-4 * jbolt);
  EXPECT_NEAR(got.bolt_geometric_mass_kg,
              rho * (shank.area * g.bolt_length_m + head.area * g.bolt_head_height_m),
              1e-4 * got.bolt_geometric_mass_kg);
  ASSERT_EQ(got.jnut_slot_kgm2.size(), 3U);
  double mean = 0.0;
  for (int i = 0; i < 3; ++i) {
    const double x1 = under - i * g.nut_height_m;
    const double j = sliced(nut, rho, x1 - g.nut_height_m, x1);
    EXPECT_NEAR(got.jnut_slot_kgm2[static_cast<std::size_t>(i)], j, 1e-4 * j) << "slot " << i;
    mean += j / 3.0;
  }
  EXPECT_NEAR(got.jnut_kgm2, mean, 1e-4 * mean);
  // Slot 0 (against the head) is the farthest out.
  EXPECT_GT(got.jnut_slot_kgm2[0], got.jnut_slot_kgm2[2]);
}

TEST(DiscLoads, PointMassLimitIsMassTimesRadiusSquared) {
  // A tiny bolt far out: I → M·r² (the own-inertia terms vanish).
  BoltNutGeometry g = m8();
  g.disc_radius_m = 1.0;
  g.hole_depth_m = 1e-4;
  g.bolt_length_m = 5e-4;
  g.bolt_pitch_diameter_m = 1e-4;
  g.bolt_head_af_m = 1e-4;
  g.bolt_head_height_m = 1e-4;
  g.nut_af_m = 2e-4;
  g.nut_height_m = 1e-4;
  const BoltNutInertia got = boltNutInertia(g);
  EXPECT_NEAR(got.jbolt_kgm2, got.bolt_mass_kg * 1.0, 1e-3 * got.jbolt_kgm2);
  EXPECT_NEAR(got.jnut_kgm2, got.nut_mass_kg * 1.0, 1e-3 * got.jnut_kgm2);
}

TEST(DiscLoads, MeasuredMassScalesInertia) {
  BoltNutGeometry g = m8();
  const BoltNutInertia base = boltNutInertia(g);
  g.bolt_mass_kg = 2.0 * base.bolt_geometric_mass_kg;
  g.nut_mass_kg = 0.5 * base.nut_geometric_mass_kg;
  const BoltNutInertia scaled = boltNutInertia(g);
  EXPECT_NEAR(scaled.jbolt_kgm2, 2.0 * base.jbolt_kgm2, 1e-12);
  EXPECT_NEAR(scaled.jnut_kgm2, 0.5 * base.jnut_kgm2, 1e-12);
  EXPECT_DOUBLE_EQ(scaled.bolt_geometric_mass_kg, base.bolt_geometric_mass_kg);
}

TEST(DiscLoads, InvalidGeometryIsRefusedWithField) {
  BoltNutGeometry g = m8();
  g.hole_count = 7;
  EXPECT_THROW(boltNutInertia(g), std::invalid_argument);
  g = m8();
  g.nut_height_m = 0.02;  // three nuts no longer fit outside the disc
  EXPECT_THROW(boltNutInertia(g), std::invalid_argument);
  g = m8();
  g.bolt_length_m = -1;
  try {
    boltNutInertia(g);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("bolt_length_m"), std::string::npos) << e.what();
  }
}

TEST(DiscLoads, RequireDiscLoadAcceptsExactlyTheEnumeratedLoads) {
  // The validation and the enumeration are the same rule, checked both ways over a grid wider
  // than the disc (independent truth: the list `rapid rig loads` prints).
  std::set<std::pair<int, int>> listed;
  for (const DiscLoad& l : enumerateDiscLoads(8, 3, 1.0, 0.1)) listed.insert({l.bolts, l.nuts});
  for (int bolts = -1; bolts <= 10; ++bolts) {
    for (int nuts = -1; nuts <= 30; ++nuts) {
      bool ok = true;
      try {
        requireDiscLoad(bolts, nuts);
      } catch (const std::invalid_argument&) {
        ok = false;
      }
      EXPECT_EQ(ok, listed.count({bolts, nuts}) == 1) << bolts << " bolts, " << nuts << " nuts";
    }
  }
  try {
    requireDiscLoad(4, 13);
    FAIL();
  } catch (const base::InvalidValue& e) {
    EXPECT_EQ(e.field(), "nuts");
    EXPECT_NE(std::string(e.what()).find("[0, 12]"), std::string::npos) << e.what();
  }
}

TEST(DiscLoads, CountingRuleGivesThirtyFiveForEightHolesThreeNuts) {
  const auto loads = enumerateDiscLoads(8, 3, 8.4e-5, 2.45e-5);
  ASSERT_EQ(loads.size(), 35U);
  // Brute force over every assignment: each of the 4 opposite pairs is empty or holds two bolts
  // with the same 0..3 nuts each; collect the distinct (bolts, nuts) totals.
  std::set<std::pair<int, int>> brute;
  for (int code = 0; code < 5 * 5 * 5 * 5; ++code) {
    int bolts = 0, nuts = 0, c = code;
    for (int pair = 0; pair < 4; ++pair, c /= 5) {
      const int state = c % 5;  // 0 empty, 1..4 bolt with state-1 nuts
      if (state > 0) {
        bolts += 2;
        nuts += 2 * (state - 1);
      }
    }
    brute.insert({bolts, nuts});
  }
  std::set<std::pair<int, int>> enumerated;
  for (const auto& l : loads) enumerated.insert({l.bolts, l.nuts});
  EXPECT_EQ(enumerated, brute);
  for (std::size_t k = 1; k < loads.size(); ++k) {
    EXPECT_LE(loads[k - 1].added_kgm2, loads[k].added_kgm2);
  }
  EXPECT_EQ(loads.front().bolts, 0);
  EXPECT_EQ(loads.back().bolts, 8);
  EXPECT_EQ(loads.back().nuts, 24);
  EXPECT_NEAR(loads.back().added_kgm2, 8 * 8.4e-5 + 24 * 2.45e-5, 1e-15);
  EXPECT_EQ(enumerateDiscLoads(4, 1, 1, 1).size(), 1U + 2U + 3U);
  EXPECT_THROW(enumerateDiscLoads(5, 3, 1, 1), std::invalid_argument);
}

TEST(DiscLoads, PlacedLoadUsesSlotsAndAgreesWithTheModelForFullOrEmptyBolts) {
  const BoltNutInertia in = boltNutInertia(m8());
  const auto loads = enumerateDiscLoads(8, 3, in.jbolt_kgm2, in.jnut_kgm2);
  double worst = 0.0;
  for (const auto& l : loads) {
    const double placed = placedLoadKgm2(l, in.jbolt_kgm2, in.jnut_slot_kgm2);
    if (l.nuts == 3 * l.bolts || l.nuts == 0) {
      EXPECT_NEAR(placed, l.added_kgm2, 1e-15);
    }
    worst = std::max(worst, std::abs(placed - l.added_kgm2) / (3.37e-5 + placed));
  }
  // 8 bolts with one nut each (slot 0, the farthest out): 8·(slot0 − mean) heavier.
  const DiscLoad one_each{8, 8, 0.0};
  EXPECT_NEAR(placedLoadKgm2(one_each, in.jbolt_kgm2, in.jnut_slot_kgm2),
              8 * in.jbolt_kgm2 + 8 * in.jnut_slot_kgm2[0], 1e-15);
  // 4 bolts, 10 nuts: pairs carry 3 and 2 nuts per bolt.
  EXPECT_NEAR(placedLoadKgm2({4, 10, 0.0}, in.jbolt_kgm2, in.jnut_slot_kgm2),
              4 * in.jbolt_kgm2 +
                  2 * (in.jnut_slot_kgm2[0] + in.jnut_slot_kgm2[1] + in.jnut_slot_kgm2[2]) +
                  2 * (in.jnut_slot_kgm2[0] + in.jnut_slot_kgm2[1]),
              1e-15);
  EXPECT_NEAR(worst, 0.0434, 0.001);  // the figure quoted in mechanical/README.md
  EXPECT_THROW(placedLoadKgm2({2, 8, 0.0}, in.jbolt_kgm2, in.jnut_slot_kgm2),
               std::invalid_argument);
}

TEST(DiscLoads, RecommendationReproducesTheSeedsChoiceAndFlagsRange) {
  // Seed, section 5.3.3: a motor of ~1e-2 N·m got four bolts.
  const double jb = 3.37e-5;
  const auto loads = enumerateDiscLoads(8, 3, 8.4e-5, 2.45e-5);
  const LoadRecommendation rec = recommendLoad(loads, jb, 1e-2, 27.0);
  EXPECT_EQ(rec.load.bolts, 4);
  EXPECT_EQ(rec.load.nuts, 0);
  EXPECT_FALSE(rec.below_range);
  EXPECT_FALSE(rec.above_range);
  EXPECT_NEAR(rec.expected_accel_rad_s2, 1e-2 / rec.total_inertia_kgm2, 1e-9);
  // Nearest on a log scale among all loads (brute force).
  for (const auto& l : loads) {
    EXPECT_LE(std::abs(std::log((jb + rec.load.added_kgm2) / (1e-2 / 27.0))),
              std::abs(std::log((jb + l.added_kgm2) / (1e-2 / 27.0))) + 1e-12);
  }
  EXPECT_TRUE(recommendLoad(loads, jb, 1e-5, 27.0).below_range);
  EXPECT_EQ(recommendLoad(loads, jb, 1e-5, 27.0).load.bolts, 0);
  EXPECT_TRUE(recommendLoad(loads, jb, 10.0, 27.0).above_range);
  EXPECT_EQ(recommendLoad(loads, jb, 10.0, 27.0).load.nuts, 24);
  EXPECT_THROW(recommendLoad(loads, jb, -1.0, 27.0), std::invalid_argument);
}

}  // namespace
}  // namespace rapid::ident

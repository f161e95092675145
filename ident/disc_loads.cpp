#include "ident/disc_loads.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>

#include "base/check.h"
#include "base/error.h"
#include "base/format.h"

namespace rapid::ident {
namespace {

/// A solid part along the radial axis: mass and inertia about the shaft axis.
struct Part {
  double mass_kg = 0.0;
  double j_kgm2 = 0.0;
};

/// Cylinder of radius a and length L whose centroid is at radius xc (see header).
Part cylinder(double density, double a, double length, double xc) {
  const double m = density * std::numbers::pi * a * a * length;
  return {m, m * (a * a / 4.0 + length * length / 12.0) + m * xc * xc};
}

/// Regular hexagonal prism, across flats s, length h, centroid at radius xc.
Part hexPrism(double density, double s, double h, double xc) {
  const double area = std::sqrt(3.0) / 2.0 * s * s;
  const double m = density * area * h;
  return {m, m * (5.0 * s * s / 72.0 + h * h / 12.0) + m * xc * xc};
}

Part minus(Part a, Part b) {
  return {a.mass_kg - b.mass_kg, a.j_kgm2 - b.j_kgm2};
}
Part plus(Part a, Part b) {
  return {a.mass_kg + b.mass_kg, a.j_kgm2 + b.j_kgm2};
}

}  // namespace

void BoltNutGeometry::validate() const {
  using base::Range;
  // Bolts go in opposite pairs.
  base::requireThat(hole_count > 0 && hole_count % 2 == 0, "BoltNutGeometry.hole_count", hole_count,
                    "a positive even number");
  base::require("BoltNutGeometry.max_nuts_per_bolt", max_nuts_per_bolt, Range::nonNegative());
  auto requirePositive = [](const char* field, double v) {
    base::require(std::string("BoltNutGeometry.") + field, v, Range::positive());
  };
  requirePositive("disc_radius_m", disc_radius_m);
  requirePositive("hole_depth_m", hole_depth_m);
  requirePositive("bolt_length_m", bolt_length_m);
  requirePositive("bolt_pitch_diameter_m", bolt_pitch_diameter_m);
  requirePositive("bolt_head_af_m", bolt_head_af_m);
  requirePositive("bolt_head_height_m", bolt_head_height_m);
  requirePositive("nut_af_m", nut_af_m);
  requirePositive("nut_height_m", nut_height_m);
  requirePositive("steel_density_kg_m3", steel_density_kg_m3);
  if (bolt_mass_kg) requirePositive("bolt_mass_kg", *bolt_mass_kg);
  if (nut_mass_kg) requirePositive("nut_mass_kg", *nut_mass_kg);
  base::require("BoltNutGeometry.hole_depth_m", hole_depth_m, Range::below(disc_radius_m));
  if (max_nuts_per_bolt * nut_height_m > bolt_length_m - hole_depth_m) {
    throw std::invalid_argument(
        "BoltNutGeometry: " + std::to_string(max_nuts_per_bolt) + " nuts of height " +
        base::shortestDecimal(nut_height_m) + " m do not fit on the " +
        base::shortestDecimal(bolt_length_m - hole_depth_m) + " m of bolt outside the disc");
  }
  base::require("BoltNutGeometry.nut_af_m", nut_af_m, Range::above(bolt_pitch_diameter_m));
}

BoltNutInertia boltNutInertia(const BoltNutGeometry& g) {
  g.validate();
  const double rho = g.steel_density_kg_m3;
  const double d2_half = g.bolt_pitch_diameter_m / 2.0;
  BoltNutInertia out;
  out.bolt_tip_radius_m = g.disc_radius_m - g.hole_depth_m;
  const double r_under = out.bolt_tip_radius_m + g.bolt_length_m;
  out.bolt_head_outer_radius_m = r_under + g.bolt_head_height_m;

  const Part shank =
      cylinder(rho, d2_half, g.bolt_length_m, out.bolt_tip_radius_m + g.bolt_length_m / 2.0);
  const Part head =
      hexPrism(rho, g.bolt_head_af_m, g.bolt_head_height_m, r_under + g.bolt_head_height_m / 2.0);
  const Part bolt = plus(shank, head);
  out.bolt_geometric_mass_kg = bolt.mass_kg;
  out.bolt_mass_kg = g.bolt_mass_kg.value_or(bolt.mass_kg);
  out.jbolt_kgm2 = bolt.j_kgm2 * (out.bolt_mass_kg / bolt.mass_kg);

  double sum = 0.0;
  for (int i = 0; i < g.max_nuts_per_bolt; ++i) {
    const double xc = r_under - (i + 0.5) * g.nut_height_m;
    const Part nut = minus(hexPrism(rho, g.nut_af_m, g.nut_height_m, xc),
                           cylinder(rho, d2_half, g.nut_height_m, xc));
    out.nut_geometric_mass_kg = nut.mass_kg;
    out.nut_mass_kg = g.nut_mass_kg.value_or(nut.mass_kg);
    out.jnut_slot_kgm2.push_back(nut.j_kgm2 * (out.nut_mass_kg / nut.mass_kg));
    sum += out.jnut_slot_kgm2.back();
  }
  out.jnut_kgm2 = g.max_nuts_per_bolt > 0 ? sum / g.max_nuts_per_bolt : 0.0;
  return out;
}

std::vector<DiscLoad> enumerateDiscLoads(int hole_count, int max_nuts_per_bolt, double jbolt_kgm2,
                                         double jnut_kgm2) {
  using base::Range;
  base::requireThat(hole_count >= 0 && hole_count % 2 == 0, "hole_count", hole_count,
                    "a non-negative even number");
  base::require("max_nuts_per_bolt", max_nuts_per_bolt, Range::nonNegative());
  base::require("jbolt_kgm2", jbolt_kgm2, Range::nonNegative());
  base::require("jnut_kgm2", jnut_kgm2, Range::nonNegative());
  std::vector<DiscLoad> loads;
  for (int pairs = 0; pairs <= hole_count / 2; ++pairs) {
    for (int nut_pairs = 0; nut_pairs <= pairs * max_nuts_per_bolt; ++nut_pairs) {
      const int bolts = 2 * pairs;
      const int nuts = 2 * nut_pairs;
      loads.push_back({bolts, nuts, bolts * jbolt_kgm2 + nuts * jnut_kgm2});
    }
  }
  std::stable_sort(loads.begin(), loads.end(), [](const DiscLoad& a, const DiscLoad& b) {
    return a.added_kgm2 < b.added_kgm2 || (a.added_kgm2 == b.added_kgm2 && a.bolts < b.bolts);
  });
  return loads;
}

void requireDiscLoad(int bolts, int nuts, int hole_count, int max_nuts_per_bolt) {
  const std::string rule = "; bolts go in opposite pairs, up to " + std::to_string(hole_count) +
                           ", each pair's two bolts carrying equal nuts, up to " +
                           std::to_string(max_nuts_per_bolt) + " per bolt ('rapid rig loads')";
  if (bolts < 0 || bolts > hole_count || bolts % 2 != 0) {
    throw base::InvalidValue("bolts",
                             "an even number in [0, " + std::to_string(hole_count) + "]" + rule,
                             std::to_string(bolts));
  }
  const int most_nuts = bolts * max_nuts_per_bolt;
  if (nuts < 0 || nuts > most_nuts || nuts % 2 != 0) {
    throw base::InvalidValue("nuts",
                             "an even number in [0, " + std::to_string(most_nuts) + "] with " +
                                 std::to_string(bolts) + " bolts" + rule,
                             std::to_string(nuts));
  }
}

double placedLoadKgm2(const DiscLoad& load, double jbolt_kgm2,
                      const std::vector<double>& jnut_slot_kgm2) {
  const int pairs = load.bolts / 2;
  const int nut_pairs = load.nuts / 2;
  double total = load.bolts * jbolt_kgm2;
  if (pairs == 0) {
    if (load.nuts != 0) throw std::invalid_argument("nuts without bolts");
    return total;
  }
  for (int p = 0; p < pairs; ++p) {
    const int here = nut_pairs / pairs + (p < nut_pairs % pairs ? 1 : 0);
    if (here > static_cast<int>(jnut_slot_kgm2.size())) {
      throw std::invalid_argument(std::to_string(load.nuts) + " nuts on " +
                                  std::to_string(load.bolts) + " bolts: more than " +
                                  std::to_string(jnut_slot_kgm2.size()) + " per bolt");
    }
    for (int i = 0; i < here; ++i) total += 2.0 * jnut_slot_kgm2[static_cast<std::size_t>(i)];
  }
  return total;
}

double smallestRelativeGap(const std::vector<DiscLoad>& loads) {
  double gap = std::numeric_limits<double>::infinity();
  for (std::size_t k = 1; k + 1 < loads.size(); ++k) {
    const double next = loads[k + 1].added_kgm2;
    if (next > 0.0) gap = std::min(gap, (next - loads[k].added_kgm2) / next);
  }
  return gap;
}

LoadRecommendation recommendLoad(const std::vector<DiscLoad>& loads, double jb_kgm2,
                                 double torque_nm, double target_accel_rad_s2,
                                 double motor_inertia_kgm2) {
  if (loads.empty()) throw std::invalid_argument("recommendLoad: no loads to choose from");
  using base::Range;
  base::require("torque_nm", torque_nm, Range::positive());
  base::require("target_accel_rad_s2", target_accel_rad_s2, Range::positive());
  base::require("jb_kgm2", jb_kgm2, Range::nonNegative());
  base::require("motor_inertia_kgm2", motor_inertia_kgm2, Range::nonNegative());
  const double fixed = jb_kgm2 + motor_inertia_kgm2;
  const double target_total = torque_nm / target_accel_rad_s2;
  LoadRecommendation rec;
  rec.target_inertia_kgm2 = target_total - fixed;
  double best = std::numeric_limits<double>::infinity();
  for (const DiscLoad& l : loads) {
    const double total = fixed + l.added_kgm2;
    // Nearest on a log scale: being 2x too heavy is as bad as being 2x too light.
    const double distance = total > 0.0 ? std::abs(std::log(total / target_total))
                                        : std::numeric_limits<double>::infinity();
    if (distance < best) {
      best = distance;
      rec.load = l;
      rec.total_inertia_kgm2 = total;
    }
  }
  const auto [lo, hi] = std::minmax_element(
      loads.begin(), loads.end(),
      [](const DiscLoad& a, const DiscLoad& b) { return a.added_kgm2 < b.added_kgm2; });
  rec.below_range = target_total < fixed + lo->added_kgm2;
  rec.above_range = target_total > fixed + hi->added_kgm2;
  rec.expected_accel_rad_s2 =
      rec.total_inertia_kgm2 > 0.0 ? torque_nm / rec.total_inertia_kgm2 : 0.0;
  return rec;
}

}  // namespace rapid::ident

#pragma once
// Inertial loads of the RAPID disc (sections 2.1 and 5.3.1): the inertia one bolt and one nut add
// about the shaft axis, computed from their geometry, and the enumeration of the symmetric loads.
//
// Geometry (SI units throughout). Each of the `hole_count` radial holes takes one hex bolt whose
// tip bottoms out at r_tip = disc_radius - hole_depth; its underhead face is at r_u = r_tip + l,
// its head spans [r_u, r_u + k]. Up to `max_nuts_per_bolt` nuts sit on the bolt stacked against
// the head: nut slot i (0 = next to the head) spans [r_u - (i+1)·m, r_u - i·m].
//
// Each part's inertia about the shaft axis z is I = I_own + M·x_c² (parallel axis), with x_c the
// radial distance of its centroid and I_own its moment about a transverse axis through the
// centroid:
//   cylinder (radius a, length L):            I_own = M·(a²/4 + L²/12)
//   hex prism (across flats s, length h):     I_own = M·(5·s²/72 + h²/12)
// (the regular hexagon of side s/√3 has ∫y² dA = (5/72)·s²·A). The threaded shank and the nut
// bore are cylinders of the pitch diameter d2, the usual mass-equivalent of a 60° thread. When a
// measured mass is given, the part's inertia is scaled to it (same shape, different mass).

#include <optional>
#include <vector>

namespace rapid::ident {

struct BoltNutGeometry {
  int hole_count = 8;         ///< radial holes, even (bolts go in opposite pairs)
  int max_nuts_per_bolt = 3;  ///< nut positions per bolt
  double disc_radius_m = 0.0;
  double hole_depth_m = 0.0;           ///< blind depth from the rim; r_tip = disc_radius - depth
  double bolt_length_m = 0.0;          ///< l, under-head to tip
  double bolt_pitch_diameter_m = 0.0;  ///< d2 of the thread
  double bolt_head_af_m = 0.0;         ///< s of the head
  double bolt_head_height_m = 0.0;     ///< k
  double nut_af_m = 0.0;               ///< s of the nut
  double nut_height_m = 0.0;           ///< m
  double steel_density_kg_m3 = 0.0;
  std::optional<double> bolt_mass_kg;  ///< measured (or stated) mass; else the geometric one
  std::optional<double> nut_mass_kg;
  /// Throws std::invalid_argument naming the field, its value and the constraint.
  void validate() const;
};

struct BoltNutInertia {
  double bolt_geometric_mass_kg = 0.0;  ///< ρ·volume from the ISO dimensions
  double nut_geometric_mass_kg = 0.0;
  double bolt_mass_kg = 0.0;  ///< the mass the inertia is computed for (measured if given)
  double nut_mass_kg = 0.0;
  double bolt_tip_radius_m = 0.0;
  double bolt_head_outer_radius_m = 0.0;
  double jbolt_kgm2 = 0.0;  ///< one bolt (shank + head) about the shaft axis
  /// One nut in each slot (0 = against the head), about the shaft axis.
  std::vector<double> jnut_slot_kgm2;
  /// Mean over the slots: the single J_Nut of eq. 2.9. Exact whenever every bolt carries all its
  /// nuts or none; otherwise off by at most max |slot − mean| per nut.
  double jnut_kgm2 = 0.0;
};

/// J_Bolt and J_Nut about the shaft axis from the geometry. Throws std::invalid_argument.
BoltNutInertia boltNutInertia(const BoltNutGeometry& geometry);

/// One symmetric load: `bolts` in opposite pairs, each pair's two bolts carrying equal nuts.
struct DiscLoad {
  int bolts = 0;
  int nuts = 0;
  double added_kgm2 = 0.0;  ///< bolts·J_Bolt + nuts·J_Nut (eq. 2.9 without J_B, J_E)
};

/// Every symmetric load, sorted by added inertia (ties by bolts). Counting rule: with P =
/// hole_count/2 opposite pairs and n = max_nuts_per_bolt, a load is fixed by the number of
/// populated pairs p ∈ [0, P] and the total nut count, which is even (both bolts of a pair carry
/// the same nuts) and ranges over 0, 2, …, 2·n·p; eq. 2.9 depends on the totals only, so there
/// are Σ_p (n·p + 1) = (P+1)(n·P/2 + 1) loads: 35 for 8 holes and 3 nuts (1 + 4 + 7 + 10 + 13).
/// Throws std::invalid_argument for an odd or non-positive hole count, negative nuts or
/// inertias.
std::vector<DiscLoad> enumerateDiscLoads(int hole_count, int max_nuts_per_bolt, double jbolt_kgm2,
                                         double jnut_kgm2);

/// Checks a load against the rule the enumeration follows (the one place it is checked: run,
/// spindown, the loads of a trial's metadata): `bolts` even in [0, hole_count], `nuts` even in
/// [0, bolts·max_nuts_per_bolt]. The defaults are the RAPID disc's (BoltNutGeometry).
/// @throws base::InvalidValue naming "bolts" or "nuts", the limit and the rule.
void requireDiscLoad(int bolts, int nuts, int hole_count = BoltNutGeometry{}.hole_count,
                     int max_nuts_per_bolt = BoltNutGeometry{}.max_nuts_per_bolt);

/// The inertia a load really adds with its nuts placed as `rapid rig loads` lists them: the nut
/// pairs spread as evenly as possible over the populated bolt pairs, each bolt's nuts filling the
/// slots from the head inward. It differs from DiscLoad::added_kgm2 (eq. 2.9's single J_Nut)
/// unless every bolt carries all its nuts or none. Throws std::invalid_argument when a bolt
/// would need more nuts than there are slots.
double placedLoadKgm2(const DiscLoad& load, double jbolt_kgm2,
                      const std::vector<double>& jnut_slot_kgm2);

/// Smallest relative gap between consecutive loads of a sorted enumeration,
/// min (J_{k+1} − J_k)/J_{k+1} over k ≥ 1 (the bare disc excluded). Loads are "distinct" when
/// this is comfortably above the calibration uncertainty.
double smallestRelativeGap(const std::vector<DiscLoad>& loads);

struct LoadRecommendation {
  DiscLoad load;
  double target_inertia_kgm2 = 0.0;  ///< T / a_target − J_B − J_E
  double total_inertia_kgm2 = 0.0;   ///< J_B + added + J_E of the recommended load
  double expected_accel_rad_s2 = 0.0;
  bool below_range = false;  ///< even the bare disc is heavier than the target
  bool above_range = false;  ///< even the full load is lighter than the target
};

/// Recommends the load whose total inertia J_S = J_B + added + J_E brings the expected motor
/// torque T to the target acceleration: J_S ≈ T / a_target, nearest on a log scale. Throws
/// std::invalid_argument for non-positive torque, acceleration or an empty load list.
LoadRecommendation recommendLoad(const std::vector<DiscLoad>& loads, double jb_kgm2,
                                 double torque_nm, double target_accel_rad_s2,
                                 double motor_inertia_kgm2 = 0.0);

}  // namespace rapid::ident

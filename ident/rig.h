#pragma once
// The dynamometer rig calibration (from spin-down tests, section 2.1) and the recovery of the
// motor's own inertia and friction from an identified system (eqs. 2.9 and 2.11).

namespace rapid::ident {

/// Bare-rig description: what `rapid spindown` writes and `rapid identify --rig` reads.
struct RigCalibration {
  double jb_kgm2 = 0.0;   ///< J_B, inertia of the unloaded base system (kg·m²)
  double alpha_nm = 0.0;  ///< α, load-independent Coulomb friction of the bearings (N·m)
  double beta_per_s2 = 0.0;  ///< β, friction per unit inertia, c = α + βJ (eq. 2.2) (N·m/(kg·m²))
  double jbolt_kgm2 = 0.0;  ///< inertia one bolt adds about the shaft axis (kg·m²)
  double jnut_kgm2 = 0.0;   ///< inertia one nut adds about the shaft axis (kg·m²)

  /// J_B + n_bolts·J_bolt + n_nuts·J_nut: the disc-side inertia, eq. 2.9 without J_E.
  [[nodiscard]] double discInertiaKgm2(int bolts, int nuts) const {
    return jb_kgm2 + bolts * jbolt_kgm2 + nuts * jnut_kgm2;
  }
  /// Coulomb friction of the disc side at that load, α + β·(J_S − J_E) (eq. 2.11).
  [[nodiscard]] double discFrictionNm(int bolts, int nuts) const {
    return alpha_nm + beta_per_s2 * discInertiaKgm2(bolts, nuts);
  }
};

}  // namespace rapid::ident

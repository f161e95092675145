// A controller-side program on the installed Qt-free libraries: reads the installed motor file
// with rapid::robots and checks it against the header the installed `rapid` generated from the
// same file (two independent readers of one file must agree), and enumerates the disc loads
// with rapid::ident (8 holes, up to 3 nuts a bolt: the 35 loads of the rig, README.md).
#include <cmath>
#include <cstdio>

#include "amax22.h"
#include "ident/disc_loads.h"
#include "robots/motor_file.h"

int main() {
  const rapid::robots::MotorParameters m = rapid::robots::readMotorFile(MOTOR_JSON);
  // Exact: the header writes each double in shortest round-trip form, so it reads back bit-exact.
  const bool same = m.k_nm_per_a.value == AMAX22_K_NM_PER_A && m.r_ohm.value == AMAX22_R_OHM &&
                    m.supply_v == AMAX22_SUPPLY_V;
  // Stall torque σ = k·V_S/r (eq. 2.8): the library's value against the header's constants.
  const double stall_nm = AMAX22_K_NM_PER_A * AMAX22_SUPPLY_V / AMAX22_R_OHM;
  const bool stall_ok = std::abs(m.stallTorqueNm() - stall_nm) <= 1e-12 * stall_nm;
  const auto loads = rapid::ident::enumerateDiscLoads(8, 3, 8.4671e-05, 2.4914e-05);
  std::printf("model=%s stall_nm=%.6g loads=%zu header_agrees=%d\n", m.model.c_str(),
              m.stallTorqueNm(), loads.size(), same && stall_ok ? 1 : 0);
  return same && stall_ok && loads.size() == 35 ? 0 : 1;
}

/* A controller's use of the generated header: feed-forward duty for a torque at a speed,
 * from the voltage balance V = r*i + k*w (eq. 2.7) with i = torque / k. */
#include <stdio.h>

#include "amax22.h"

int main(void) {
  const double torque_nm = 0.05, speed_rad_s = 5.0;
  const double current_a = torque_nm / AMAX22_K_NM_PER_A;
  const double voltage_v = AMAX22_R_OHM * current_a + AMAX22_K_NM_PER_A * speed_rad_s;
  const double duty = voltage_v / AMAX22_SUPPLY_V;
  printf("model=%s k=%.6g gear=%d duty=%.6f\n", AMAX22_MODEL, AMAX22_K_NM_PER_A,
         AMAX22_GEAR_RATIO_KNOWN, duty);
  return duty > 0.0 && duty < 1.0 ? 0 : 1;
}

#include "tests/hil/hil_plant.h"

#include "app/cmd_run_common.h"
#include "app/rig_file.h"
#include "robots/motor_file.h"

namespace rapid::hil {

daq::BenchPlantParameters plantFromFiles(const std::filesystem::path& motor,
                                         const std::filesystem::path& rig, int bolts, int nuts,
                                         double supply_v) {
  const robots::MotorParameters m = robots::readMotorFile(motor);
  const double supply = supply_v > 0.0 ? supply_v : (m.supply_v > 0.0 ? m.supply_v : 9.0);
  return app::simulatedBenchPlant(m, app::readRigFile(rig), bolts, nuts, supply);
}

}  // namespace rapid::hil

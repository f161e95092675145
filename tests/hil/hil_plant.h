#pragma once
// The harness's plant from the same files `rapid run` builds its simulated bench from, so that a
// HIL run identifies a motor whose truth is known (app/cmd_run_common.h, simulatedBenchPlant).

#include <filesystem>

#include "daq/bench_model.h"

namespace rapid::hil {

/// `supply_v` 0 = the motor file's supply (9 V if it has none).
/// @throws std::exception naming the file for a bad motor or rig file.
daq::BenchPlantParameters plantFromFiles(const std::filesystem::path& motor,
                                         const std::filesystem::path& rig, int bolts, int nuts,
                                         double supply_v);

}  // namespace rapid::hil

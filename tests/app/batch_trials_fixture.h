#pragma once
// Simulated sweep trials for the store, batch and export tests: the bench model (daq/bench_model.h)
// driven by the section 4.5 sweep, so identification sees a plant with known parameters.

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

#include "daq/bench_model.h"
#include "daq/sweep.h"
#include "daq/trial.h"
#include "daq/trial_file.h"
#include "ident/rig.h"

namespace rapid::testing {

struct SimTrialSpec {
  std::string model = "Maxon A-max 22 64:1";
  std::string serial = "M1";
  std::uint64_t seed = 1;
  double duration_s = 20.0;
  daq::BenchPlantParameters plant = [] {
    daq::BenchPlantParameters p;
    p.substep_s = 1.0e-4;  // coarser than the default: tests stay fast, propagation is exact
    return p;
  }();
  int disc_bolts = 4;
};

/// A plant whose motor has its own J_E and c_M (what export reports) on the rig's disc with
/// `bolts` bolts: J_S = J_E + J_B + n·J_bolt (eq. 2.9), c_S = c_M + α + β·(J_S − J_E) (eq. 2.11).
inline daq::BenchPlantParameters plantOnRig(double r_ohm, double k_nm_per_a, double je_kgm2,
                                            double b_nm_s, double cm_nm,
                                            const ident::RigCalibration& rig, int bolts) {
  daq::BenchPlantParameters p;
  p.substep_s = 1.0e-4;
  p.r_ohm = r_ohm;
  p.k_nm_per_a = k_nm_per_a;
  p.b_nm_s = b_nm_s;
  p.js_kgm2 = je_kgm2 + rig.discInertiaKgm2(bolts, 0);
  p.cs_nm = cm_nm + rig.discFrictionNm(bolts, 0);
  p.stiction_nm = 1.3 * p.cs_nm;
  return p;
}

inline daq::Trial simulatedTrial(const SimTrialSpec& spec) {
  daq::SweepOptions sweep_options;
  sweep_options.duration_s = spec.duration_s;
  sweep_options.supply_nominal_v = spec.plant.supply_nominal_v;
  const daq::Sweep sweep(sweep_options);
  const auto duties = sweep.duties();
  daq::BenchPlant plant(spec.plant, spec.seed);
  daq::Trial trial;
  trial.metadata.set("trial_kind", "sweep");
  trial.metadata.set("sample_rate_hz", "100");
  trial.metadata.set("encoder_cpr", std::to_string(spec.plant.encoder_cpr));
  trial.metadata.set("disc_bolts", std::to_string(spec.disc_bolts));
  trial.metadata.set("disc_nuts", "0");
  trial.metadata.set("supply_nominal_v", "9");
  trial.metadata.set("motor", spec.model);
  trial.metadata.set("motor_serial", spec.serial);
  trial.metadata.set("seed", std::to_string(spec.seed));
  trial.reserve(duties.size());
  const double period_s = 1.0 / sweep_options.sample_rate_hz;
  for (const double duty : duties) {
    daq::Sample s = plant.read();
    s.duty = duty;
    trial.append(s);
    plant.hold(duty, period_s);
  }
  return trial;
}

inline void writeText(const std::filesystem::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

inline std::string readText(const std::filesystem::path& path) {
  // Size, then one read: istreambuf_iterator trips GCC 12's -Wnull-dereference.
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) return {};
  std::string text(static_cast<std::size_t>(in.tellg()), '\0');
  in.seekg(0);
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  return text;
}

}  // namespace rapid::testing

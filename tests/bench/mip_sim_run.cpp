// The C++ side of the MIP-against-a-scipy-peer comparison (tests/bench/sim_vs_peer.py, issue 15):
// runs `simulateMip` (the engine of `rapid sim mip`) on eyeFling with the Appendix B controller,
// times it, writes the trajectory at full precision and, with --setup, the parameters, gains and
// options as JSON for tests/bench/peer/mip_peer.py, so both sides simulate the same loop.
//
//   mip_sim_run [--scenario tilt|push|drive] [--duration S] [--sensors ideal|deterministic|noisy]
//               [--repeat N] [--out traj.csv] [--setup setup.json]
//
// Sensors: ideal feeds back the true state; deterministic keeps the quantised encoder, the
// biases and the complementary filter but no white noise (a sensor sequence both sides compute
// the same); noisy is `rapid sim mip`'s default. Prints one JSON line (simulated s, best wall and
// CPU time of the repeats, simulated s per wall and per CPU second). Exit 2 on a bad argument,
// 3 on a simulation error.
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "base/file.h"
#include "robots/mip.h"
#include "robots/mip_sim.h"
#include "tests/bench/sim_timing.h"

namespace {

using namespace rapid::robots;

[[noreturn]] void usage(const std::string& why) {
  std::cerr << "mip_sim_run: " << why
            << "\nusage: mip_sim_run [--scenario tilt|push|drive] [--duration S] "
               "[--sensors ideal|deterministic|noisy] [--repeat N] [--out CSV] [--setup JSON]\n";
  std::exit(2);
}

nlohmann::json setupJson(const MipParameters& p, const MipController& c, const MipSimOptions& o,
                         const std::string& sensor_mode) {
  nlohmann::json j;
  j["parameters"] = {{"chassis_mass_kg", p.chassis_mass_kg},
                     {"wheel_mass_kg", p.wheel_mass_kg},
                     {"wheel_radius_m", p.wheel_radius_m},
                     {"chassis_com_m", p.chassis_com_m},
                     {"wheel_inertia_kgm2", p.wheel_inertia_kgm2},
                     {"chassis_inertia_kgm2", p.chassis_inertia_kgm2},
                     {"rotor_inertia_kgm2", p.rotor_inertia_kgm2},
                     {"motor_count", p.motor_count},
                     {"stall_torque_nm", p.motor.stall_torque_nm},
                     {"backemf_damping_nm_s", p.motor.backemf_damping_nm_s},
                     {"viscous_friction_nm_s", p.motor.viscous_friction_nm_s},
                     {"coulomb_friction_nm", p.motor.coulomb_friction_nm},
                     {"gravity_mps2", p.gravity_mps2},
                     {"encoder_counts_per_rev", p.encoder_counts_per_rev}};
  j["controller"] = {{"sample_time_s", c.sample_time_s},
                     {"k", std::vector<double>(c.k.data(), c.k.data() + c.k.size())},
                     {"ki", std::vector<double>(c.ki.data(), c.ki.data() + c.ki.size())}};
  j["options"] = {
      {"scenario", scenarioName(o.scenario)},
      {"duration_s", o.duration_s},
      {"initial_tilt_rad", o.initial_tilt_rad},
      {"push_force_n", o.push_force_n},
      {"push_start_s", o.push_start_s},
      {"push_duration_s", o.push_duration_s},
      {"drive_distance_m", o.drive_distance_m},
      {"drive_ramp_s", o.drive_ramp_s},
      {"integral_action", o.integral_action},
      {"plant_coulomb", o.plant_coulomb},
      {"seed", o.seed},
      {"sensor_mode", sensor_mode},
      {"crossover_rad_s", o.crossover_rad_s},
      {"gyro_lowpass_rad_s", o.gyro_lowpass_rad_s},
      {"fall_angle_rad", o.fall_angle_rad},
      {"sensors",
       {{"gyro_noise_rad_s", o.sensors.gyro.noise_rad_s},
        {"gyro_bias_rad_s", o.sensors.gyro.bias_rad_s},
        {"accel_noise_mps2", o.sensors.accel.noise_mps2},
        {"accel_bias_mps2", {o.sensors.accel.bias_mps2(0), o.sensors.accel.bias_mps2(1)}},
        {"accel_height_m", o.sensors.accel_height_m}}}};
  return j;
}

std::string csv(const MipSimResult& r) {
  std::string out = "t_s,phi_rad,theta_rad,phid_rad_s,thetad_rad_s,u\n";
  char line[256];
  for (const MipSample& s : r.samples) {
    std::snprintf(line, sizeof line, "%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", s.t_s, s.x(0), s.x(1),
                  s.x(2), s.x(3), s.u);
    out += line;
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  MipSimOptions o;
  std::string sensor_mode = "ideal";
  const rapid::bench::RunnerOptions args = rapid::bench::parseRunnerOptions(
      argc, argv,
      [&](std::string_view name, const std::string& value) {
        if (name != "--sensors") return false;
        sensor_mode = value;
        return true;
      },
      usage);
  try {
    if (args.scenario) o.scenario = parseMipScenario(*args.scenario);
  } catch (const std::exception& e) {
    usage(std::string("--scenario: ") + e.what());
  }
  if (args.duration_s) o.duration_s = *args.duration_s;
  const bool duration_given = args.duration_s.has_value();
  const int repeat = args.repeat;
  const std::string &out_path = args.out_path, &setup_path = args.setup_path;
  if (sensor_mode == "ideal") {
    o.ideal_sensors = true;
  } else if (sensor_mode == "deterministic") {
    o.sensors.gyro.noise_rad_s = 0.0;
    o.sensors.accel.noise_mps2 = 0.0;
  } else if (sensor_mode != "noisy") {
    usage("--sensors: expected ideal, deterministic or noisy, got '" + sensor_mode + "'");
  }
  if (!duration_given && o.scenario == MipScenario::kDrive) o.duration_s = 10.0;
  try {
    o.validate();
    const MipModel model(eyeFlingParameters());
    const MipController c = designMipController(model);
    if (!setup_path.empty()) {
      rapid::base::writeFileAtomically(setup_path,
                                       setupJson(model.parameters(), c, o, sensor_mode).dump(2));
    }
    rapid::bench::BestTimes times;
    const MipSimResult r =
        rapid::bench::bestOf(repeat, times, [&] { return simulateMip(model, c, o); });
    if (!out_path.empty()) rapid::base::writeFileAtomically(out_path, csv(r));
    const double simulated = r.samples.back().t_s;
    nlohmann::json line = rapid::bench::rates(simulated, times);
    line["fell"] = r.fell;
    std::cout << line.dump() << '\n';
  } catch (const std::exception& e) {
    std::cerr << "mip_sim_run: " << e.what() << '\n';
    return 3;
  }
  return 0;
}

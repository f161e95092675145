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
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <iostream>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "base/file.h"
#include "robots/mip.h"
#include "robots/mip_sim.h"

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
  std::string sensor_mode = "ideal", out_path, setup_path;
  int repeat = 1;
  bool duration_given = false;
  for (int i = 1; i < argc; ++i) {
    const std::string_view a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) usage(std::string(a) + " needs a value");
      return argv[++i];
    };
    try {
      if (a == "--scenario") {
        o.scenario = parseMipScenario(value());
      } else if (a == "--duration") {
        o.duration_s = std::stod(value());
        duration_given = true;
      } else if (a == "--sensors") {
        sensor_mode = value();
      } else if (a == "--repeat") {
        repeat = std::stoi(value());
      } else if (a == "--out") {
        out_path = value();
      } else if (a == "--setup") {
        setup_path = value();
      } else {
        usage("unknown argument '" + std::string(a) + "'");
      }
    } catch (const std::exception& e) {
      usage(std::string(a) + ": " + e.what());
    }
  }
  if (repeat < 1) usage("--repeat: expected >= 1");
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
    // Wall and CPU time, the best of the repeats each: on a shared machine the CPU time is the
    // steadier figure.
    double best_s = std::numeric_limits<double>::infinity(), best_cpu_s = best_s;
    MipSimResult r;
    for (int k = 0; k < repeat; ++k) {
      const std::clock_t c0 = std::clock();
      const auto t0 = std::chrono::steady_clock::now();
      r = simulateMip(model, c, o);
      const std::chrono::duration<double> wall = std::chrono::steady_clock::now() - t0;
      best_s = std::min(best_s, wall.count());
      best_cpu_s = std::min(best_cpu_s, static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC);
    }
    if (!out_path.empty()) rapid::base::writeFileAtomically(out_path, csv(r));
    const double simulated = r.samples.back().t_s;
    std::cout << nlohmann::json{{"simulated_s", simulated},
                                {"wall_s", best_s},
                                {"sim_s_per_wall_s", simulated / best_s},
                                {"cpu_s", best_cpu_s},
                                {"sim_s_per_cpu_s", simulated / best_cpu_s},
                                {"fell", r.fell}}
                     .dump()
              << '\n';
  } catch (const std::exception& e) {
    std::cerr << "mip_sim_run: " << e.what() << '\n';
    return 3;
  }
  return 0;
}

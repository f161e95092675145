// Writes a lot of N motors into a rapid store through the store API, cheaply (no trial is
// simulated or fitted): for each motor a three-row trial and one identification whose values are
// drawn, seeded, around the A-max 22 64:1 figures with a 1 % spread; motors 17, 233 and 401 (when
// there) are made outliers (r +8 %, b −30 %, c_M +25 %). For the 500-motor lot report of issue 16
// (tests/report/browser_test.py): the report's look, not the numbers, is under test.
//
// usage: report_synthetic_lot DB LOT N [SEED]
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>

#include "daq/trial_file.h"
#include "store/sqlite_store.h"

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: report_synthetic_lot DB LOT N [SEED]\n");
    return 2;
  }
  const std::string db = argv[1], lot = argv[2];
  const int n = std::atoi(argv[3]);
  std::mt19937_64 rng(argc > 4 ? std::strtoull(argv[4], nullptr, 10) : 1);
  std::normal_distribution<double> spread(0.0, 0.01);
  const auto around = [&](double v) { return v * (1.0 + spread(rng)); };
  rapid::store::SqliteStore store(db);
  for (int m = 0; m < n; ++m) {
    char serial[16];
    std::snprintf(serial, sizeof serial, "SYN-%03d", m);
    const std::string bytes = std::string("# rapid-trial: 1\n# trial_kind: sweep\n") +
                              "# motor: Maxon A-max 22 64:1\n# motor_serial: " + serial +
                              "\n# supply_nominal_v: 9\n# disc_bolts: 4\n# disc_nuts: 0\n"
                              "time_s,duty,supply_v,current_a,encoder_counts\n"
                              "0,0.1,9,0.01,0\n0.01,0.2,9,0.02,3\n0.02,0.3,9,0.03," +
                              std::to_string(9 + m) + "\n";
    const rapid::daq::Trial trial = rapid::daq::parseTrial(bytes, serial);
    rapid::ident::FitReport f;
    f.r_ohm = {around(3.85) * (m == 17 ? 1.08 : 1.0), 0.003};
    f.k_nm_per_a = {around(0.361), 0.0003};
    f.js_kgm2 = {around(1.96e-3), 2e-6};
    f.b_nm_s = {around(9.5e-4) * (m == 233 ? 0.7 : 1.0), 2e-5};
    f.cs_nm = {around(7.8e-3), 7e-5};
    f.mse_v2 = around(4e-3);
    f.rmse_v = std::sqrt(f.mse_v2);
    f.mse_nm2 = around(3e-7);
    f.rmse_nm = std::sqrt(f.mse_nm2);
    f.r2 = 0.9998;
    f.condition_number = 3.1;
    f.n_total = 6001;
    f.n_used = 3860;
    rapid::ident::MotorOwnParameters own;
    own.je_kgm2 = {f.js_kgm2.value - 3.7e-4, 2e-6};
    own.cm_nm = {around(5.1e-3) * (m == 401 ? 1.25 : 1.0), 7e-5};
    rapid::store::TrialImport in;
    in.source_name = std::string(serial) + ".csv";
    in.source_bytes = bytes;
    in.metadata = &trial.metadata;
    in.samples = trial.size();
    in.lot = lot;
    in.identification = rapid::store::IdentificationRecord{f, own, "{}"};
    store.importTrial(in);
  }
  std::printf("%d motors in lot %s of %s\n", n, lot.c_str(), db.c_str());
  return 0;
}

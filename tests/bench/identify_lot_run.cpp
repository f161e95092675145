// Identification of a lot as `rapid batch` identifies it (the batch's options completed by each
// trial's metadata, the rig's J_E and c_M), without the store: for before/after comparisons of
// ident/ (docs/benchmarks.md, "Issue 15, tenth session").
//
//   identify_lot_run DIR ROUNDS [DUMP] [--method paper|weighted] [--inductance-h L]
//
// reads every *.csv of DIR (sorted) once into memory, then identifies all of them ROUNDS times
// and prints the thread CPU time of the identifications alone. With DUMP, it writes every
// identified number of the first round with 17 significant digits (one line per trial), for
// comparing two builds' results (`cmp`). --method and --inductance-h (the armature's L, which
// turns on the electrical lag's corrections) change the options for such comparisons.

#include <time.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <string>
#include <vector>

#include "app/bench_store.h"
#include "app/identify_report.h"
#include "daq/trial_file.h"
#include "ident/motor_fit.h"

namespace {

using namespace rapid;
using app::fitOptionsForTrial;
using app::IdentifyResult;
using app::identifyTrial;
using app::readRigRecord;

double threadCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

void printEstimate(std::FILE* out, const char* name, const ident::ParameterEstimate& e) {
  std::fprintf(out, " %s=%.17g±%.17g", name, e.value, e.se);
}

void dump(std::FILE* out, const std::string& name, const IdentifyResult& r) {
  const ident::FitReport& f = r.fit;
  std::fprintf(out, "%s", name.c_str());
  printEstimate(out, "r", f.r_ohm);
  printEstimate(out, "k", f.k_nm_per_a);
  printEstimate(out, "js", f.js_kgm2);
  printEstimate(out, "b", f.b_nm_s);
  printEstimate(out, "cs", f.cs_nm);
  if (r.own) {
    printEstimate(out, "je", r.own->je_kgm2);
    printEstimate(out, "cm", r.own->cm_nm);
  }
  std::fprintf(out,
               " mse_v2=%.17g mse_nm2=%.17g r2=%.17g cond=%.17g n_used=%zu n_rows=%zu n_still=%zu "
               "n_edge=%zu tau_f=%.17g r_s=%.17g warnings=%zu\n",
               f.mse_v2, f.mse_nm2, f.r2, f.condition_number, f.n_used, f.n_rows, f.n_still,
               f.n_edge, f.current_filter_tau_s, f.supply_r_ohm, f.warnings.size());
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  ident::FitOptions base_options;
  for (std::size_t a = 0; a + 1 < args.size();) {
    if (args[a] == "--method") {
      base_options.method = ident::fitMethodFromString(args[a + 1]);
    } else if (args[a] == "--inductance-h") {
      base_options.inductance_h = std::stod(args[a + 1]);
    } else {
      ++a;
      continue;
    }
    args.erase(args.begin() + static_cast<std::ptrdiff_t>(a),
               args.begin() + static_cast<std::ptrdiff_t>(a) + 2);
  }
  if (args.size() < 2 || args.size() > 3) {
    std::fprintf(stderr,
                 "usage: identify_lot_run DIR ROUNDS [DUMP] [--method paper|weighted] "
                 "[--inductance-h L]\n");
    return 2;
  }
  try {
    const std::filesystem::path dir = args[0];
    const int rounds = std::stoi(args[1]);
    std::vector<std::filesystem::path> files;
    for (const auto& entry : std::filesystem::directory_iterator(dir)) {
      if (entry.path().extension() == ".csv") files.push_back(entry.path());
    }
    std::sort(files.begin(), files.end());
    std::vector<daq::Trial> trials;
    trials.reserve(files.size());
    std::size_t samples = 0;
    for (const auto& f : files) {
      trials.push_back(daq::readTrialFile(f));
      samples += trials.back().size();
    }
    const ident::RigCalibration rig =
        readRigRecord(std::filesystem::path(RAPID_SOURCE_DIR) / "fixtures/rig/rapid-rig.json")
            .calibration;
    std::FILE* out = args.size() == 3 ? std::fopen(args[2].c_str(), "w") : nullptr;
    if (args.size() == 3 && out == nullptr) {
      std::fprintf(stderr, "identify_lot_run: cannot write %s\n", args[2].c_str());
      return 3;
    }
    std::vector<ident::FitOptions> options;
    for (const daq::Trial& t : trials) {
      options.push_back(fitOptionsForTrial(t, base_options, false));
    }
    for (int round = 0; round < rounds; ++round) {
      std::size_t refused = 0;
      const double start = threadCpuSeconds();
      for (std::size_t i = 0; i < trials.size(); ++i) {
        try {
          const IdentifyResult r = identifyTrial(trials[i], options[i], &rig);
          if (round == 0 && out != nullptr) dump(out, files[i].filename().string(), r);
        } catch (const ident::IdentificationRefused& e) {
          ++refused;
          if (round == 0 && out != nullptr) {
            std::fprintf(out, "%s refused: %s\n", files[i].filename().c_str(), e.what());
          }
        }
      }
      const double cpu = threadCpuSeconds() - start;
      std::printf(
          "round %d: %zu trials, %zu samples, %zu refused, %.3f s thread CPU, %.1f ns/sample\n",
          round, trials.size(), samples, refused, cpu, 1e9 * cpu / static_cast<double>(samples));
    }
    if (out != nullptr) std::fclose(out);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "identify_lot_run: %s\n", e.what());
    return 1;
  }
  return 0;
}

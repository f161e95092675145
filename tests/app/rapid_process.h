#pragma once
// Runs the real `rapid` binary (RAPID_BINARY) for end-to-end tests: arguments are passed without
// a shell; stdout and stderr are captured.

#include <fcntl.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

extern char** environ;

namespace rapid::testing {

/// The repository (fixtures, parameter files, channel maps), and the fixtures most tests use:
/// the first simulated AMAX 22 trial and the rig calibration.
inline const std::filesystem::path kSourceDir = RAPID_SOURCE_DIR;
inline const std::string kFixtureTrial =
    (kSourceDir / "fixtures/trials/amax22-sim-01.csv").string();
inline const std::string kFixtureRig = (kSourceDir / "fixtures/rig/rapid-rig.json").string();

struct ProcessResult {
  int exit_code = -1;
  std::string out, err;
  long peak_rss_kb = 0;  ///< the child's own peak resident set (wait4's ru_maxrss)
};

inline std::string readWhole(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// The value after `name` at the start of a report line ("  J_E      0.0017019  ± ..."); NaN
/// when no line starts with `name` and a number.
inline double reportValue(const std::string& report, const std::string& name) {
  std::istringstream in(report);
  for (std::string line; std::getline(in, line);) {
    std::istringstream words(line);
    std::string first;
    double value = 0.0;
    if (words >> first && first == name && words >> value) return value;
  }
  return std::numeric_limits<double>::quiet_NaN();
}

/// Runs `rapid args...` in `dir` and waits for it.
inline ProcessResult runRapid(const std::vector<std::string>& args,
                              const std::filesystem::path& dir) {
  static int counter = 0;
  const std::string tag = std::to_string(counter++);
  const std::filesystem::path out = dir / ("rapid-" + tag + ".stdout");
  const std::filesystem::path err = dir / ("rapid-" + tag + ".stderr");
  std::vector<std::string> argv_s{RAPID_BINARY};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_addopen(&actions, 2, err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_addchdir_np(&actions, dir.c_str());
  pid_t pid = 0;
  ProcessResult r;
  if (posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), environ) == 0) {
    int status = 0;
    rusage usage{};
    wait4(pid, &status, 0, &usage);
    r.peak_rss_kb = usage.ru_maxrss;
    r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  }
  posix_spawn_file_actions_destroy(&actions);
  r.out = readWhole(out);
  r.err = readWhole(err);
  return r;
}

}  // namespace rapid::testing

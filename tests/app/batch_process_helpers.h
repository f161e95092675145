#pragma once
// Running the real `rapid` binary from the batch/export tests: synchronously, or spawned so a
// test can run two at once or kill one with SIGKILL.

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "tests/app/batch_trials_fixture.h"

extern char** environ;

namespace rapid::testing {

struct RunResult {
  int exit_code = -1;  ///< -1 if killed by a signal
  std::string out, err;
};

/// A spawned `rapid` with stdout/stderr redirected to files in `dir`; `extra_env` adds to (and
/// overrides) the inherited environment.
class RapidProcess {
 public:
  RapidProcess(const std::vector<std::string>& args, const std::filesystem::path& dir,
               const std::string& tag, const std::vector<std::string>& extra_env = {})
      : out_(dir / (tag + ".out")), err_(dir / (tag + ".err")) {
    std::vector<std::string> argv_s{RAPID_BINARY};
    argv_s.insert(argv_s.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (auto& a : argv_s) argv.push_back(a.data());
    argv.push_back(nullptr);
    // extra_env entries ("NAME=value") replace inherited ones of the same name.
    std::vector<std::string> env_s(extra_env.begin(), extra_env.end());
    for (char** e = environ; *e != nullptr; ++e) {
      const std::string entry(*e);
      const std::string name = entry.substr(0, entry.find('=') + 1);
      bool overridden = false;
      for (const auto& x : extra_env) overridden = overridden || x.rfind(name, 0) == 0;
      if (!overridden) env_s.push_back(entry);
    }
    std::vector<char*> envp;
    for (auto& e : env_s) envp.push_back(e.data());
    envp.push_back(nullptr);
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, out_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_addopen(&actions, 2, err_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int rc = posix_spawn(&pid_, RAPID_BINARY, &actions, nullptr, argv.data(), envp.data());
    posix_spawn_file_actions_destroy(&actions);
    if (rc != 0) throw std::runtime_error("posix_spawn " RAPID_BINARY " failed");
  }
  ~RapidProcess() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      (void)wait();
    }
  }
  RapidProcess(const RapidProcess&) = delete;
  RapidProcess& operator=(const RapidProcess&) = delete;

  void kill9() { ::kill(pid_, SIGKILL); }
  RunResult wait() {
    RunResult r;
    int status = 0;
    if (pid_ > 0 && ::waitpid(pid_, &status, 0) == pid_) {
      r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    }
    pid_ = -1;
    r.out = readText(out_);
    r.err = readText(err_);
    return r;
  }

 private:
  pid_t pid_ = -1;
  std::filesystem::path out_, err_;
};

inline RunResult runRapid(const std::vector<std::string>& args, const std::filesystem::path& dir,
                          const std::vector<std::string>& extra_env = {}) {
  static int n = 0;
  RapidProcess p(args, dir, "run" + std::to_string(n++), extra_env);
  return p.wait();
}

}  // namespace rapid::testing

// End-to-end: the real `rapid` binary runs a simulated sweep, replays it, lists devices, and
// takes the abort paths (safety limit, SIGINT, device error, malformed recording).

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "daq/trial_file.h"
#include "rapid_process.h"
#include "tests/temp_dir.h"

extern char** environ;

namespace {

using rapid::testing::readWhole;
using rapid::testing::reportValue;
using rapid::testing::TempDir;
using ::testing::HasSubstr;

struct Result {
  int exit_code = -1;
  std::string out, err;
};

class Rapid {
 public:
  Rapid(std::vector<std::string> args, const std::filesystem::path& dir) {
    static int n = 0;
    const std::string tag = std::to_string(n++);  // (appended: GCC 12 -Wrestrict false positive)
    out_ = dir / ("p" + tag);
    out_ += ".out";
    err_ = dir / ("p" + tag);
    err_ += ".err";
    args.insert(args.begin(), RAPID_BINARY);
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, out_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_addopen(&fa, 2, err_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (posix_spawn(&pid_, RAPID_BINARY, &fa, nullptr, argv.data(), environ) != 0) pid_ = -1;
    posix_spawn_file_actions_destroy(&fa);
  }
  ~Rapid() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      (void)wait();
    }
  }
  Rapid(const Rapid&) = delete;
  Rapid& operator=(const Rapid&) = delete;
  void signal(int sig) const { ::kill(pid_, sig); }
  Result wait() {
    Result r;
    int status = 0;
    if (pid_ > 0 && ::waitpid(pid_, &status, 0) == pid_ && WIFEXITED(status)) {
      r.exit_code = WEXITSTATUS(status);
    }
    pid_ = -1;
    r.out = readWhole(out_);
    r.err = readWhole(err_);
    return r;
  }

 private:
  pid_t pid_ = -1;
  std::filesystem::path out_, err_;
};

class RunCli : public ::testing::Test {
 protected:
  Result run(std::vector<std::string> args) { return Rapid(std::move(args), dir_.path()).wait(); }
  std::vector<std::string> simRun(const std::string& out, const std::string& duration = "20") {
    return {"run",
            "--motor",
            "maxon-amax22-64",
            "--serial",
            "A22-003",
            "--bolts",
            "4",
            "--nuts",
            "0",
            "--duration",
            duration,
            "--out",
            (dir_ / out).string()};
  }
  static std::string afterFirstLine(const std::string& s) { return s.substr(s.find('\n') + 1); }
  const TempDir dir_{"run-cli"};
};

TEST_F(RunCli, SimRunWritesIdentifiesAndReplayAgrees) {
  const Result r = run(simRun("t.csv"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("wrote " + (dir_ / "t.csv").string() + ": 2001 rows"));
  EXPECT_THAT(r.out, HasSubstr("N*m/A"));  // the identification report
  const rapid::daq::Trial t = rapid::daq::readTrialFile(dir_ / "t.csv");
  EXPECT_EQ(t.size(), 2001U);
  EXPECT_EQ(t.metadata.motorSerial(), "A22-003");
  EXPECT_EQ(t.metadata.discBolts(), 4);
  EXPECT_FALSE(t.metadata.aborted().has_value());
  EXPECT_FALSE(std::filesystem::exists(dir_ / "t.csv.partial"));

  // The identification recovers the fixture motor the sim was built from (Table 5.2 means:
  // J_E 1.7e-3 kg m^2, c_M 5.1e-3 N m, k 0.361 N m/A, r 3.85 ohm), through the rig file.
  EXPECT_NEAR(reportValue(r.out, "J_E"), 1.7e-3, 0.02 * 1.7e-3) << r.out;
  EXPECT_NEAR(reportValue(r.out, "c_M"), 5.1e-3, 0.05 * 5.1e-3) << r.out;
  EXPECT_NEAR(reportValue(r.out, "k"), 0.361, 0.01 * 0.361) << r.out;
  EXPECT_NEAR(reportValue(r.out, "r"), 3.85, 0.02 * 3.85) << r.out;

  const std::string rig = std::string(RAPID_SOURCE_DIR) + "/fixtures/rig/rapid-rig.json";
  const Result rp =
      run({"replay", (dir_ / "t.csv").string(), "--out", (dir_ / "r.csv").string(), "--rig", rig});
  ASSERT_EQ(rp.exit_code, 0) << rp.err;
  // Replay equivalence: identical rows, identical identification (the report after its first
  // line, which names the file, up to the line naming the stored ids, which differ).
  const std::string a = readWhole(dir_ / "t.csv"), b = readWhole(dir_ / "r.csv");
  EXPECT_EQ(a.substr(a.find("time_s,")), b.substr(b.find("time_s,")));
  const auto identification = [](const std::string& out) {
    const std::string s = afterFirstLine(afterFirstLine(out));
    return s.substr(0, s.find("stored in "));
  };
  EXPECT_EQ(identification(r.out), identification(rp.out));
  EXPECT_NE(r.out.find("stored in "), std::string::npos);
}

TEST_F(RunCli, CurrentLimitAbortsWithASavedTrial) {
  auto args = simRun("t.csv");
  args.insert(args.end(), {"--max-current", "0.05", "--no-identify"});
  const Result r = run(args);
  EXPECT_EQ(r.exit_code, 6) << r.err;
  EXPECT_THAT(r.err, HasSubstr("run ABORTED (limit): current limit"));
  const rapid::daq::Trial t = rapid::daq::readTrialFile(dir_ / "t.csv");
  ASSERT_TRUE(t.metadata.aborted().has_value());
  EXPECT_THAT(*t.metadata.aborted(), HasSubstr("current limit"));
  EXPECT_DOUBLE_EQ(t.duty.back(), 0.0);
}

TEST_F(RunCli, SigintStopsARealtimeRunAndSavesIt) {
  auto args = simRun("t.csv", "30");
  args.insert(args.end(), {"--realtime", "--no-identify"});
  Rapid p(args, dir_.path());
  // Wait until acquisition is streaming (the .partial exists), then interrupt.
  for (int i = 0; i < 500 && !std::filesystem::exists(dir_ / "t.csv.partial"); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  p.signal(SIGINT);
  const Result r = p.wait();
  EXPECT_EQ(r.exit_code, 6) << r.err;
  EXPECT_THAT(r.err, HasSubstr("stopped by SIGINT"));
  const rapid::daq::Trial t = rapid::daq::readTrialFile(dir_ / "t.csv");
  EXPECT_THAT(t.metadata.aborted().value_or(""), HasSubstr("SIGINT"));
  EXPECT_GT(t.size(), 0U);
  EXPECT_LT(t.size(), 3001U);
  EXPECT_FALSE(std::filesystem::exists(dir_ / "t.csv.partial"));
}

TEST_F(RunCli, UsageErrors) {
  Result r = run({"run", "--motor", "maxon-amax22-64", "--bolts", "4"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("--serial S is required"));
  r = run({"run", "--backend", "labview", "--motor", "m", "--serial", "s", "--bolts", "1"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("--backend: expected sim, comedi or usb, got \"labview\""));
  r = run({"run", "--motor", "no-such-motor", "--serial", "s", "--bolts", "2"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("known: "));
  EXPECT_THAT(r.err, HasSubstr("maxon-amax22-64"));
  r = run({"run", "--motor", "maxon-amax22-64", "--serial", "s", "--bolts", "9"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("--bolts: expected an integer in [0, 8], got 9"));
  r = run({"run", "--help"});
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_THAT(r.out, HasSubstr("Exit codes:"));
}

// With comedi the device that cannot be opened is named; built with -DRAPID_WITH_COMEDI=OFF the
// build option is. Either way: a device error before anything is written.
TEST_F(RunCli, ComediDeviceThatCannotBeOpenedIsADeviceError) {
  // The channel map by its name in <data>/channel-maps/ (the build tree stages the shipped ones).
  const Result r = run({"run", "--backend", "comedi", "--device", (dir_ / "comedi7").string(),
                        "--channel-map", "ni-pci-6221", "--motor", "maxon-amax22-64", "--serial",
                        "s", "--bolts", "0", "--out", (dir_ / "t.csv").string()});
  EXPECT_EQ(r.exit_code, 5) << r.err;
  EXPECT_THAT(r.err,
              HasSubstr(RAPID_WITH_COMEDI ? "comedi7"
                                          : "built without libcomedi (-DRAPID_WITH_COMEDI=OFF)"));
  EXPECT_FALSE(std::filesystem::exists(dir_ / "t.csv"));
  EXPECT_FALSE(std::filesystem::exists(dir_ / "t.csv.partial"));
}

TEST_F(RunCli, DevicesSaysPlainlyWhenThereAreNone) {
  const Result r = run({"devices", "--dev-dir", dir_.path().string()});
#if RAPID_WITH_COMEDI
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("no comedi devices found"));
#else
  // Without comedi the boards are not checked (said so) and the USB benches are still listed.
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("built without libcomedi (-DRAPID_WITH_COMEDI=OFF)"));
#endif
  EXPECT_THAT(r.out, HasSubstr("USB"));
  const Result bad = run({"devices", "--channel-map", (dir_ / "missing.json").string()});
  // Neither a file nor a shipped name: a usage error that lists the names it knows.
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_THAT(bad.err, HasSubstr("missing.json"));
  EXPECT_THAT(bad.err, HasSubstr("(known: "));
  EXPECT_THAT(bad.err, HasSubstr("ni-pci-6221"));
  // A shipped channel map by name: read and checked against (here no) boards.
  const Result named =
      run({"devices", "--dev-dir", dir_.path().string(), "--channel-map", "ni-pci-6221"});
  EXPECT_EQ(named.exit_code, 0) << named.err;
}

// $RAPID_DATA_DIR replaces the data beside the binary: a motor named only there is found, and
// a shipped one (absent there) is not, with the directory that was searched in the message.
TEST_F(RunCli, DataDirectoryFromTheEnvironment) {
  const std::filesystem::path data = dir_ / "data";
  std::filesystem::create_directories(data / "motors");
  std::filesystem::create_directories(data / "rig");
  const std::filesystem::path source = RAPID_SOURCE_DIR;
  std::filesystem::copy_file(source / "fixtures/motors/maxon-amax22-64.json",
                             data / "motors/lot-7.json");
  std::filesystem::copy_file(source / "fixtures/rig/rapid-rig.json", data / "rig/rapid-rig.json");
  ASSERT_EQ(::setenv("RAPID_DATA_DIR", data.c_str(), 1), 0);
  auto args = simRun("t.csv", "2");
  args[2] = "lot-7";
  args.push_back("--no-identify");
  const Result found = run(args);
  args[2] = "maxon-amax22-64";
  const Result shipped = run(args);
  const Result help = run({"--help"});
  ::unsetenv("RAPID_DATA_DIR");
  EXPECT_THAT(help.out, HasSubstr("here:\n  " + data.string() + "\n"));
  EXPECT_EQ(found.exit_code, 0) << found.err;
  EXPECT_TRUE(std::filesystem::exists(dir_ / "t.csv"));
  EXPECT_EQ(shipped.exit_code, 2) << shipped.err;
  EXPECT_THAT(shipped.err,
              HasSubstr("not a name in " + (data / "motors").string() + " (known: lot-7)"));
}

TEST_F(RunCli, ReplayOfAMalformedRecordingNamesLineAndColumn) {
  std::ofstream(dir_ / "bad.csv") << "# rapid-trial: 1\n"
                                  << rapid::daq::kTrialHeader << "\n0,0,9,0,0\n0.01,2,9,0,0\n";
  const Result r = run({"replay", (dir_ / "bad.csv").string(), "--out", (dir_ / "r.csv").string()});
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_THAT(r.err, HasSubstr("bad.csv:4:6: duty \"2\" outside [-1, 1]"));
  EXPECT_FALSE(std::filesystem::exists(dir_ / "r.csv"));
}

TEST_F(RunCli, RecoversACrashedRunsPartialFile) {
  // What a crash leaves: metadata, header, whole rows, then a torn row.
  std::ofstream(dir_ / "run.csv.partial")
      << "# rapid-trial: 1\n# motor: M\n"
      << rapid::daq::kTrialHeader << "\n0,0,9,0,0\n0.01,0.1,9,0.01,1\n0.02,0.2,9";
  const Result r = run({"replay", "--recover", (dir_ / "run.csv.partial").string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("recovered 2 rows"));
  const rapid::daq::Trial t = rapid::daq::readTrialFile(dir_ / "run.csv");
  EXPECT_EQ(t.size(), 2U);
  EXPECT_EQ(t.metadata.aborted(), "recovered after a crash");
  EXPECT_EQ(run({"replay", "--recover", (dir_ / "run.csv.partial").string()}).exit_code, 2)
      << "never overwrites";
}

}  // namespace

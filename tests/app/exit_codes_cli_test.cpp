// End-to-end: main() alone maps failures to exit codes (app/cli.h). Each kind is provoked through
// the real binary: usage (2), invalid input including an unwritable output found before the
// motor moves (3), refused (4), device fault (5), aborted (6), database (7).

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "base/file.h"
#include "rapid_process.h"
#include "tests/app/batch_trials_fixture.h"
#include "tests/temp_dir.h"

namespace {

using rapid::testing::ProcessResult;
using rapid::testing::runRapid;
using ::testing::EndsWith;
using ::testing::HasSubstr;
using ::testing::Not;
using ::testing::StartsWith;

using rapid::testing::kSourceDir;

class ExitCodes : public ::testing::Test {
 protected:
  ProcessResult run(const std::vector<std::string>& args) { return runRapid(args, dir_); }
  std::vector<std::string> simRun(const std::string& out) const {
    return {"run",        "--motor", "maxon-amax22-64", "--serial", "s", "--bolts", "4",
            "--duration", "3",       "--out",           out};
  }
  /// Nothing but the process's own captured output is in the directory.
  void expectNoTrialFiles() const {
    for (const auto& e : std::filesystem::recursive_directory_iterator(dir_)) {
      const auto ext = e.path().extension();
      EXPECT_TRUE(ext == ".stdout" || ext == ".stderr" || e.is_directory()) << e.path();
    }
  }
  rapid::testing::TempDir tmp_{"exit-codes"};
  const std::filesystem::path& dir_ = tmp_.path();
};

TEST_F(ExitCodes, AUsageErrorIsOneLineAndAPointerToHelp) {
  const auto r = run({"identify", "--no-such-option"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, StartsWith("rapid identify: Unknown option 'no-such-option'."));
  EXPECT_THAT(r.err, EndsWith("Run 'rapid identify --help' for the options.\n"));
  EXPECT_THAT(r.err, Not(HasSubstr("Usage:")));
  // A value that breaks its rule names the option, the value and the rule.
  const auto bad = run({"run", "--motor", "maxon-amax22-64", "--serial", "s", "--bolts", "2",
                        "--max-current", "-1"});
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_THAT(bad.err, HasSubstr("--max-current: expected a finite number > 0, got -1"));
  const auto range = run({"sim", "mip", "--out", "x.csv", "--duration", "1e-9"});
  EXPECT_EQ(range.exit_code, 2);
  // Shortest round-trip numbers in the rule, not std::to_string's "0.010000".
  EXPECT_THAT(range.err, HasSubstr("--duration: expected a number in [0.01, 600], got 1e-09"));
}

TEST_F(ExitCodes, HelpAllIsHelp) {
  for (const std::string command : {"run", "identify", "batch", "db", "sim"}) {
    const auto r = run({command, "--help-all"});
    EXPECT_EQ(r.exit_code, 0) << command << ": " << r.err;
    EXPECT_THAT(r.out, HasSubstr("Exit codes:")) << command;
  }
}

TEST_F(ExitCodes, AnUnwritableOutputIsInvalidInputBeforeTheMotorMoves) {
  // Was exit 5 "device fault" after the backend had started.
  auto r = run(simRun((dir_ / "no-such-dir" / "t.csv").string()));
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_THAT(r.err, HasSubstr("no-such-dir does not exist"));
  r = run(simRun(dir_.string()));
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_THAT(r.err, HasSubstr("is a directory"));
  EXPECT_THAT(r.err, Not(HasSubstr("rapid run:    ")));  // no progress: nothing ran
  const std::string trial = (kSourceDir / "fixtures/trials/amax22-sim-01.csv").string();
  r = run({"replay", trial, "--out", (dir_ / "no-such-dir" / "r.csv").string()});
  EXPECT_EQ(r.exit_code, 3) << r.err;
  expectNoTrialFiles();
}

TEST_F(ExitCodes, ANameTheTrialHeaderCannotHoldIsRefusedBeforeTheMotorMoves) {
  // Was exit 1 "internal error": the trial writer's refusal escaped as std::invalid_argument.
  auto args = simRun((dir_ / "t.csv").string());
  args[4] = "A22\n009";  // --serial
  auto r = run(args);
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_THAT(r.err, HasSubstr("--serial: expected a name on one line, without control "
                               "characters, got \"A22\\n009\""));
  r = run({"batch", (kSourceDir / "fixtures/trials").string(), "--lot", "L\t1", "--db",
           (dir_ / "r.db").string()});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_THAT(r.err, HasSubstr("--lot: expected a name on one line"));
  // A motor file whose model spans two lines: invalid input, named.
  std::string motor = rapid::base::readFile(kSourceDir / "fixtures/motors/maxon-amax22-64.json");
  const std::string model_key = "\"model\": \"";
  const auto at = motor.find(model_key);
  ASSERT_NE(at, std::string::npos);
  motor.insert(at + model_key.size(), "two\\nlines ");
  const auto motor_file = dir_ / "two-lines.json";
  std::ofstream(motor_file) << motor;
  args = simRun((dir_ / "t.csv").string());
  args[2] = motor_file.string();  // --motor
  r = run(args);
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_THAT(r.err, HasSubstr("trial metadata motor: value must fit on one line"));
  std::filesystem::remove(motor_file);
  expectNoTrialFiles();
}

TEST_F(ExitCodes, ARefusedIdentificationAfterARunSaysWhereTheTrialIs) {
  // 0.05 V never overcomes the motor's friction: the trial is saved, the fit refused.
  auto args = simRun((dir_ / "still.csv").string());
  args.insert(args.end(), {"--max-voltage", "0.05"});
  const auto r = run(args);
  EXPECT_EQ(r.exit_code, 4) << r.err;
  EXPECT_THAT(r.err, HasSubstr("trial saved to " + (dir_ / "still.csv").string() +
                               ", but identification refused"));
  EXPECT_TRUE(std::filesystem::exists(dir_ / "still.csv"));
  EXPECT_THAT(r.out, HasSubstr("wrote "));
}

TEST_F(ExitCodes, EachKindHasItsCode) {
  const std::string map = (kSourceDir / "electrical/channel-maps/ni-pci-6221.json").string();
  // 5: the device cannot be opened.
  auto r = run({"run", "--backend", "comedi", "--device", (dir_ / "comedi9").string(),
                "--channel-map", map, "--motor", "maxon-amax22-64", "--serial", "s", "--bolts", "0",
                "--out", (dir_ / "t.csv").string()});
  EXPECT_EQ(r.exit_code, 5) << r.err;
  // 6: a safety limit.
  auto args = simRun((dir_ / "a.csv").string());
  args.insert(args.end(), {"--max-current", "0.05", "--no-identify"});
  r = run(args);
  EXPECT_EQ(r.exit_code, 6) << r.err;
  EXPECT_THAT(r.err, HasSubstr("marked aborted"));
  // 7: a database that is not one.
  std::ofstream(dir_ / "not.db") << "this is not an SQLite database, just text long enough to "
                                    "be read as a header and refused by the library";
  r = run({"db", "motors", "--db", (dir_ / "not.db").string()});
  EXPECT_EQ(r.exit_code, 7) << r.err;
  EXPECT_THAT(r.err, HasSubstr("rapid db: "));
  // 3: a malformed input file, with its location; 4: a refused spin-down.
  std::ofstream(dir_ / "bad.json") << "{\"jb_kgm2\": }";
  r = run({"identify", (kSourceDir / "fixtures/trials/amax22-sim-01.csv").string(), "--rig",
           (dir_ / "bad.json").string()});
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_THAT(r.err, HasSubstr("bad.json"));
  r = run({"spindown", (kSourceDir / "fixtures/spindown/bad/no-spin.csv").string()});
  EXPECT_EQ(r.exit_code, 4) << r.err;
  EXPECT_THAT(r.err, HasSubstr("refused"));
}

}  // namespace

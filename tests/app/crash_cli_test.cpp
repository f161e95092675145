// Crashes (issue 17): `rapid run` and `rapid batch` killed with SIGKILL at seeded random moments,
// 120 times in all (a third of that in the ASan+UBSan build, where each process start costs
// seconds: there the checks look for memory errors on the recovery paths, and the Release pass
// makes the full count). After each kill: the trial file is absent or valid, a `.partial` left
// behind is valid up to its last flush and `replay --recover` turns it into a trial marked aborted;
// the database passes PRAGMA integrity_check and holds only whole trials (each with its
// identification and its lot membership); and a rerun completes. The counts are printed (the
// README's crash table quotes them) and must show nothing lost.

#include <gtest/gtest.h>

#include <SQLiteCpp/SQLiteCpp.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "daq/trial_file.h"
#include "tests/app/batch_process_helpers.h"
#include "tests/sanitized_build.h"
#include "tests/temp_dir.h"

namespace rapid::testing {
namespace {

constexpr std::uint32_t kSeed = 17;
constexpr int kRunKills = kSanitizedBuild ? 20 : 60;
constexpr int kBatchRounds = kSanitizedBuild ? 2 : 6;
constexpr int kBatchKillsPerRound = 10;

/// What one campaign of kills found.
struct Tally {
  int tried = 0;
  int survived = 0;  ///< every check passed
  int lost = 0;      ///< a check failed: data gone or unreadable
  int partial_recovered = 0;
  int killed_mid_run = 0;  ///< the kill came before the process finished
  void report(const char* what) const {
    std::printf(
        "crash table: %s: tried %d, survived %d, lost %d (killed mid-run %d, .partial "
        "recovered %d)\n",
        what, tried, survived, lost, killed_mid_run, partial_recovered);
  }
};

/// The environment of the processes the tests kill: their temporary directory inside the test's
/// own, so that what a killed process leaves there goes with it. SQLite spills a statement
/// journal past 64 KiB (eight of rapid's 8 KiB pages) to a file, etilqs_*, which it unlinks
/// right after creating it; a kill between the two leaves the file behind (one was left in the
/// first five suite runs with a temporary directory of their own, which scripts/test.sh now
/// checks is empty at the end).
std::vector<std::string> killedProcessEnv(const TempDir& dir) {
  const auto tmp = dir / "tmp";
  std::filesystem::create_directories(tmp);
  return {"TMPDIR=" + tmp.string(), "SQLITE_TMPDIR=" + tmp.string()};
}

/// Kills `p` after `delay`; true if it was still running then.
bool killAfter(RapidProcess& p, std::chrono::microseconds delay) {
  std::this_thread::sleep_for(delay);
  p.kill9();
  return p.wait().exit_code == -1;
}

std::chrono::microseconds timeOf(const std::vector<std::string>& args,
                                 const std::filesystem::path& dir) {
  const auto t0 = std::chrono::steady_clock::now();
  const RunResult r = runRapid(args, dir);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::steady_clock::now() -
                                                               t0);
}

TEST(Crash, RunKilledAtRandomLeavesAValidOrRecoverableTrialAndRerunsCleanly) {
  TempDir dir("crash-run");
  const std::string source(RAPID_SOURCE_DIR);
  const auto out = dir / "t.csv";
  const std::vector<std::string> args{"run",
                                      "--motor",
                                      source + "/fixtures/motors/maxon-amax22-64.json",
                                      "--rig",
                                      source + "/fixtures/rig/rapid-rig.json",
                                      "--serial",
                                      "K1",
                                      "--bolts",
                                      "2",
                                      "--duration",
                                      "20",
                                      "--no-identify",
                                      "--force",
                                      "--out",
                                      out.string()};
  // Kill moments spread over the whole of a run (and a little past it), measured here: the
  // shortest of three runs, so that a first run slowed by other tests' load (ctest -j) does not
  // spread the kills past the end of the later, faster runs (a quiet machine kills about half
  // the runs mid-run; the check below wants more than a third).
  const auto full =
      std::min({timeOf(args, dir.path()), timeOf(args, dir.path()), timeOf(args, dir.path())});
  std::mt19937 rng(kSeed);
  std::uniform_int_distribution<long> moment(0, full.count() * 6 / 5);
  Tally tally;
  for (int i = 0; i < kRunKills; ++i) {
    std::filesystem::remove(out);
    std::filesystem::remove(dir / "t.csv.partial");
    ++tally.tried;
    bool ok = true;
    {
      RapidProcess p(args, dir.path(), "kill", killedProcessEnv(dir));
      tally.killed_mid_run += killAfter(p, std::chrono::microseconds(moment(rng))) ? 1 : 0;
    }
    if (std::filesystem::exists(out)) {
      try {
        (void)daq::readTrialFile(out);
      } catch (const std::exception& e) {
        ADD_FAILURE() << "kill " << i << ": " << out << " is not a valid trial: " << e.what();
        ok = false;
      }
    }
    const auto partial = dir / "t.csv.partial";
    if (std::filesystem::exists(partial)) {
      std::filesystem::remove(dir / "recovered.csv");
      const RunResult rec = runRapid(
          {"replay", "--recover", partial.string(), "--out", (dir / "recovered.csv").string()},
          dir.path());
      if (rec.exit_code == 0) {
        const daq::Trial t = daq::readTrialFile(dir / "recovered.csv");
        ok = ok && t.metadata.aborted().has_value();
        ++tally.partial_recovered;
      } else if (rec.err.find("no header row") == std::string::npos &&
                 rec.err.find("empty file") == std::string::npos &&
                 rec.err.find("metadata only") == std::string::npos) {
        // Killed before the header was flushed: nothing was recorded yet, nothing to lose.
        ADD_FAILURE() << "kill " << i << ": --recover failed: " << rec.err;
        ok = false;
      }
    }
    // Every fifth kill is followed by a rerun over what it left (the rerun must complete).
    if (i % 5 == 0) {
      const RunResult again = runRapid(args, dir.path());
      EXPECT_EQ(again.exit_code, 0) << again.err;
      ok = ok && again.exit_code == 0 && daq::readTrialFile(out).size() == 2001U;
    }
    (ok ? tally.survived : tally.lost) += 1;
  }
  tally.report("rapid run");
  EXPECT_EQ(tally.lost, 0);
  EXPECT_GT(tally.killed_mid_run, kRunKills / 3) << "the kills must land inside runs";
}

std::vector<std::string> writeCrashTrials(const std::filesystem::path& dir, int n) {
  std::filesystem::create_directories(dir);
  std::vector<std::string> files;
  for (int i = 0; i < n; ++i) {
    SimTrialSpec spec;
    static const char* const kSerials[] = {"C0", "C1", "C2"};
    spec.serial = kSerials[i % 3];
    spec.seed = static_cast<std::uint64_t>(300 + i);
    spec.duration_s = 12.0;
    std::string name = "c";
    name += std::to_string(i);
    name += ".csv";
    daq::writeTrialFile(dir / name, simulatedTrial(spec));
    files.push_back((dir / name).string());
  }
  return files;
}

std::int64_t count(SQLite::Database& c, const std::string& sql) {
  return c.execAndGet(sql).getInt64();
}

TEST(Crash, BatchKilledAtRandomLeavesOnlyWholeTrialsAndResumes) {
  TempDir dir("crash-batch");
  const auto files = writeCrashTrials(dir / "trials", 6);
  std::mt19937 rng(kSeed + 1);
  Tally tally;
  const auto argsFor = [&](const std::filesystem::path& db) {
    std::vector<std::string> a{"batch", "--lot", "K", "--db", db.string(), "--jobs", "2"};
    a.insert(a.end(), files.begin(), files.end());
    return a;
  };
  const auto full = timeOf(argsFor(dir / "timing.db"), dir.path());
  std::uniform_int_distribution<long> moment(0, full.count() * 6 / 5);
  for (int round = 0; round < kBatchRounds; ++round) {
    // Each round kills batches over one database again and again (each resumes what the last
    // left), then lets one finish.
    std::string db_name = std::to_string(round);
    db_name += ".db";
    const auto db = dir / db_name;
    for (int k = 0; k < kBatchKillsPerRound; ++k) {
      ++tally.tried;
      {
        RapidProcess p(argsFor(db), dir.path(), "kill", killedProcessEnv(dir));
        tally.killed_mid_run += killAfter(p, std::chrono::microseconds(moment(rng))) ? 1 : 0;
      }
      bool ok = true;
      if (std::filesystem::exists(db)) {
        SQLite::Database c(db.string(), SQLite::OPEN_READWRITE);
        c.setBusyTimeout(10000);
        const std::string integrity = c.execAndGet("PRAGMA integrity_check").getString();
        EXPECT_EQ(integrity, "ok") << "round " << round << " kill " << k;
        ok = integrity == "ok";
        // A kill while the schema is being created leaves no schema yet, or one part-way
        // through its migrations (each commits on its own; the next open carries on): the
        // whole-trial check needs the tables it reads.
        const char* tables_present =
            "SELECT COUNT(*) FROM sqlite_master WHERE type = 'table' AND name IN ('trials', "
            "'identifications', 'lot_trials')";
        if (ok && count(c, tables_present) == 3) {
          const std::int64_t trials = count(c, "SELECT COUNT(*) FROM trials");
          const std::int64_t partial =
              count(c,
                    "SELECT COUNT(*) FROM trials t WHERE NOT EXISTS (SELECT 1 FROM identifications "
                    "i WHERE i.trial_id = t.id) OR NOT EXISTS (SELECT 1 FROM lot_trials l WHERE "
                    "l.trial_id = t.id)");
          EXPECT_EQ(partial, 0) << "round " << round << " kill " << k << ": " << trials
                                << " trials";
          ok = ok && partial == 0 && trials <= static_cast<std::int64_t>(files.size());
        }
      }
      (ok ? tally.survived : tally.lost) += 1;
    }
    const RunResult done = runRapid(argsFor(db), dir.path());
    EXPECT_EQ(done.exit_code, 0) << done.err;
    SQLite::Database c(db.string(), SQLite::OPEN_READONLY);
    EXPECT_EQ(count(c, "SELECT COUNT(*) FROM trials"), static_cast<std::int64_t>(files.size()));
    EXPECT_EQ(count(c, "SELECT COUNT(*) FROM identifications"),
              static_cast<std::int64_t>(files.size()));
  }
  tally.report("rapid batch");
  EXPECT_EQ(tally.lost, 0);
  EXPECT_GT(tally.killed_mid_run, kBatchRounds * kBatchKillsPerRound / 4)
      << "the kills must land inside batches";
}

}  // namespace
}  // namespace rapid::testing

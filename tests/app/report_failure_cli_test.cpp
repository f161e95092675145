// The one mapping from failures to exit codes (app/cli.h, reportFailure): every kind, the library
// errors main() knows, and anything else as an internal error, with the message it prints.
#include <gtest/gtest.h>

#include <cstdio>
#include <stdexcept>
#include <string>

#include "app/cli.h"
#include "base/error.h"
#include "base/file.h"
#include "daq/backend.h"
#include "daq/trial_file.h"
#include "ident/motor_fit.h"
#include "store/store.h"

namespace rapid::app {
namespace {

struct Reported {
  int code = -1;
  std::string text;
};

/// Throws `error`, lets reportFailure handle it, returns the code and what it printed.
template <class E>
Reported report(const E& error) {
  std::FILE* err = std::tmpfile();
  Reported r;
  try {
    throw error;
  } catch (...) {
    r.code = reportFailure("cmd", err);
  }
  std::rewind(err);
  char buf[512];
  while (std::fgets(buf, sizeof buf, err) != nullptr) r.text += buf;
  std::fclose(err);
  return r;
}

TEST(ReportFailure, EachKindHasItsCodeAndTheMessageIsPrintedOnce) {
  EXPECT_EQ(report(UsageError("--x 'y': expected z")).code, kExitUsage);
  EXPECT_EQ(report(UsageError("--x 'y': expected z")).text,
            "rapid cmd: --x 'y': expected z\nRun 'rapid cmd --help' for the options.\n");
  EXPECT_EQ(report(InvalidInput("f.csv: bad")).code, kExitInvalidInput);
  EXPECT_EQ(report(InvalidInput("f.csv: bad")).text, "rapid cmd: f.csv: bad\n");
  EXPECT_EQ(report(Refused("no")).code, kExitRefused);
  EXPECT_EQ(report(DeviceFault("gone")).code, kExitDevice);
  EXPECT_EQ(report(RunAborted("stopped")).code, kExitAborted);
  EXPECT_EQ(report(StoreFailure("locked")).code, kExitStore);
}

TEST(ReportFailure, LibraryErrorsKeepTheirMeaning) {
  EXPECT_EQ(report(daq::TrialFormatError("t.csv", 3, 4, "bad duty")).code, kExitInvalidInput);
  EXPECT_EQ(report(daq::TrialFormatError("t.csv", 3, 4, "bad duty")).text,
            "rapid cmd: t.csv:3:4: bad duty\n");
  const Reported refused = report(ident::IdentificationRefused("too few samples"));
  EXPECT_EQ(refused.code, kExitRefused);
  EXPECT_EQ(refused.text, "rapid cmd: refused: too few samples\n");
  // base/error.h and base/file.h: bad input and OS errors on a named file are exit 3.
  EXPECT_EQ(report(base::InputError("rig.json", 3, 14, "/jb_kgm2: expected x, got y")).text,
            "rapid cmd: rig.json:3:14: /jb_kgm2: expected x, got y\n");
  EXPECT_EQ(report(base::InputError("rig.json", 3, 14, "m")).code, kExitInvalidInput);
  EXPECT_EQ(report(base::InvalidValue("SweepOptions.duration_s", "a finite number > 0", "-1")).code,
            kExitInvalidInput);
  EXPECT_EQ(report(base::FileError("out/t.csv", "write", 28)).code, kExitInvalidInput);
  EXPECT_EQ(report(daq::DeviceError("read failed")).code, kExitDevice);
  EXPECT_EQ(report(store::DatabaseError("rapid.db: database is locked", true)).code, kExitStore);
  EXPECT_EQ(report(store::StoreError("newer schema")).code, kExitStore);
}

TEST(ReportFailure, AnythingElseIsAnInternalErrorWithItsMessage) {
  // An I/O error nobody translated is a bug to report, not a device fault.
  const Reported io = report(std::runtime_error("cannot open x.partial"));
  EXPECT_EQ(io.code, kExitInternal);
  EXPECT_EQ(io.text, "rapid cmd: internal error: cannot open x.partial\n");
  EXPECT_EQ(report(std::logic_error("broken invariant")).code, kExitInternal);
  EXPECT_EQ(report(42).code, kExitInternal);
  EXPECT_EQ(report(42).text, "rapid cmd: internal error: an exception of unknown type\n");
}

}  // namespace
}  // namespace rapid::app

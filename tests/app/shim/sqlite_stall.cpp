// A test-only LD_PRELOAD shim that freezes a process inside an SQLite write transaction, so the
// SIGKILL test can kill `rapid batch` at a known point without a hook in rapid itself.
//
// It interposes sqlite3_step (libsqlite3 is a shared library, so the call from rapid resolves
// here first). After the Nth successful step of a statement whose SQL starts with
// RAPID_STALL_SQL_PREFIX, it creates the file RAPID_STALL_MARKER and sleeps forever: the import
// transaction is open (its rows are written, COMMIT has not run) and stays open until the test
// kills the process. Without the variables set it only forwards.

#include <dlfcn.h>
#include <fcntl.h>
#include <sqlite3.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <cstring>

namespace {

using StepFn = int (*)(sqlite3_stmt*);

StepFn realStep() {
  static const StepFn fn = reinterpret_cast<StepFn>(dlsym(RTLD_NEXT, "sqlite3_step"));
  return fn;
}

std::atomic<long> g_matches{0};

}  // namespace

extern "C" int sqlite3_step(sqlite3_stmt* statement) {
  const int rc = realStep()(statement);
  const char* prefix = std::getenv("RAPID_STALL_SQL_PREFIX");
  const char* marker = std::getenv("RAPID_STALL_MARKER");
  const char* at = std::getenv("RAPID_STALL_AT");
  const char* sql = sqlite3_sql(statement);
  if (prefix == nullptr || marker == nullptr || at == nullptr || sql == nullptr ||
      std::strncmp(sql, prefix, std::strlen(prefix)) != 0 || rc != SQLITE_DONE) {
    return rc;
  }
  if (g_matches.fetch_add(1) + 1 == std::atol(at)) {
    const int fd = ::open(marker, O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) ::close(fd);
    for (;;) ::pause();
  }
  return rc;
}

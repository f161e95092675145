// This VM's cost of a checkpoint's copy pattern (issue 15, fifteenth session; docs/benchmarks.md,
// "fifteenth session"): 96 MiB copied from a cached "log" file into a new "database" file that
// grows, once as SQLite's checkpoint does it (an 8 KiB pread and an 8 KiB pwrite a page), once as
// rapid's VFS gathers it (fifteen pages, 122,880 bytes, a call: the most SQLite's unix VFS passes
// to one call is 0x1ffff bytes). Each way three times, alternated. Not built by CMake:
//
//   gcc -O2 -o /tmp/copy_costs tests/bench/copy_costs.c && /tmp/copy_costs /tmp/copy_costs
#define _GNU_SOURCE
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

enum { kPage = 8192, kGathered = 15 * kPage, kTotal = 96 << 20 };

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + (double)t.tv_nsec * 1e-9;
}

static char buffer[kGathered];

/// Copies the log into a fresh database file in pieces of `piece` bytes; the seconds it took.
static double copy(int log, const char* db_path, size_t piece) {
  const int db = open(db_path, O_RDWR | O_CREAT | O_TRUNC, 0644);
  if (db < 0) {
    perror(db_path);
    exit(1);
  }
  const double start = now();
  for (off_t at = 0; at < kTotal; at += (off_t)piece) {
    const size_t n = (size_t)(kTotal - at) < piece ? (size_t)(kTotal - at) : piece;
    if (pread(log, buffer, n, at) != (ssize_t)n || pwrite(db, buffer, n, at) != (ssize_t)n) {
      perror("copy");
      exit(1);
    }
  }
  const double seconds = now() - start;
  close(db);
  unlink(db_path);
  return seconds;
}

int main(int argc, char** argv) {
  if (argc != 2) {
    fprintf(stderr, "usage: copy_costs SCRATCH_PREFIX\n");
    return 2;
  }
  char log_path[4096], db_path[4096];
  snprintf(log_path, sizeof log_path, "%s.log", argv[1]);
  snprintf(db_path, sizeof db_path, "%s.db", argv[1]);
  const int log = open(log_path, O_RDWR | O_CREAT | O_TRUNC, 0644);
  if (log < 0) {
    perror(log_path);
    return 1;
  }
  memset(buffer, 0x5a, sizeof buffer);
  for (off_t at = 0; at < kTotal; at += kGathered) {
    const size_t n = kTotal - at < kGathered ? (size_t)(kTotal - at) : kGathered;
    if (pwrite(log, buffer, n, at) != (ssize_t)n) {
      perror("log");
      return 1;
    }
  }
  for (int round = 0; round < 3; ++round) {
    const double paged = copy(log, db_path, kPage);
    const double gathered = copy(log, db_path, kGathered);
    printf("96 MiB: a page a call %.1f ms (%d calls each way), fifteen pages a call %.1f ms\n",
           paged * 1e3, kTotal / kPage, gathered * 1e3);
  }
  close(log);
  unlink(log_path);
  return 0;
}

// Counts the instructions a program executes inside the calls of one of its functions (callees
// included) by single-stepping it with ptrace (issue 15, eleventh session): for the AVX-512 row
// kernel, which valgrind cannot run (it has no AVX-512) on a VM whose perf exposes no hardware
// counters. Deterministic: the same program, input and build give the same count. Slow (about
// 30,000 steps a second on this VM), so it stops after BUDGET steps; it reports the rows the
// kernel appended to its trial in those steps (parseRowsVector's third argument is a RowLoop,
// whose first member is the Trial&; Trial::time_s, a std::vector<double>, at byte 24 of Trial).
// With STEPCOUNT_HIST=FILE it also writes how often each instruction ran (offsets in the
// executable, for `objdump -d`).
//
//   gcc -O2 -o /tmp/stepcount tests/bench/stepcount.c
//   f=$(nm build/tests/bench/trial_tokens_run | grep parseRowsVector | cut -c1-16)
//   /tmp/stepcount $f 3000000 -- build/tests/bench/trial_tokens_run DIR 1
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ptrace.h>
#include <sys/types.h>
#include <sys/user.h>
#include <sys/wait.h>
#include <unistd.h>

static uint64_t load_base(pid_t pid, const char* exe) {
  char path[64], line[4096], real[4096];
  snprintf(path, sizeof path, "/proc/%d/maps", (int)pid);
  FILE* f = fopen(path, "r");
  if (f == NULL || realpath(exe, real) == NULL) {
    perror("stepcount: maps");
    exit(1);
  }
  while (fgets(line, sizeof line, f)) {
    if (strstr(line, real)) {
      fclose(f);
      return strtoull(line, NULL, 16);
    }
  }
  fprintf(stderr, "stepcount: no mapping of %s\n", real);
  exit(1);
}

static uint64_t peek(pid_t pid, uint64_t address) {
  return (uint64_t)ptrace(PTRACE_PEEKDATA, pid, (void*)address, 0);
}

static uint64_t rows_of(pid_t pid, uint64_t loop) {
  const uint64_t trial = peek(pid, loop);
  return (peek(pid, trial + 32) - peek(pid, trial + 24)) / 8;
}

enum { kHistogram = 1 << 20 };
static uint64_t histogram_ip[kHistogram], histogram_count[kHistogram];

int main(int argc, char** argv) {
  if (argc < 5 || strcmp(argv[3], "--") != 0) {
    fprintf(stderr, "usage: stepcount HEX_OFFSET BUDGET -- PROGRAM ARGS...\n");
    return 2;
  }
  const uint64_t offset = strtoull(argv[1], NULL, 16);
  const uint64_t budget = strtoull(argv[2], NULL, 10);
  const char* histogram_path = getenv("STEPCOUNT_HIST");
  const pid_t pid = fork();
  if (pid == 0) {
    ptrace(PTRACE_TRACEME, 0, 0, 0);
    const int devnull = open("/dev/null", O_WRONLY);
    dup2(devnull, 1);
    execv(argv[4], argv + 4);
    perror("stepcount: execv");
    _exit(127);
  }
  int status = 0;
  waitpid(pid, &status, 0);  // stopped at the exec
  const uint64_t base = load_base(pid, argv[4]);
  const uint64_t entry = base + offset;
  errno = 0;
  const long original = ptrace(PTRACE_PEEKTEXT, pid, (void*)entry, 0);
  if (errno != 0) {
    perror("stepcount: peek");
    return 1;
  }
  const long trapped = (long)(((unsigned long)original & ~0xFFUL) | 0xCCUL);  // int3
  ptrace(PTRACE_POKETEXT, pid, (void*)entry, (void*)trapped);
  uint64_t calls = 0, steps = 0, rows = 0;
  while (steps < budget) {
    ptrace(PTRACE_CONT, pid, 0, 0);
    waitpid(pid, &status, 0);
    if (WIFEXITED(status)) break;
    if (!WIFSTOPPED(status) || WSTOPSIG(status) != SIGTRAP) {
      fprintf(stderr, "stepcount: stopped by signal %d\n", WSTOPSIG(status));
      return 1;
    }
    struct user_regs_struct regs;
    ptrace(PTRACE_GETREGS, pid, 0, &regs);
    if (regs.rip - 1 != entry) {
      fprintf(stderr, "stepcount: a trap not at the function\n");
      return 1;
    }
    regs.rip = entry;  // the call runs the original instruction
    ptrace(PTRACE_SETREGS, pid, 0, &regs);
    ptrace(PTRACE_POKETEXT, pid, (void*)entry, (void*)original);
    const uint64_t return_sp = regs.rsp + 8, return_ip = peek(pid, regs.rsp);
    const uint64_t loop = regs.rdx, rows_before = rows_of(pid, loop);
    ++calls;
    for (;;) {
      ptrace(PTRACE_SINGLESTEP, pid, 0, 0);
      waitpid(pid, &status, 0);
      ++steps;
      ptrace(PTRACE_GETREGS, pid, 0, &regs);
      if (histogram_path != NULL) {
        uint64_t h = (regs.rip * 0x9E3779B97F4A7C15ULL) >> 44;
        while (histogram_count[h] != 0 && histogram_ip[h] != regs.rip)
          h = (h + 1) & (kHistogram - 1);
        histogram_ip[h] = regs.rip;
        ++histogram_count[h];
      }
      if ((regs.rip == return_ip && regs.rsp == return_sp) || steps >= budget) break;
    }
    rows += rows_of(pid, loop) - rows_before;
    ptrace(PTRACE_POKETEXT, pid, (void*)entry, (void*)trapped);
  }
  kill(pid, SIGKILL);
  waitpid(pid, &status, 0);
  if (histogram_path != NULL) {
    FILE* f = fopen(histogram_path, "w");
    for (int i = 0; f != NULL && i < kHistogram; ++i) {
      if (histogram_count[i] != 0) {
        fprintf(f, "%llx %llu\n", (unsigned long long)(histogram_ip[i] - base),
                (unsigned long long)histogram_count[i]);
      }
    }
    if (f != NULL) fclose(f);
  }
  printf("calls %llu, rows taken %llu, instructions %llu, %.1f a row\n", (unsigned long long)calls,
         (unsigned long long)rows, (unsigned long long)steps,
         rows != 0 ? (double)steps / (double)rows : 0.0);
  return 0;
}

// Reading a lot's CSV files on this VM (issue 15, eleventh session; docs/benchmarks.md, "the
// writer's queue holds blobs"): read(2) into reused buffers, whole or in pieces, each piece
// scanned right after it is read (newlines counted), against mmap, plain, MAP_POPULATE or
// madvise(SEQUENTIAL | WILLNEED), scanned the same way. Not built by CMake:
//
//   gcc -O3 -march=native -o /tmp/read_costs tests/bench/read_costs.c
//   cat DIR/*.csv >/dev/null; /tmp/read_costs DIR read 1048576 1   # or: read 65536 6, mmap 0..2
#define _GNU_SOURCE
#include <fcntl.h>
#include <glob.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + (double)t.tv_nsec * 1e-9;
}

static unsigned long newlines(const unsigned char* p, size_t n) {
  unsigned long s = 0;
  for (size_t j = 0; j < n; ++j) s += p[j] == '\n';
  return s;
}

int main(int argc, char** argv) {
  if (argc < 4) {
    fprintf(stderr, "usage: read_costs DIR read PIECE BUFFERS | read_costs DIR mmap 0|1|2\n");
    return 2;
  }
  char pattern[4096];
  snprintf(pattern, sizeof pattern, "%s/*.csv", argv[1]);
  glob_t g;
  if (glob(pattern, 0, NULL, &g) != 0) {
    fprintf(stderr, "no CSV files in %s\n", argv[1]);
    return 1;
  }
  const int use_mmap = strcmp(argv[2], "mmap") == 0;
  const size_t piece = use_mmap ? 0 : strtoul(argv[3], NULL, 10);
  const int buffers = use_mmap ? 1 : (argc > 4 ? atoi(argv[4]) : 1);
  const int mode = use_mmap ? atoi(argv[3]) : 0;
  enum { kBufferBytes = 1 << 20 };
  char* buffer[8];
  for (int b = 0; b < buffers && b < 8; ++b) {
    buffer[b] = malloc(kBufferBytes);
    memset(buffer[b], 0, kBufferBytes);
  }
  unsigned long lines = 0;
  const double t = now();
  for (size_t i = 0; i < g.gl_pathc; ++i) {
    const int fd = open(g.gl_pathv[i], O_RDONLY);
    if (fd < 0) {
      perror(g.gl_pathv[i]);
      return 1;
    }
    if (use_mmap) {
      struct stat st;
      fstat(fd, &st);
      void* m = mmap(NULL, (size_t)st.st_size, PROT_READ,
                     MAP_PRIVATE | (mode == 1 ? MAP_POPULATE : 0), fd, 0);
      if (m == MAP_FAILED) {
        perror("mmap");
        return 1;
      }
      if (mode == 2) madvise(m, (size_t)st.st_size, MADV_SEQUENTIAL | MADV_WILLNEED);
      lines += newlines(m, (size_t)st.st_size);
      munmap(m, (size_t)st.st_size);
    } else {
      char* b = buffer[i % (size_t)(buffers < 8 ? buffers : 8)];
      size_t at = 0;
      ssize_t n;
      while (at < kBufferBytes &&
             (n = read(fd, b + at, piece < kBufferBytes - at ? piece : kBufferBytes - at)) > 0) {
        lines += newlines((const unsigned char*)b + at, (size_t)n);
        at += (size_t)n;
      }
    }
    close(fd);
  }
  printf("%zu files, %lu lines, %.3f s\n", g.gl_pathc, lines, now() - t);
  return 0;
}

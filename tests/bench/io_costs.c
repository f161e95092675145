// This VM's costs of the system calls under rapid batch's store and reader (issue 15, eleventh
// session; docs/benchmarks.md, "the writer's queue holds blobs"): a trivial call; a WAL-like
// frame (24-byte header, 16 KiB page) written as SQLite writes it, two pwrites, against one
// pwrite a frame and twelve frames a pwrite, each into a new part of a file and over its cached
// pages; deleting the file. Not built by CMake:
//
//   gcc -O2 -o /tmp/io_costs tests/bench/io_costs.c && /tmp/io_costs /tmp/io_costs.bin
#define _GNU_SOURCE
#include <fcntl.h>
#include <stdio.h>
#include <time.h>
#include <unistd.h>

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + (double)t.tv_nsec * 1e-9;
}

enum { kFrames = 20000, kHeader = 24, kPage = 16384, kFrame = kHeader + kPage, kBatch = 12 };
static char frame[kFrame];
static char batch[kBatch * kFrame];

static void twoWrites(int fd) {
  for (int i = 0; i < kFrames; ++i) {
    const off_t at = (off_t)i * kFrame;
    if (pwrite(fd, frame, kHeader, at) != kHeader ||
        pwrite(fd, frame + kHeader, kPage, at + kHeader) != kPage) {
      perror("pwrite");
    }
  }
}
static void oneWrite(int fd) {
  for (int i = 0; i < kFrames; ++i) {
    if (pwrite(fd, frame, kFrame, (off_t)i * kFrame) != kFrame) perror("pwrite");
  }
}
static void batchWrites(int fd) {
  for (int i = 0; i < kFrames / kBatch; ++i) {
    if (pwrite(fd, batch, sizeof batch, (off_t)i * (off_t)sizeof batch) != (ssize_t)sizeof batch) {
      perror("pwrite");
    }
  }
}

/// Microseconds a frame of `write` into a new (truncated) file, then over the same cached pages.
static void measure(int fd, const char* what, void (*write)(int), int frames) {
  if (ftruncate(fd, 0) != 0) perror("ftruncate");
  double t = now();
  write(fd);
  const double fresh = (now() - t) / frames * 1e6;
  t = now();
  write(fd);
  printf("%-26s %.2f us a frame new, %.2f us over cached pages\n", what, fresh,
         (now() - t) / frames * 1e6);
}

int main(int argc, char** argv) {
  const char* path = argc > 1 ? argv[1] : "/tmp/io_costs.bin";
  const int fd = open(path, O_RDWR | O_CREAT | O_TRUNC, 0644);
  if (fd < 0) {
    perror(path);
    return 1;
  }
  double t = now();
  for (int i = 0; i < kFrames; ++i) (void)getppid();
  printf("getppid                    %.2f us\n", (now() - t) / kFrames * 1e6);
  measure(fd, "2 pwrites a frame", twoWrites, kFrames);
  measure(fd, "1 pwrite a frame", oneWrite, kFrames);
  measure(fd, "12 frames a pwrite", batchWrites, kFrames / kBatch * kBatch);
  t = now();
  unlink(path);
  close(fd);
  printf("unlink + close             %.1f ms (%.0f MB)\n", (now() - t) * 1e3,
         (double)(kFrames / kBatch * kBatch) * kFrame / 1e6);
  return 0;
}

// The batch's parse + encode + compress path on its own (issue 15, sixth pass A; the store's
// blob since the seventh pass B): reads the first N trial files of a folder one after another
// with one daq::TrialFileReader (as a `rapid batch` worker does), encodes each one's tokens with
// daq::encodeTrialTokens, makes the blob the store keeps of them (store::compressTrialTokens:
// the encoding again, then zstd), and prints the thread's CPU time of each stage, the blobs'
// bytes, and one FNV-1a hash of every layout (sizes included), so that a change of the reader or
// the encoder can be checked to give the same bytes, and counted with callgrind.
// Each file is also read once more into a buffer of its own just before the reader reads it
// (timed apart, seventh pass A): "parse CPU" less that "read CPU" is the parser's own time,
// without the read(2) copy of the bytes that both include.
//
//   build/tests/bench/trial_tokens_run /tmp/lots/lot1000 [N] [ROUNDS]
//   valgrind --tool=callgrind build/tests/bench/trial_tokens_run /tmp/lots/lot1000 30
//   RAPID_TRIAL_ROWS=portable build/tests/bench/trial_tokens_run ...   (the scalar rows)
//   RAPID_TRIAL_ENCODER=portable build/tests/bench/trial_tokens_run ...   (the scalar encoder)
// (valgrind has no AVX-512, so under it the reader always takes the scalar rows.)
//
// Files outside the tokens' grammar are counted, and hashed as one marker byte. A second hash,
// of every trial's columns and gaps (their bytes: the doubles bit for bit), checks that two
// builds or the two row kernels read the same values (eleventh session).

#include <time.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <string>
#include <vector>

#include "base/file.h"
#include "daq/trial_file.h"
#include "daq/trial_tokens.h"
#include "store/trial_codec.h"

namespace {

double threadCpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

/// FNV-1a, 64 bits: a check that two builds wrote the same bytes, not a cryptographic hash.
std::uint64_t fnv1a(std::uint64_t h, const char* p, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) {
    h ^= static_cast<unsigned char>(p[i]);
    h *= 0x100000001b3U;
  }
  return h;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || argc > 4) {
    std::fprintf(stderr, "usage: trial_tokens_run DIR [N] [ROUNDS]\n");
    return 2;
  }
  try {
    std::vector<std::filesystem::path> files;
    for (const auto& e : std::filesystem::directory_iterator(argv[1])) {
      if (e.path().extension() == ".csv") files.push_back(e.path());
    }
    std::sort(files.begin(), files.end());
    if (argc >= 3) files.resize(std::min<std::size_t>(files.size(), std::stoul(argv[2])));
    const int rounds = argc >= 4 ? std::stoi(argv[3]) : 1;
    rapid::daq::TrialFileReader reader;
    rapid::base::FileReadBuffer read_only;
    std::string layout, blob;
    double read_s = 0.0, parse_s = 0.0, encode_s = 0.0, blob_s = 0.0;
    std::uint64_t hash = 0xcbf29ce484222325U, values_hash = 0xcbf29ce484222325U;
    std::size_t rows = 0, outside = 0, layout_bytes = 0, blob_bytes = 0;
    for (int round = 0; round < rounds; ++round) {
      for (const auto& path : files) {
        const double r0 = threadCpuSeconds();
        (void)read_only.read(path);
        const double t0 = threadCpuSeconds();
        read_s += t0 - r0;
        const rapid::daq::Trial& trial = reader.read(path);
        double t1 = threadCpuSeconds();
        parse_s += t1 - t0;
        if (round > 0) continue;
        rows += trial.size();
        const auto hashColumn = [&values_hash](const auto& column) {
          values_hash = fnv1a(values_hash, reinterpret_cast<const char*>(column.data()),
                              column.size() * sizeof column[0]);
        };
        hashColumn(trial.time_s);
        hashColumn(trial.duty);
        hashColumn(trial.supply_v);
        hashColumn(trial.current_a);
        hashColumn(trial.encoder_counts);
        for (const rapid::daq::TimeGap& gap : trial.gaps) {
          const std::uint64_t where[2] = {gap.row, gap.line};
          values_hash = fnv1a(values_hash, reinterpret_cast<const char*>(where), sizeof where);
          values_hash = fnv1a(values_hash, reinterpret_cast<const char*>(&gap.gap_s), 8);
        }
        t1 = threadCpuSeconds();  // the values hash is neither the parse's time nor the encoder's
        if (!reader.tokens().valid) {
          ++outside;
          hash = fnv1a(hash, "-", 1);
          continue;
        }
        const std::size_t n = rapid::daq::encodeTrialTokens(reader.tokens(), layout);
        const double t2 = threadCpuSeconds();
        encode_s += t2 - t1;
        rapid::store::compressTrialTokens(reader.tokens(), blob);
        blob_s += threadCpuSeconds() - t2;
        blob_bytes += blob.size();
        layout_bytes += n;
        const std::uint64_t size = n;
        hash = fnv1a(hash, reinterpret_cast<const char*>(&size), sizeof size);
        hash = fnv1a(hash, layout.data(), n);
      }
    }
    std::printf("row kernel %s (RAPID_TRIAL_ROWS=portable for the scalar rows)\n",
                rapid::daq::trialRowKernel() == rapid::daq::TrialRowKernel::kVector ? "vector"
                                                                                    : "portable");
    std::printf("encoder %s (RAPID_TRIAL_ENCODER=portable for the scalar loops)\n",
                rapid::daq::tokenEncoderKernel() == rapid::daq::TokenEncoderKernel::kVector
                    ? "vector"
                    : "portable");
    std::printf("files %zu, rows %zu, outside the grammar %zu, layout bytes %zu\n", files.size(),
                rows, outside, layout_bytes);
    std::printf("layout hash %016llx, values hash %016llx\n", static_cast<unsigned long long>(hash),
                static_cast<unsigned long long>(values_hash));
    std::printf("blob bytes %zu (%.3f a row)\n", blob_bytes,
                static_cast<double>(blob_bytes) / static_cast<double>(rows));
    std::printf(
        "parse CPU %.3f s (%d round%s), of which read(2) about %.3f s: parser %.3f s, "
        "encode CPU %.3f s, blob (encode + zstd) CPU %.3f s (1 round)\n",
        parse_s, rounds, rounds == 1 ? "" : "s", read_s, parse_s - read_s, encode_s, blob_s);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "trial_tokens_run: %s\n", e.what());
    return 1;
  }
  return 0;
}

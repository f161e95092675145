#include "store/trial_codec.h"

#include <zlib.h>
#define ZSTD_STATIC_LINKING_ONLY  // ZSTD_c_literalCompressionMode
#include <zstd.h>

#include <memory>

#include "daq/trial_tokens.h"
#include "store/store.h"

namespace rapid::store {

namespace {

// zstd level -1 with its literals Huffman-coded, hash table 2^11: on trial CSVs about 35.0 % of
// the bytes where level 1 gave 35.8 %, at about 1.4 times level 1's speed (docs/benchmarks.md,
// "Batch", issue 15). A negative level alone leaves the literals raw (56 % of the bytes), and the
// literals of a CSV of decimals are most of it; the small hash table misses few matches on rows
// that repeat little beyond a few digits, and stays in the L1 cache.
//
// For the tokens' layouts (compressTrialTokens), matches of at least 7 bytes (the level's own
// minimum is 5 at this size): the framed part of a layout is mostly one-byte varints of small
// residuals, whose short matches cost zstd's match finder more than they save. On the 1,000-trial
// lot the blobs grow by 0.78 % (89,023,982 → 89,722,242 B), and ZSTD_compress2 executes 23 %
// fewer instructions (callgrind, the lot's first 30 trials: 59.5 → 45.8 M; docs/benchmarks.md,
// "twelfth session"). Any zstd decoder reads them. The text of a file outside the tokens'
// grammar keeps zstd's minimum (0: the level's default): there 7 would cost 2-3 % of its bytes.
constexpr int kZstdLevel = -1;
constexpr int kZstdHashLog = 11;
constexpr int kZstdTextMinMatch = 0;
constexpr int kZstdLayoutMinMatch = 7;

struct CctxFree {
  void operator()(ZSTD_CCtx* c) const { ZSTD_freeCCtx(c); }
};
struct DctxFree {
  void operator()(ZSTD_DCtx* d) const { ZSTD_freeDCtx(d); }
};

}  // namespace

namespace {

/// This thread's zstd context with the parameters above and matches of at least `MinMatch`
/// bytes; nullptr if zstd refused them. One context per thread, kept with its parameters: the
/// batch workers compress one trial after another, and a fresh context allocates (and
/// page-faults in) its tables each time.
template <int MinMatch>
ZSTD_CCtx* zstdContext() {
  thread_local const std::unique_ptr<ZSTD_CCtx, CctxFree> cctx = [] {
    std::unique_ptr<ZSTD_CCtx, CctxFree> c(ZSTD_createCCtx());
    if (c) {
      const bool ok =
          ZSTD_isError(ZSTD_CCtx_setParameter(c.get(), ZSTD_c_compressionLevel, kZstdLevel)) == 0 &&
          ZSTD_isError(ZSTD_CCtx_setParameter(c.get(), ZSTD_c_hashLog, kZstdHashLog)) == 0 &&
          ZSTD_isError(ZSTD_CCtx_setParameter(c.get(), ZSTD_c_minMatch, MinMatch)) == 0 &&
          // Experimental in zstd 1.5 (ZSTD_c_experimentalParam5), accepted by the shared library
          // of the same version; frames stay plain zstd frames that any decoder reads.
          ZSTD_isError(
              ZSTD_CCtx_setParameter(c.get(), ZSTD_c_literalCompressionMode, ZSTD_ps_enable)) == 0;
      if (!ok) c.reset();
    }
    return c;
  }();
  return cctx.get();
}

/// One zstd frame of `bytes` into `out` (its capacity reused, and at least `then` bytes more
/// for what the caller appends), with `cctx` (zstdContext).
void zstdFrame(std::string_view bytes, std::string& out, ZSTD_CCtx* cctx, std::size_t then = 0) {
  if (cctx == nullptr)
    throw StoreError("cannot compress the trial bytes: zstd context setup failed");
  // Compressed into a per-thread scratch buffer that only ever grows, then copied: resizing
  // `out` to the bound would zero-fill about twice what the blob needs, every trial.
  thread_local std::string scratch;
  const std::size_t bound = ZSTD_compressBound(bytes.size());
  if (scratch.size() < bound) scratch.resize(bound);
  const std::size_t n =
      ZSTD_compress2(cctx, scratch.data(), scratch.size(), bytes.data(), bytes.size());
  if (ZSTD_isError(n) != 0) {
    throw StoreError(std::string("cannot compress the trial bytes (zstd: ") + ZSTD_getErrorName(n) +
                     ")");
  }
  // Reserved before the copy: a blob grown by the append after it is copied again into fresh
  // memory, page-faulted in again (the 1,000-trial batch: 9,680-9,906 faults, 9,181-9,259 with
  // the reserve, ~6.7 us each on this VM; docs/benchmarks.md, "fifteenth session").
  out.reserve(n + then);
  out.assign(scratch.data(), n);
}

std::optional<std::string> zstdContent(const void* data, std::size_t size) {
  const unsigned long long n = ZSTD_getFrameContentSize(data, size);
  if (n == ZSTD_CONTENTSIZE_ERROR || n == ZSTD_CONTENTSIZE_UNKNOWN) return std::nullopt;
  thread_local std::unique_ptr<ZSTD_DCtx, DctxFree> dctx(ZSTD_createDCtx());
  if (!dctx) return std::nullopt;
  std::string out(static_cast<std::size_t>(n), '\0');
  const std::size_t got = ZSTD_decompressDCtx(dctx.get(), out.data(), out.size(), data, size);
  if (ZSTD_isError(got) != 0 || got != n) return std::nullopt;
  return out;
}

}  // namespace

void compressTrialBytes(std::string_view bytes, std::string& out) {
  zstdFrame(bytes, out, zstdContext<kZstdTextMinMatch>());
}

void compressTrialTokens(const daq::TrialTokens& tokens, std::string& out) {
  // The numeric layout is about a third of the text; built in a per-thread buffer that only
  // grows. Its head and high residual bits are framed; its tail of low residual bytes, close to
  // uniform, follows the frame as it is (zstd's Huffman stage would spend time on it for
  // nothing: docs/benchmarks.md, "seventh pass B").
  thread_local std::string layout;
  const std::size_t n = daq::encodeTrialTokens(tokens, layout);
  const std::string_view encoded = std::string_view(layout).substr(0, n);
  const std::size_t tail = daq::trialTokensLowTail(encoded);
  zstdFrame(encoded.substr(0, n - tail), out, zstdContext<kZstdLayoutMinMatch>(), tail);
  out.append(encoded.substr(n - tail));
}

std::string qcompressTrialBytes(std::string_view bytes, int zlib_level) {
  const auto n = static_cast<uLong>(bytes.size());
  std::string out(4, '\0');
  for (int i = 0; i < 4; ++i)
    out[static_cast<std::size_t>(i)] = static_cast<char>((n >> (24 - 8 * i)) & 0xFFU);
  if (bytes.empty()) return out;
  uLongf packed = compressBound(n);
  out.resize(4 + packed);
  const int rc = compress2(reinterpret_cast<Bytef*>(out.data() + 4), &packed,
                           reinterpret_cast<const Bytef*>(bytes.data()), n, zlib_level);
  if (rc != Z_OK)
    throw StoreError("cannot compress the trial bytes (zlib error " + std::to_string(rc) + ")");
  out.resize(4 + packed);
  return out;
}

std::optional<std::string> decompressTrialBytes(std::string_view codec, const void* data,
                                                std::size_t size) {
  if (codec == kTrialColumnsCodec) {
    // One zstd frame, then the layout's tail of low residual bytes as it is.
    const std::size_t frame = ZSTD_findFrameCompressedSize(data, size);
    if (ZSTD_isError(frame) != 0) return std::nullopt;
    auto layout = zstdContent(data, frame);
    if (!layout) return std::nullopt;
    layout->append(static_cast<const char*>(data) + frame, size - frame);
    const auto tokens = daq::decodeTrialTokens(*layout);
    if (!tokens) return std::nullopt;
    return daq::formatTrialTokens(*tokens);
  }
  if (codec == kTrialColumns1Codec) {
    const auto layout = zstdContent(data, size);
    if (!layout) return std::nullopt;
    const auto tokens = daq::decodeTrialTokens(*layout);
    if (!tokens) return std::nullopt;
    return daq::formatTrialTokens(*tokens);
  }
  if (codec == "zstd") return zstdContent(data, size);
  if (codec == "qcompress") {
    const auto* p = static_cast<const unsigned char*>(data);
    if (size < 4) return std::nullopt;
    const uLong n = (uLong{p[0]} << 24U) | (uLong{p[1]} << 16U) | (uLong{p[2]} << 8U) | uLong{p[3]};
    std::string out(n, '\0');
    if (n == 0) return out;
    uLongf got = n;
    const int rc =
        uncompress(reinterpret_cast<Bytef*>(out.data()), &got, p + 4, static_cast<uLong>(size - 4));
    if (rc != Z_OK || got != n) return std::nullopt;
    return out;
  }
  return std::nullopt;
}

}  // namespace rapid::store

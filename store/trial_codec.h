#pragma once
// How the store compresses a trial's exact bytes, one codec recorded per blob (trials.source_codec,
// schema v4), so a database keeps reading whatever an older rapid wrote:
//   "qcompress"  a 4-byte big-endian length, then a zlib stream: Qt's qCompress layout, which
//                every rapid before schema v4 wrote (zlib level 6, later 1)
//   "zstd"       one zstd frame (level -1 with Huffman-coded literals since issue 15, level 1
//                before), its content size in the frame header; written since
//                schema v4: a smaller blob than zlib level 1 at several times its speed
//                (docs/benchmarks.md, "Batch"); since issue 15's third pass only for a file
//                outside the grammar of daq/trial_tokens.h
//   "columns1"   one zstd frame (the same parameters) of daq::encodeTrialTokens' layout: the
//                file's head verbatim, the samples as integer mantissas, delta-coded per
//                column, and how each field was printed; decoded by daq::formatTrialTokens to
//                the exact bytes. Written since schema v6 for every file inside that grammar
//                (every file rapid writes) until issue 15's seventh pass: about half the
//                bytes of "zstd", and no compression of the text (docs/benchmarks.md, "Issue
//                15, third pass"); still read
//   "columns2"   layout 2 of daq::encodeTrialTokens: one zstd frame (the same parameters) of
//                the layout but its tail, then the tail (the residuals' low bytes, close to
//                uniform) as it is. Written since schema v8 for every file inside the grammar:
//                about 5 % smaller than "columns1" and about a third less CPU to encode and
//                compress (docs/benchmarks.md, "seventh pass B")

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>

#include "daq/trial_tokens.h"

namespace rapid::store {

/// The codec new blobs are written with: the tokens' when the file has them, else the bytes'.
inline constexpr std::string_view kTrialColumnsCodec = "columns2";
/// The tokens' codec of schema v6-v7 (decoded only).
inline constexpr std::string_view kTrialColumns1Codec = "columns1";
inline constexpr std::string_view kTrialCodec = "zstd";

/// `bytes` compressed with kTrialCodec into `out` (its capacity reused). @throws StoreError when
/// the codec fails.
void compressTrialBytes(std::string_view bytes, std::string& out);

/// `tokens` (valid) stored with kTrialColumnsCodec into `out`. @throws StoreError when zstd fails.
void compressTrialTokens(const daq::TrialTokens& tokens, std::string& out);

/// The bytes of a blob written with `codec`; nullopt when the blob is damaged or the codec
/// unknown.
std::optional<std::string> decompressTrialBytes(std::string_view codec, const void* data,
                                                std::size_t size);

/// The qcompress layout (tests write old-format blobs with it).
std::string qcompressTrialBytes(std::string_view bytes, int zlib_level);

}  // namespace rapid::store

#pragma once
// The trial file (format "rapid-trial" version 1): the one reader and writer of the CSV that
// acquisition writes and identification, replay and import read.
//
//   # rapid-trial: 1                 <- always the first line; other versions are refused
//   # trial_kind: sweep              <- `# key: value` metadata, in order, unknown keys kept
//   ...
//   time_s,duty,supply_v,current_a,encoder_counts   <- exactly these five columns, this order
//   0,0,9.012,0.0021,0                              <- rows; time strictly increasing,
//   ...                                                |duty| <= 1, integer counts, all finite
//
// Accepted leniencies: a UTF-8 byte-order mark, CRLF line endings, no newline at the end, blank
// lines at the end. A file with a header and no rows is a valid, empty trial (a run aborted
// before its first tick). Columns in messages are 1-based characters in the line (after the
// byte-order mark), as base::textPosition counts them.
//
// While it parses, the reader can also keep the file as tokens (daq/trial_tokens.h: each field's
// digits, decimals and exponent form, the head verbatim), from which the store re-creates the
// exact bytes without compressing the text.
//
// The writer is canonical: metadata as `# key: value`, numbers in the shortest form that reads
// back to the same double (std::to_chars), '\n' line endings. So write→read is bit-exact and
// read→write is a fixed point.

#include <cstddef>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <string_view>

#include "base/error.h"
#include "base/file.h"
#include "daq/sample.h"
#include "daq/trial.h"
#include "daq/trial_tokens.h"

namespace rapid::daq {

inline constexpr std::string_view kTrialHeader = "time_s,duty,supply_v,current_a,encoder_counts";
inline constexpr int kTrialFormatVersion = 1;

/// A malformed (or unreadable, line 0) trial file. what() is "file:line:column: message".
class TrialFormatError : public base::InputError {
 public:
  using base::InputError::InputError;
};

/// Parses a whole trial file held in memory; `source_name` prefixes error messages.
/// Fills Trial::gaps with every time step larger than 1.5 sample periods (never filled in).
/// @throws TrialFormatError for anything malformed (see the file comment).
Trial parseTrial(std::string_view bytes, std::string_view source_name);
/// The same, and the file's tokens into `tokens` (daq/trial_tokens.h; not `valid` for a file
/// outside their grammar, cleared when the file is refused).
Trial parseTrial(std::string_view bytes, std::string_view source_name, TrialTokens& tokens);

/// The code that reads a trial's data rows (issue 15, ninth session). kVector converts the
/// digits of a row's five fields at once in AVX-512 registers (daq/trial_rows_vector.h), on an
/// x86-64 CPU with the AVX-512 extensions it needs (vectorRowsSupported: F, BW, CD, DQ, VL,
/// VBMI, VBMI2), and leaves every row not of the writer's commonest form to
/// kPortable, the scalar scan, which reads every row on any other CPU. Both give the same values,
/// tokens and errors. The default is kVector where the CPU has it, unless the environment
/// variable RAPID_TRIAL_ROWS is "portable" when a trial is first parsed.
enum class TrialRowKernel { kPortable, kVector };
/// The kernel the readers use.
TrialRowKernel trialRowKernel();
/// Selects the kernel for every trial parsed from now on, in any thread (tests, benchmarks);
/// returns false, and changes nothing, for kVector on a CPU without it.
bool setTrialRowKernel(TrialRowKernel kernel);

/// Reads and parses a file. @throws TrialFormatError (also for an unreadable file, line 0).
Trial readTrialFile(const std::filesystem::path& path);

/// Reads trial files one after another into the same buffers (the file's bytes and the columns),
/// so that reading a lot costs no fresh memory per file once the largest has been seen (fresh
/// pages cost more than parsing: docs/benchmarks.md, "Identification"). One per thread.
class TrialFileReader {
 public:
  /// The trial in `path`, valid until the next read(). Same result and errors as
  /// readTrialFile; after an error the reader holds an empty trial.
  const Trial& read(const std::filesystem::path& path);
  /// The bytes read() last read from its file (those it parsed), valid until the next read().
  [[nodiscard]] std::string_view bytes() const { return bytes_.bytes(); }
  /// Those bytes as tokens (daq/trial_tokens.h), valid until the next read().
  [[nodiscard]] const TrialTokens& tokens() const { return tokens_; }

 private:
  base::FileReadBuffer bytes_;
  Trial trial_;
  TrialTokens tokens_;
};

/// Canonical text of a trial. @throws std::invalid_argument if the trial could not be read back
/// (mismatched column sizes, non-finite values, |duty| > 1, time not increasing, a metadata key
/// or value that does not fit on a `# key: value` line, a bad value of a known key). A metadata
/// entry "rapid-trial" is skipped if it says 1 (the writer writes that line), refused otherwise.
std::string formatTrial(const Trial& trial);

/// Atomic: writes `<path>.tmp` beside `path`, syncs it, renames it over `path`.
/// @throws std::invalid_argument as formatTrial, std::runtime_error on I/O failure.
void writeTrialFile(const std::filesystem::path& path, const Trial& trial);

/// Reads what a crashed acquisition left in `<out>.partial` (see TrialStreamWriter): drops a torn
/// last line, marks the trial `aborted: <reason>` unless it already says so.
/// @throws TrialFormatError if what precedes the torn line is malformed.
Trial recoverPartialTrial(const std::filesystem::path& partial_path,
                          std::string_view reason = "recovered after a crash");

/// Incremental writer for acquisition.
///
/// Design (metadata must come first, yet "aborted" is only known at the end): rows stream into
/// `<out>.partial`, which is at every flush a valid trial file (metadata + header + whole rows),
/// so a crash loses only what was appended since the last flush (the session flushes at least
/// once a second) and recoverPartialTrial() can read what remains.
///  - finish(): syncs the .partial and renames it to `<out>`.
///  - finishAborted(reason): writes `<out>` atomically (base::writeFileAtomically) = the
///    metadata with `aborted: reason` appended, then the rows of the .partial; removes the
///    .partial. Either way `<out>` appears complete and valid, or not at all.
/// Destroying an unfinished writer closes the .partial and leaves it, exactly as a crash would.
class TrialStreamWriter {
 public:
  /// Creates `<out>.partial` (replacing a stale one) and writes metadata and header.
  /// @throws std::invalid_argument for unwritable metadata, base::FileError on I/O failure.
  TrialStreamWriter(std::filesystem::path out, TrialMetadata metadata);
  ~TrialStreamWriter();
  TrialStreamWriter(const TrialStreamWriter&) = delete;
  TrialStreamWriter& operator=(const TrialStreamWriter&) = delete;

  /// Buffers one row. @throws std::invalid_argument for a row the reader would refuse
  /// (non-finite, |duty| > 1, time not increasing), std::logic_error after finish.
  void append(const Sample& s);
  /// Hands buffered rows to the OS (survives a process crash, not a power cut).
  /// @throws base::FileError on I/O failure.
  void flush();
  /// @throws base::FileError.
  void finish();
  /// @throws base::FileError.
  void finishAborted(std::string_view reason);

  [[nodiscard]] std::size_t rows() const { return rows_; }
  [[nodiscard]] const std::filesystem::path& outPath() const { return out_; }
  [[nodiscard]] std::filesystem::path partialPath() const;
  [[nodiscard]] bool finished() const { return finished_; }

 private:
  std::filesystem::path out_;
  TrialMetadata metadata_;
  base::OutputFile file_;  // the .partial
  std::string buffer_;
  std::size_t rows_ = 0;
  double last_time_s_ = 0.0;
  bool finished_ = false;
};

}  // namespace rapid::daq

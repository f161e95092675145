// Fuzz target: the trial file reader (daq/trial_file.h) and its tokens (daq/trial_tokens.h).
// Beyond the oracle in fuzz_oracle.h: a trial that parses writes back canonically, and that text
// reads back to the same text (read→write is a fixed point, as the reader's header promises);
// a file whose tokens are valid comes back byte for byte from them and from their encoded
// layout (what the store's "columns2" blobs hold); and the layout decoder (of both layouts), fed
// the input itself as a damaged blob, refuses it or decodes it without reading past it.
// On a CPU with the reader's vector rows (daq/trial_rows_vector.h), the default there, the same
// input is read again with the scalar rows, which must give the same doubles bit for bit, counts,
// gaps and token layout, or the same error message.

#include <bit>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "daq/trial_file.h"
#include "daq/trial_tokens.h"
#include "tests/fuzz/fuzz_oracle.h"

namespace {

bool sameBits(const std::vector<double>& a, const std::vector<double>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (std::bit_cast<std::uint64_t>(a[i]) != std::bit_cast<std::uint64_t>(b[i])) return false;
  }
  return true;
}

/// The input read with `kernel`: the trial and its token layout, or the error message.
struct Reading {
  std::optional<rapid::daq::Trial> trial;
  std::string layout;  // empty: tokens not valid
  std::string error;
};

Reading readWith(rapid::daq::TrialRowKernel kernel, std::string_view text) {
  using namespace rapid;
  daq::setTrialRowKernel(kernel);
  Reading r;
  daq::TrialTokens tokens;
  try {
    r.trial = daq::parseTrial(text, "fuzz", tokens);
    if (tokens.valid) r.layout.resize(daq::encodeTrialTokens(tokens, r.layout));
  } catch (const base::InputError& e) {
    r.error = e.what();
  }
  return r;
}

/// Both row kernels read `text` alike (when the CPU has the vector one).
void checkTheRowKernelsAgree(std::string_view text) {
  using rapid::daq::TrialRowKernel;
  if (!rapid::daq::setTrialRowKernel(TrialRowKernel::kVector)) return;
  const Reading vector = readWith(TrialRowKernel::kVector, text);
  const Reading scalar = readWith(TrialRowKernel::kPortable, text);
  rapid::daq::setTrialRowKernel(TrialRowKernel::kVector);
  rapid::fuzz::check(vector.error == scalar.error, "the row kernels' errors differ");
  rapid::fuzz::check(vector.trial.has_value() == scalar.trial.has_value(),
                     "one row kernel reads the file, the other refuses it");
  if (!vector.trial || !scalar.trial) return;
  const rapid::daq::Trial& v = *vector.trial;
  const rapid::daq::Trial& s = *scalar.trial;
  rapid::fuzz::check(sameBits(v.time_s, s.time_s) && sameBits(v.duty, s.duty) &&
                         sameBits(v.supply_v, s.supply_v) && sameBits(v.current_a, s.current_a) &&
                         v.encoder_counts == s.encoder_counts,
                     "the row kernels' values differ");
  rapid::fuzz::check(v.gaps.size() == s.gaps.size(), "the row kernels' gaps differ");
  rapid::fuzz::check(vector.layout == scalar.layout, "the row kernels' tokens differ");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace rapid;
  const std::string_view text = fuzz::asText(data, size);
  checkTheRowKernelsAgree(text);
  if (const auto decoded = daq::decodeTrialTokens(text)) (void)daq::formatTrialTokens(*decoded);
  daq::Trial trial;
  daq::TrialTokens tokens;
  if (!fuzz::parsesOrRefuses([&] { trial = daq::parseTrial(text, "fuzz", tokens); })) return 0;
  if (tokens.valid) {
    fuzz::check(daq::formatTrialTokens(tokens) == text, "the tokens do not give back the file");
    std::string layout;
    layout.resize(daq::encodeTrialTokens(tokens, layout));
    const auto back = daq::decodeTrialTokens(layout);
    fuzz::check(back.has_value() && daq::formatTrialTokens(*back) == text,
                "the encoded tokens do not give back the file");
  }
  const std::string once = daq::formatTrial(trial);
  daq::Trial again;
  fuzz::check(fuzz::parsesOrRefuses([&] { again = daq::parseTrial(once, "fuzz-rewritten"); }),
              "a parsed trial, written canonically, does not read back");
  fuzz::check(daq::formatTrial(again) == once, "trial read→write is not a fixed point");
  return 0;
}

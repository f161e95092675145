// Fuzz target: the trial file reader (daq/trial_file.h) and its tokens (daq/trial_tokens.h).
// Beyond the oracle in fuzz_oracle.h: a trial that parses writes back canonically, and that text
// reads back to the same text (read→write is a fixed point, as the reader's header promises);
// a file whose tokens are valid comes back byte for byte from them and from their encoded
// layout (what the store's "columns2" blobs hold); and the layout decoder (of both layouts), fed
// the input itself as a damaged blob, refuses it or decodes it without reading past it.

#include "daq/trial_file.h"
#include "daq/trial_tokens.h"
#include "tests/fuzz/fuzz_oracle.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace rapid;
  const std::string_view text = fuzz::asText(data, size);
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

// Fuzz target: the trial file reader (daq/trial_file.h). Beyond the oracle in fuzz_oracle.h:
// a trial that parses writes back canonically, and that text reads back to the same text
// (read→write is a fixed point, as the reader's header promises).

#include "daq/trial_file.h"
#include "tests/fuzz/fuzz_oracle.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace rapid;
  daq::Trial trial;
  if (!fuzz::parsesOrRefuses([&] { trial = daq::parseTrial(fuzz::asText(data, size), "fuzz"); })) {
    return 0;
  }
  const std::string once = daq::formatTrial(trial);
  daq::Trial again;
  fuzz::check(fuzz::parsesOrRefuses([&] { again = daq::parseTrial(once, "fuzz-rewritten"); }),
              "a parsed trial, written canonically, does not read back");
  fuzz::check(daq::formatTrial(again) == once, "trial read→write is not a fixed point");
  return 0;
}

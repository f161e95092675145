// Fuzz target: the DAQ channel map reader (daq/channel_map.h).

#include "daq/channel_map.h"
#include "tests/fuzz/fuzz_oracle.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace rapid;
  fuzz::parsesOrRefuses([&] { (void)daq::parseChannelMap(fuzz::asText(data, size), "fuzz"); });
  return 0;
}

// Fuzz target: the rig calibration file reader (app/rig_file.h). A file that parses writes back
// (with its provenance), and that text reads back to the same text.

#include "app/rig_file.h"
#include "tests/fuzz/fuzz_oracle.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace rapid;
  app::RigFile rig;
  if (!fuzz::parsesOrRefuses([&] { rig = app::parseRigFile(fuzz::asText(data, size), "fuzz"); })) {
    return 0;
  }
  std::string once;
  fuzz::check(fuzz::parsesOrRefuses([&] { once = app::formatRigFile(rig.rig, rig.provenance); }),
              "a parsed rig file cannot be written");
  app::RigFile again;
  fuzz::check(fuzz::parsesOrRefuses([&] { again = app::parseRigFile(once, "fuzz-rewritten"); }),
              "a written rig file does not read back");
  fuzz::check(app::formatRigFile(again.rig, again.provenance) == once,
              "rig file write→read→write differs");
  return 0;
}

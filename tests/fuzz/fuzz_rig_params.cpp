// Fuzz target: the mechanical parameter file reader (app/rig_params.h, the OpenSCAD subset).
// Every parsed parameter is a finite number with its line inside the text.

#include <cmath>

#include "app/rig_params.h"
#include "tests/fuzz/fuzz_oracle.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace rapid;
  app::RigParams params;
  if (!fuzz::parsesOrRefuses(
          [&] { params = app::parseRigParams(fuzz::asText(data, size), "fuzz"); })) {
    return 0;
  }
  for (const auto& p : params.params()) {
    fuzz::check(std::isfinite(p.value), "a parsed rig parameter is not finite");
    fuzz::check(p.line >= 1 && p.line <= size, "a parsed rig parameter's line is outside the text");
    fuzz::check(params.find(p.name) != nullptr, "a parsed rig parameter cannot be found by name");
  }
  return 0;
}

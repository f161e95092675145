// Fuzz target: the motor parameter file reader (robots/motor_file.h). A file that parses writes
// back, and the written file parses to a file that writes back the same text.

#include "robots/motor_file.h"
#include "tests/fuzz/fuzz_oracle.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace rapid;
  robots::MotorParameters motor;
  if (!fuzz::parsesOrRefuses(
          [&] { motor = robots::parseMotorParameters(fuzz::asText(data, size), "fuzz"); })) {
    return 0;
  }
  std::string once;
  fuzz::check(fuzz::parsesOrRefuses([&] { once = robots::formatMotorParameters(motor); }),
              "a parsed motor file cannot be written");
  robots::MotorParameters again;
  fuzz::check(
      fuzz::parsesOrRefuses([&] { again = robots::parseMotorParameters(once, "fuzz-rewritten"); }),
      "a written motor file does not read back");
  fuzz::check(robots::formatMotorParameters(again) == once, "motor file write→read→write differs");
  return 0;
}

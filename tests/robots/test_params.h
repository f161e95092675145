#pragma once
// What several robots test files share (one definition, so the suite also builds as one unity
// translation unit).
#include <string>

namespace rapid::robots::test {

/// The path of a committed robot parameter file, robots/params/<name>.
inline std::string robotParamsPath(const char* name) {
  return std::string(RAPID_SOURCE_DIR) + "/robots/params/" + name;
}

}  // namespace rapid::robots::test

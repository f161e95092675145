#include "app/data_dir.h"

#include <cstdlib>
#include <stdexcept>
#include <system_error>

namespace rapid::app {

std::filesystem::path dataDir() {
  if (const char* env = std::getenv("RAPID_DATA_DIR"); env != nullptr && *env != '\0') {
    return env;
  }
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) {
    throw std::runtime_error("cannot find rapid's data: /proc/self/exe: " + ec.message() +
                             "; set RAPID_DATA_DIR to the share/rapid directory");
  }
  // RAPID_DATA_FROM_BIN: the install's bindir -> datadir/rapid, e.g. "../share/rapid".
  return (exe.parent_path() / RAPID_DATA_FROM_BIN).lexically_normal();
}

}  // namespace rapid::app

#include "app/data_dir.h"

#include <algorithm>
#include <cstdlib>
#include <stdexcept>
#include <system_error>
#include <vector>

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

std::string dataDirHelp() {
  std::string used;
  try {
    used = dataDir().string();
  } catch (const std::runtime_error& e) {
    used = e.what();
  }
  return "Data (motor files, the sim's rig file, channel maps, robot parameter files):\n"
         "  $RAPID_DATA_DIR, else <prefix>/share/rapid beside <prefix>/bin/rapid; here:\n  " +
         used + "\n";
}

std::optional<std::filesystem::path> findDataFile(const std::string& name_or_file,
                                                  const std::string& subdir) {
  if (std::filesystem::exists(name_or_file)) return name_or_file;
  auto candidate = dataDir() / subdir / name_or_file;
  candidate += ".json";
  if (std::filesystem::is_regular_file(candidate)) return candidate;
  return std::nullopt;
}

std::string knownDataNames(const std::string& subdir) {
  std::vector<std::string> names;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(dataDir() / subdir, ec)) {
    if (e.path().extension() == ".json") names.push_back(e.path().stem().string());
  }
  if (names.empty()) return " none";
  std::sort(names.begin(), names.end());
  std::string known;
  for (const auto& n : names) {
    known += ' ';  // appended piecewise: GCC 12 -Wrestrict false positive on " " + string
    known += n;
  }
  return known;
}

}  // namespace rapid::app

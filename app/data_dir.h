#pragma once
// Where rapid finds the data it ships: motor parameter files (motors/), the simulated bench's rig
// file (rig/rapid-rig.json), the mechanical parameter file (rapid_params.scad), the channel maps
// (channel-maps/) and the robot parameter files (robots/).
//
//   1. $RAPID_DATA_DIR, when set and not empty;
//   2. else <directory of the rapid executable>/<bin-to-data>, i.e. <prefix>/share/rapid next to
//      <prefix>/bin/rapid wherever the package was installed or unpacked. A build tree stages
//      the same layout (<build>/share/rapid, links into the sources) for its own rapid.
// Nothing is looked up in the source tree, so an installed rapid runs with the checkout gone.

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

namespace rapid::app {

/// The data directory (not checked to exist: a missing file is reported with its full path).
/// @throws std::runtime_error when neither RAPID_DATA_DIR is set nor /proc/self/exe readable.
std::filesystem::path dataDir();

/// A data file named on the command line (--motor, --channel-map): `name_or_file` itself when
/// that file exists, else <data>/<subdir>/<name_or_file>.json when that exists, else nullopt.
std::optional<std::filesystem::path> findDataFile(const std::string& name_or_file,
                                                  const std::string& subdir);

/// For `rapid --help`: where the data is looked for, and the directory this rapid uses.
std::string dataDirHelp();

/// The names findDataFile knows in <data>/<subdir> (the .json stems, sorted), each preceded by a
/// space, or " none": for "not a name in <dir> (known: ...)" messages.
std::string knownDataNames(const std::string& subdir);

}  // namespace rapid::app

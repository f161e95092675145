#pragma once
// Writing a result file so that a reader never sees half of it: the bytes go to a temporary file
// beside the target, are fsync'ed, then renamed over it. The one implementation for daq and app
// (robots/motor_file.cpp keeps its own: robots links without daq).

#include <filesystem>
#include <string_view>

namespace rapid::daq {

/// @throws std::runtime_error naming the file and the OS error; the temporary file is removed.
void writeFileAtomically(const std::filesystem::path& path, std::string_view bytes);

}  // namespace rapid::daq

#pragma once
// A test's scratch directory: fresh and empty under the system temp dir, removed with everything
// in it when the object goes out of scope, on every exit path of the test (a failed ASSERT
// included). One class for every suite: a helper that only created its directory left one
// behind per test and run (the USB bench tests left 24 a run in /tmp, most with a trial).

#include <unistd.h>

#include <filesystem>
#include <string>
#include <system_error>

namespace rapid::testing {

class TempDir {
 public:
  /// DIR/rapid-TAG-PID-N: the process id and a per-process counter keep parallel test
  /// processes and several directories of one test apart.
  explicit TempDir(const std::string& tag) {
    path_ = std::filesystem::temp_directory_path() /
            ("rapid-" + tag + "-" + std::to_string(::getpid()) + "-" + std::to_string(counter()++));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;  // a destructor must not throw; what cannot be removed stays
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  [[nodiscard]] const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  static int& counter() {
    static int n = 0;
    return n;
  }
  std::filesystem::path path_;
};

}  // namespace rapid::testing

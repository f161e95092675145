#include "store/store.h"

#include <sha2.h>

#include <array>
#include <cstdint>
#include <cstdlib>

#include "store/sqlite_store.h"

namespace rapid::store {

std::filesystem::path defaultDatabasePath() {
  // XDG Base Directory spec: a relative XDG_DATA_HOME is invalid and must be ignored.
  const char* xdg = std::getenv("XDG_DATA_HOME");
  if (xdg != nullptr && *xdg != '\0' && std::filesystem::path(xdg).is_absolute()) {
    return std::filesystem::path(xdg) / "rapid" / "rapid.db";
  }
  const char* home = std::getenv("HOME");
  if (home == nullptr || *home == '\0') {
    throw StoreError("neither XDG_DATA_HOME nor HOME is set; pass --db PATH");
  }
  return std::filesystem::path(home) / ".local" / "share" / "rapid" / "rapid.db";
}

std::string sha256Hex(std::string_view bytes) {
  // libmd (Debian libmd-dev; dpkg itself depends on libmd0): SHA256Data writes lower-case hex.
  std::array<char, SHA256_DIGEST_STRING_LENGTH> hex{};
  SHA256Data(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size(), hex.data());
  return hex.data();
}

std::unique_ptr<Store> openStore(const std::filesystem::path& location) {
  return std::make_unique<SqliteStore>(location);
}

}  // namespace rapid::store

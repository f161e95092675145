#include "app/store_open.h"

#include <cstdio>

namespace rapid::app {

std::unique_ptr<store::Store> openStoreForCommand(const std::filesystem::path& location) {
  return store::openStore(location, [](const store::MigrationNotice& n) {
    // Said before the work, so that a long silence (minutes for a large database) is explained.
    std::fprintf(stderr,
                 "rapid: upgrading the database %s from schema v%d to v%d: each of its %lld "
                 "stored trials is read once (a few seconds per thousand)\n",
                 n.database.string().c_str(), n.from_version, n.to_version,
                 static_cast<long long>(n.trials));
    std::fflush(stderr);
  });
}

}  // namespace rapid::app

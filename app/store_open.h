#pragma once
// How every command opens the store: store::openStore, with the notice of a long migration
// printed on stderr (the store library prints nothing).

#include <filesystem>
#include <memory>

#include "store/store.h"

namespace rapid::app {

/// store::openStore(location), printing before a migration that reads every stored trial
/// which database is being upgraded and why it takes a while.
std::unique_ptr<store::Store> openStoreForCommand(const std::filesystem::path& location);

}  // namespace rapid::app

# rapid_store: the store of trials, identifications and lots behind one interface (store.h),
# with its embedded SQLite backend (sqlite_store.*). No Qt, no CLI code.
find_package(ZLIB REQUIRED)           # reading blobs written before schema v4 (trial_codec.h)
find_package(OpenSSL REQUIRED)        # SHA-256 of rig bytes and of trials stored before schema v9
find_package(PkgConfig REQUIRED)
# XXH3-128, the trials' keys since schema v9 (Debian libxxhash-dev; sqlite_store.cpp says why)
pkg_check_modules(XXHASH REQUIRED IMPORTED_TARGET libxxhash)
# the trial blobs (trial_codec.h); GLOBAL: store_tests compares the blobs with zstd level 1
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET GLOBAL libzstd)

rapid_library(rapid_store
  SOURCES
    sqlite_store.cpp
    store.cpp
    trial_codec.cpp
    wal_append_vfs.cpp
  HEADERS
    sqlite_store.h
    store.h
    trial_codec.h
    wal_append_vfs.h
)
target_link_libraries(rapid_store PUBLIC rapid_daq rapid_ident
                                  PRIVATE SQLiteCpp SQLite::SQLite3 ZLIB::ZLIB OpenSSL::Crypto
                                          PkgConfig::ZSTD PkgConfig::XXHASH)
target_compile_definitions(rapid_store PRIVATE RAPID_VERSION="${PROJECT_VERSION}")

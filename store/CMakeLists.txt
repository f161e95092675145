# rapid_store: the store of trials, identifications and lots behind one interface (store.h),
# with its embedded SQLite backend (sqlite_store.*). No Qt, no CLI code.
find_package(ZLIB REQUIRED)           # the trial blobs (qCompress layout, see sqlite_store.cpp)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBMD REQUIRED IMPORTED_TARGET libmd)  # SHA-256 of trial and rig bytes

rapid_library(rapid_store
  SOURCES
    sqlite_store.cpp
    store.cpp
  HEADERS
    sqlite_store.h
    store.h
)
target_link_libraries(rapid_store PUBLIC rapid_daq rapid_ident
                                  PRIVATE SQLiteCpp SQLite::SQLite3 ZLIB::ZLIB PkgConfig::LIBMD)
target_compile_definitions(rapid_store PRIVATE RAPID_VERSION="${PROJECT_VERSION}")

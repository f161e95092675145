# `cpack -G DEB` (in the build directory): rapid_<version>-1_<arch>.deb (the command line and its
# data) and rapid-dev_<version>-1_<arch>.deb (libraries, headers, find_package(rapid)), for
# /usr. The runtime dependencies are computed by dpkg-shlibdeps from the linked libraries, so
# they are the packages of exactly the libraries rapid loads; scripts/package-test.sh checks
# that and runs the installed files with the source tree out of reach.
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME rapid)
set(CPACK_PACKAGE_VENDOR "rapid")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "${PROJECT_DESCRIPTION}")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEB_COMPONENT_INSTALL ON)
set(CPACK_COMPONENTS_ALL runtime development)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_RELEASE 1)
set(CPACK_DEBIAN_PACKAGE_MAINTAINER "rapid maintainers <rapid@localhost>")
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_HOMEPAGE "https://localhost/rapid")

set(CPACK_DEBIAN_RUNTIME_PACKAGE_NAME rapid)
set(CPACK_DEBIAN_RUNTIME_PACKAGE_SHLIBDEPS ON)
string(CONCAT CPACK_COMPONENT_RUNTIME_DESCRIPTION
       "RAPID brushed-DC-motor dynamometer: acquisition, identification, store, export\n"
       "The rapid command line runs motor tests on comedi hardware or a simulated bench,\n"
       "calibrates the rig by spin-down, identifies r, k, J, b, c, stores trials in SQLite and\n"
       "exports motor parameter files and C headers. Data (motor files, rig files, channel\n"
       "maps) in /usr/share/rapid.")

set(CPACK_DEBIAN_DEVELOPMENT_PACKAGE_NAME rapid-dev)
set(CPACK_DEBIAN_DEVELOPMENT_PACKAGE_SECTION libdevel)
# Static libraries and headers: what a consumer's build needs, plus rapid itself for
# rapid_motor_header().
set(CPACK_DEBIAN_DEVELOPMENT_PACKAGE_DEPENDS
    "rapid (= ${PROJECT_VERSION}-1), libeigen3-dev (>= 3.4), nlohmann-json3-dev (>= 3.10), cmake (>= 3.25)")
string(CONCAT CPACK_COMPONENT_DEVELOPMENT_DESCRIPTION
       "RAPID libraries for controller builds: rapid::base, rapid::ident, rapid::robots\n"
       "Static Qt-free libraries (identification numerics and robot models on Eigen) with\n"
       "their headers, and the CMake package find_package(rapid) with rapid_motor_header().")
include(CPack)

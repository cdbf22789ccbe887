# Every dependency comes from a Debian 12 package; a missing one stops the configure step
# with the name of the package that provides it.
include(FindPackageHandleStandardArgs)
find_package(PkgConfig QUIET)

macro(granula_require found what package)
  if(NOT ${found})
    message(FATAL_ERROR "granula: ${what} not found. Install it with: apt-get install ${package}")
  endif()
endmacro()

find_package(MPI COMPONENTS C CXX QUIET)
granula_require(MPI_FOUND "MPI (Open MPI)" "libopenmpi-dev openmpi-bin")

find_package(Eigen3 3.4 QUIET NO_MODULE)
granula_require(Eigen3_FOUND "Eigen 3.4" "libeigen3-dev")

granula_require(PKG_CONFIG_FOUND "pkg-config" "pkg-config")
pkg_check_modules(GRANULA_HDF5 QUIET IMPORTED_TARGET hdf5-openmpi)
granula_require(GRANULA_HDF5_FOUND "parallel HDF5 (hdf5-openmpi)" "libhdf5-openmpi-dev")

if(GRANULA_RENDER)
  pkg_check_modules(GRANULA_CAIRO QUIET IMPORTED_TARGET cairo)
  granula_require(GRANULA_CAIRO_FOUND "Cairo (for granula render and plot; or -DGRANULA_RENDER=OFF)" "libcairo2-dev")
endif()

find_package(tomlplusplus QUIET)
if(NOT tomlplusplus_FOUND)
  pkg_check_modules(GRANULA_TOML QUIET IMPORTED_TARGET tomlplusplus)
  granula_require(GRANULA_TOML_FOUND "toml++" "libtomlplusplus-dev")
  add_library(tomlplusplus::tomlplusplus ALIAS PkgConfig::GRANULA_TOML)
endif()

find_package(CLI11 QUIET CONFIG)
if(NOT CLI11_FOUND)
  pkg_check_modules(GRANULA_CLI11 QUIET IMPORTED_TARGET CLI11)
  granula_require(GRANULA_CLI11_FOUND "CLI11" "libcli11-dev")
  add_library(CLI11::CLI11 ALIAS PkgConfig::GRANULA_CLI11)
endif()

find_path(METIS_INCLUDE_DIR metis.h)
find_library(METIS_LIBRARY metis)
if(NOT METIS_INCLUDE_DIR OR NOT METIS_LIBRARY)
  message(FATAL_ERROR "granula: METIS not found. Install it with: apt-get install libmetis-dev")
endif()
add_library(granula_metis INTERFACE)
target_include_directories(granula_metis INTERFACE ${METIS_INCLUDE_DIR})
target_link_libraries(granula_metis INTERFACE ${METIS_LIBRARY})

if(GRANULA_BUILD_TESTS)
  find_package(GTest QUIET)
  granula_require(GTest_FOUND "GoogleTest" "libgtest-dev")
endif()

# The built-in default case is cases/seed_tray.toml, compiled in.
set(GRANULA_DEFAULT_CASE_FILE ${PROJECT_SOURCE_DIR}/cases/seed_tray.toml)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${GRANULA_DEFAULT_CASE_FILE})
file(READ ${GRANULA_DEFAULT_CASE_FILE} GRANULA_DEFAULT_CASE)
configure_file(default_case.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/default_case.cpp @ONLY)

# One library for the solver, the command on top. Sources are listed, never globbed.
add_library(granula_lib STATIC
  ${CMAKE_CURRENT_BINARY_DIR}/default_case.cpp
  neighbor_list.cpp
  force_loop.cpp
  integrators.cpp
  stability.cpp
  case_file.cpp
  case_tray.cpp
  h5_writer.cpp
  checkpoint.cpp
  simulation.cpp
  mpi_domain.cpp
  slab_domain.cpp
  clumps.cpp
  case_clumps.cpp
  builder_clumps.cpp
  metis_domain.cpp
  generators.cpp
  feeder.cpp
  builder.cpp
  builder_tray.cpp
  runner.cpp
  run_control.cpp
  render.cpp
  grain_file.cpp
)
add_library(granula::lib ALIAS granula_lib)
# The contact block (include/granula/contact/pair_block.hpp) computes both sides of each
# condition and selects; without -fno-trapping-math GCC moves a division or product back under
# its condition and then cannot vectorise the loop. The flag changes no value (IEEE results
# are the same; only the floating-point exception flags are no longer kept), and
# tests/test_force_loop.cpp checks the block bit for bit against the scalar contact law.
set_source_files_properties(force_loop.cpp PROPERTIES COMPILE_OPTIONS -fno-trapping-math)
target_include_directories(granula_lib PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_compile_features(granula_lib PUBLIC cxx_std_20)
target_compile_definitions(granula_lib PUBLIC GRANULA_VERSION="${PROJECT_VERSION}")
target_link_libraries(granula_lib PUBLIC
  Eigen3::Eigen MPI::MPI_CXX PkgConfig::GRANULA_HDF5 tomlplusplus::tomlplusplus granula_metis PkgConfig::GRANULA_CAIRO)

add_executable(granula app/main.cpp)
target_link_libraries(granula PRIVATE granula_lib CLI11::CLI11)
set_target_properties(granula PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})

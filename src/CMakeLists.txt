# One library for the solver, the command on top. Sources are listed, never globbed.
add_library(granula_lib STATIC
  neighbor_list.cpp
  force_loop.cpp
  integrators.cpp
  stability.cpp
  case_file.cpp
  case_tray.cpp
  h5_writer.cpp
  simulation.cpp
  slab_domain.cpp
  generators.cpp
  feeder.cpp
  builder.cpp
  builder_tray.cpp
  runner.cpp
)
add_library(granula::lib ALIAS granula_lib)
target_include_directories(granula_lib PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_compile_features(granula_lib PUBLIC cxx_std_20)
target_compile_definitions(granula_lib PUBLIC GRANULA_VERSION="${PROJECT_VERSION}")
target_link_libraries(granula_lib PUBLIC
  Eigen3::Eigen MPI::MPI_CXX PkgConfig::GRANULA_HDF5 tomlplusplus::tomlplusplus granula_metis)

add_executable(granula app/main.cpp)
target_link_libraries(granula PRIVATE granula_lib CLI11::CLI11)
set_target_properties(granula PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})

# The solver's modules, in their one-way order: each links only modules defined above it
# (cmake/GranulaModules.cmake enforces it; docs/architecture.md draws the graph). Sources are
# listed, never globbed.

granula_module(core
  SOURCES core/simd.cpp
  EXTERNAL Eigen3::Eigen)
target_compile_definitions(granula_core PUBLIC GRANULA_VERSION="${PROJECT_VERSION}")

granula_module(geometry
  SOURCES geometry/mesh.cpp
  DEPS core)

granula_module(particles DEPS core)

granula_module(neighbor
  SOURCES neighbor/neighbor_list.cpp
  DEPS geometry particles)

granula_module(contact
  SOURCES contact/force_loop.cpp contact/history.cpp contact/restitution.cpp contact/rolling_cohesion.cpp contact/surface_laws.cpp
          contact/force_loop_2d_nodashpot.cpp contact/force_loop_2d_dashpot.cpp
          contact/force_loop_3d_nodashpot.cpp contact/force_loop_3d_dashpot.cpp
  DEPS neighbor)
# The contact block (include/granula/contact/pair_block.hpp) computes both sides of each
# condition and selects; without -fno-trapping-math GCC moves a division or product back under
# its condition and then cannot vectorise the loop. The flag changes no value (IEEE results
# are the same; only the floating-point exception flags are no longer kept), and
# tests/test_force_loop.cpp checks the block bit for bit against the scalar contact law.
set_source_files_properties(contact/force_loop_2d_nodashpot.cpp contact/force_loop_2d_dashpot.cpp
                            contact/force_loop_3d_nodashpot.cpp contact/force_loop_3d_dashpot.cpp
                            contact/rolling_cohesion.cpp
                            PROPERTIES COMPILE_OPTIONS -fno-trapping-math)

granula_module(integrate
  SOURCES integrate/integrators.cpp integrate/schemes.cpp integrate/stability.cpp
  DEPS particles)

granula_module(parallel
  SOURCES parallel/mpi_domain.cpp parallel/slab_domain.cpp parallel/metis_domain.cpp
  DEPS particles
  EXTERNAL MPI::MPI_CXX granula_metis)

granula_module(clumps
  SOURCES clumps/clumps.cpp clumps/templates.cpp
  DEPS integrate parallel)

granula_module(diagnostics
  SOURCES diagnostics/stiffest_mode.cpp diagnostics/energy.cpp diagnostics/state_scan.cpp diagnostics/measure.cpp
  DEPS contact clumps)

# The built-in default case is cases/seed_tray.toml, compiled in.
set(GRANULA_DEFAULT_CASE_FILE ${PROJECT_SOURCE_DIR}/cases/seed_tray.toml)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${GRANULA_DEFAULT_CASE_FILE})
file(READ ${GRANULA_DEFAULT_CASE_FILE} GRANULA_DEFAULT_CASE)
configure_file(io/default_case.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/default_case.cpp @ONLY)

granula_module(io
  SOURCES ${CMAKE_CURRENT_BINARY_DIR}/default_case.cpp
          io/case_file.cpp io/case_output.cpp io/case_tray.cpp io/case_clumps.cpp io/case_walls.cpp io/grain_file.cpp
          io/h5_writer.cpp io/h5_util.cpp io/undo_journal.cpp io/xdmf.cpp io/checkpoint.cpp io/checkpoint_read.cpp
  DEPS contact clumps
  EXTERNAL PkgConfig::GRANULA_HDF5 MPI::MPI_CXX)
target_link_libraries(granula_io PRIVATE tomlplusplus::tomlplusplus)

granula_module(sim
  SOURCES sim/out_dir.cpp sim/fixed.cpp sim/measure_run.cpp sim/measure_state.cpp sim/simulation.cpp sim/simulation_setup.cpp sim/simulation_measure.cpp sim/simulation_state.cpp sim/simulation_fixed.cpp sim/simulation_periodic.cpp sim/simulation_exits.cpp sim/exits.cpp sim/builder.cpp sim/builder_checks.cpp sim/builder_inside.cpp sim/builder_tray.cpp sim/builder_clumps.cpp
          sim/generators.cpp sim/feeder.cpp sim/run_control.cpp sim/runner.cpp sim/check.cpp
  DEPS io diagnostics)

set(GRANULA_APP_DEPS sim)
if(GRANULA_RENDER)
  # Optional: the solver modules do not depend on Cairo.
  granula_module(render
    SOURCES render/render.cpp render/draw.cpp render/plot.cpp
    DEPS sim
    EXTERNAL PkgConfig::GRANULA_CAIRO)
  list(APPEND GRANULA_APP_DEPS render)
endif()

granula_module(app DEPS ${GRANULA_APP_DEPS} OPTIONAL render EXTERNAL CLI11::CLI11)
granula_modules_done()

add_executable(granula app/main.cpp)
target_link_libraries(granula PRIVATE granula::app)
granula_warnings(granula)
if(GRANULA_RENDER)
  target_compile_definitions(granula PRIVATE GRANULA_HAVE_RENDER=1)
endif()
set_target_properties(granula PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})

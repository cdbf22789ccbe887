# Unit and analytic tests run without MPI ranks beyond one; MPI tests declare their rank count.
include(GoogleTest)

# granula_test(name module): a test links the highest module it uses (granula::<module>, which
# brings the modules below it), never more.
function(granula_test name module)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE granula::${module} GTest::gtest GTest::gtest_main)
  granula_warnings(${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)
endfunction()

# An MPI test has its own main (tests/mpi_main.cpp) and runs under mpiexec once per rank
# count given: granula_mpi_test(name module 1 2 3).
function(granula_mpi_test name module)
  add_executable(${name} ${name}.cpp mpi_main.cpp)
  target_link_libraries(${name} PRIVATE granula::${module} GTest::gtest)
  granula_warnings(${name})
  foreach(nranks IN LISTS ARGN)
    add_test(NAME ${name}_np${nranks}
             COMMAND ${MPIEXEC_EXECUTABLE} ${MPIEXEC_NUMPROC_FLAG} ${nranks} --oversubscribe
                     --allow-run-as-root ${MPIEXEC_PREFLAGS} $<TARGET_FILE:${name}> ${MPIEXEC_POSTFLAGS})
    set_tests_properties(${name}_np${nranks} PROPERTIES LABELS mpi PROCESSORS ${nranks} TIMEOUT 600
                         ENVIRONMENT "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1;OMPI_MCA_btl=self,vader;OMPI_MCA_rmaps_base_oversubscribe=1")
  endforeach()
endfunction()

granula_test(test_exact_sum core)
granula_test(test_contact_law contact)
granula_test(test_mesh sim)
granula_test(test_neighbor neighbor)
granula_test(test_force_loop contact)
granula_test(test_impact sim)
granula_test(test_friction sim)
granula_test(test_hertz_material sim)
granula_test(test_chung_ooi sim)
granula_test(test_history sim)
granula_test(test_rolling sim)
granula_test(test_rolling_cohesion sim)
granula_test(test_integrators sim)
granula_test(test_schemes integrate)
granula_test(test_case_file sim)
granula_test(test_cli io)
granula_test(test_tray sim)
# The command-line tests run the real executable and read the cases in the source tree.
add_dependencies(test_cli granula)
target_compile_definitions(test_cli PRIVATE GRANULA_EXE="$<TARGET_FILE:granula>" GRANULA_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_compile_definitions(test_case_file PRIVATE GRANULA_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_compile_definitions(test_tray PRIVATE GRANULA_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_compile_definitions(test_chung_ooi PRIVATE GRANULA_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# A short deterministic run of the parser fuzz target (seed corpus + fixed-seed mutations).
granula_test(test_fuzz_replay io)
target_compile_definitions(test_fuzz_replay PRIVATE GRANULA_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
granula_mpi_test(test_h5_writer io 1 2)
granula_mpi_test(test_mpi_identity sim 2 3 4)
granula_mpi_test(test_exchange_mpi parallel 2 3 4)
granula_mpi_test(test_fixed_mpi sim 2 3)
granula_mpi_test(test_periodic_mpi sim 2 3 4)
if(GRANULA_RENDER)
  granula_test(test_render render)
  add_dependencies(test_render granula)
  target_compile_definitions(test_render PRIVATE GRANULA_EXE="$<TARGET_FILE:granula>")
endif()
# ParaView reads a real run (scripts/paraview_view.py --count); skipped without pvpython.
add_test(NAME paraview_view COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/paraview_view_test.sh $<TARGET_FILE:granula> ${PROJECT_SOURCE_DIR})
set_tests_properties(paraview_view PROPERTIES SKIP_RETURN_CODE 77 LABELS paraview TIMEOUT 300
                     ENVIRONMENT "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1")
# The Python module (python/granula): pytest (Debian's python3-pytest) on real runs of the
# executable (1 and 2 ranks) and on small files the tests write in the output's layouts, each
# part in a directory of its own under build/tests/ (pytest clears it at the start).
# Debian's /usr/bin/python3 first: it has numpy, h5py, pytest and tomli_w from apt.
find_program(GRANULA_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT GRANULA_PYTHON)
  find_program(GRANULA_PYTHON NAMES python3)
endif()
set(python_env GRANULA_EXE=$<TARGET_FILE:granula> PYTHONPATH=${PROJECT_SOURCE_DIR}/python
    PYTHONDONTWRITEBYTECODE=1 OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
    OMPI_MCA_btl=self,vader)
foreach(part read layouts analysis run measures)
  add_test(NAME python_module_${part}
           COMMAND ${GRANULA_PYTHON} -m pytest -q ${PROJECT_SOURCE_DIR}/python/tests/test_${part}.py
                   --basetemp=${CMAKE_CURRENT_BINARY_DIR}/pytest-${part}
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}/python)
  set_tests_properties(python_module_${part} PROPERTIES LABELS python TIMEOUT 300
                       ENVIRONMENT "${python_env}")
endforeach()
set_tests_properties(python_module_run PROPERTIES PROCESSORS 2)
# The run loop's MPI reductions a step at 2 ranks (the summary's comm line): 1 on a bed, 2 on the tray.
add_test(NAME comm_counts COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/comm_counts_test.sh $<TARGET_FILE:granula>
                                  ${PROJECT_SOURCE_DIR} ${MPIEXEC_EXECUTABLE})
set_tests_properties(comm_counts PROPERTIES LABELS mpi PROCESSORS 2 TIMEOUT 300
                     ENVIRONMENT "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1;OMPI_MCA_btl=self,vader")
# Every AVX2 / AVX-512 build of the pair block is vectorised (a packed square root in its code):
# the compiler's if-conversion decides it, and one law once ran scalar unnoticed.
add_test(NAME block_vectorised COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/block_vectorised_test.sh $<TARGET_FILE:granula>
                                       "${CMAKE_BUILD_TYPE}" "${GRANULA_SANITIZE}")
set_tests_properties(block_vectorised PROPERTIES SKIP_RETURN_CODE 77 LABELS unit TIMEOUT 120)
granula_test(test_stability sim)
granula_test(test_adaptive sim)
granula_test(test_clumps sim)
granula_test(test_fixed sim)
granula_test(test_periodic sim)
# Checkpoint / restart: bit identity across rank counts (sub-communicators of 2 and 3 ranks),
# and end to end (signals, kills, cut-short files, the blow-up guard, output safety).
granula_mpi_test(test_checkpoint sim 2 3)
granula_test(test_restart_cli io)
add_dependencies(test_restart_cli granula)
target_compile_definitions(test_restart_cli PRIVATE GRANULA_EXE="$<TARGET_FILE:granula>" GRANULA_MPIEXEC="${MPIEXEC_EXECUTABLE}"
                                                 GRANULA_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
set_tests_properties(test_checkpoint_np2 test_checkpoint_np3 PROPERTIES TIMEOUT 900)
granula_mpi_test(test_clumps_mpi sim 2 3 4)
granula_mpi_test(test_measure sim 2 3 4)

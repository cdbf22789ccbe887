# The module graph: one CMake target per module, granula::<module>, whose PUBLIC links are its
# edges. A module may link only modules defined before it (granula_module checks this at
# configure time), so the graph is one-way by construction: a link to a later module, which
# would close a cycle, fails to configure. Every header and source of a module may include
# only the headers of the modules it reaches through its links (granula_layering checks this
# at build time, before any module compiles: a deliberate include from a lower module into a
# higher one fails the build, naming the file and the line). docs/architecture.md draws it.

# Options every translation unit of the project takes, tests and benchmarks included (they
# link a module, so they inherit it): results must not depend on contraction choices or on
# fast-math, since bit-identity across rank counts relies on every rank evaluating the same
# expression the same way. -fno-math-errno only stops sqrt from setting errno (its results
# are the same), which lets the compiler vectorise the contact block (pair_block.hpp).
add_library(granula_fp INTERFACE)
target_compile_options(granula_fp INTERFACE -ffp-contract=off -fno-fast-math -fno-math-errno)
target_compile_features(granula_fp INTERFACE cxx_std_20)

# The warnings of the project's own code (PRIVATE to each target: a consumer's flags are its
# own). GRANULA_WERROR turns them into errors (CI does).
set(GRANULA_WARNINGS -Wall -Wextra -Wno-unused-parameter -Wshadow -Wnon-virtual-dtor -Woverloaded-virtual
    -Wcast-qual -Wformat=2 -Wimplicit-fallthrough -Wmissing-declarations)
# GCC 12 reports false -Wrestrict positives inside std::string concatenation.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  list(APPEND GRANULA_WARNINGS -Wno-restrict)
endif()
if(GRANULA_WERROR)
  list(APPEND GRANULA_WARNINGS -Werror)
endif()

# granula_warnings(target): the project's warnings on a target of its own.
function(granula_warnings target)
  target_compile_options(${target} PRIVATE ${GRANULA_WARNINGS})
endfunction()

set_property(GLOBAL PROPERTY GRANULA_MODULES "")

# granula_module(name [SOURCES file...] [DEPS module...] [OPTIONAL module...] [EXTERNAL target...])
#   A module of include/granula/<name>/ and src/<name>/: a static library of its sources (an
#   interface library when it has none), linking its DEPS (modules already defined) and its
#   EXTERNAL libraries PUBLIC. OPTIONAL: modules it may include behind their feature macro
#   (GRANULA_HAVE_<MODULE>) whether or not this build has them (the caller links them when it
#   does), such as app's render.
function(granula_module name)
  cmake_parse_arguments(M "" "" "SOURCES;DEPS;OPTIONAL;EXTERNAL" ${ARGN})
  get_property(known GLOBAL PROPERTY GRANULA_MODULES)
  if(name IN_LIST known)
    message(FATAL_ERROR "granula: module '${name}' is defined twice")
  endif()
  set(reach ${name})
  foreach(d IN LISTS M_DEPS)
    if(NOT d IN_LIST known)
      message(FATAL_ERROR "granula: module '${name}' links '${d}', which is not defined before it. "
                          "The module graph is one-way (${known} come first, in that order): a link "
                          "to a later module would close a cycle. See docs/architecture.md.")
    endif()
    get_property(dr GLOBAL PROPERTY GRANULA_REACH_${d})
    list(APPEND reach ${dr})
  endforeach()
  list(APPEND reach ${M_OPTIONAL})
  list(REMOVE_DUPLICATES reach)
  set_property(GLOBAL PROPERTY GRANULA_REACH_${name} ${reach})
  set_property(GLOBAL APPEND PROPERTY GRANULA_MODULES ${name})

  set(deps)
  foreach(d IN LISTS M_DEPS)
    list(APPEND deps granula::${d})
  endforeach()
  if(M_SOURCES)
    add_library(granula_${name} STATIC ${M_SOURCES})
    set(scope PUBLIC)
    granula_warnings(granula_${name})
  else()
    add_library(granula_${name} INTERFACE)
    set(scope INTERFACE)
  endif()
  add_library(granula::${name} ALIAS granula_${name})
  target_include_directories(granula_${name} ${scope} ${PROJECT_SOURCE_DIR}/include)
  target_link_libraries(granula_${name} ${scope} granula_fp ${deps} ${M_EXTERNAL})
  add_dependencies(granula_${name} granula_layering)
endfunction()

# After the last module: the build-time include check over every module's files.
function(granula_modules_done)
  get_property(modules GLOBAL PROPERTY GRANULA_MODULES)
  set(spec "")
  set(files)
  foreach(m IN LISTS modules)
    get_property(reach GLOBAL PROPERTY GRANULA_REACH_${m})
    string(REPLACE ";" "," reach "${reach}")
    string(APPEND spec "${m}=${reach}\n")
    file(GLOB_RECURSE mf CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/include/granula/${m}/*
                                           ${PROJECT_SOURCE_DIR}/src/${m}/*)
    list(APPEND files ${mf})
  endforeach()
  set(spec_file ${PROJECT_BINARY_DIR}/granula_modules.txt)
  file(WRITE ${spec_file} "${spec}")
  set(stamp ${PROJECT_BINARY_DIR}/granula_layering.stamp)
  add_custom_command(
    OUTPUT ${stamp}
    COMMAND ${CMAKE_COMMAND} -DSPEC=${spec_file} -DROOT=${PROJECT_SOURCE_DIR} -DSTAMP=${stamp}
            -P ${PROJECT_SOURCE_DIR}/cmake/CheckLayering.cmake
    DEPENDS ${files} ${spec_file} ${PROJECT_SOURCE_DIR}/cmake/CheckLayering.cmake
    COMMENT "Checking the module graph (includes against cmake/GranulaModules.cmake)"
    VERBATIM)
  add_custom_target(granula_layering DEPENDS ${stamp})
endfunction()

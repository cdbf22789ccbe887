# libFuzzer target for the case parser (GRANULA_FUZZ=ON, clang only). bench/fuzz.sh builds it
# into build-fuzz/ and runs it; here a 20 s smoke run is a ctest test (label fuzz).
# The parser's sources (the case-file sections live in case_*.cpp next to case_file.cpp).
set(GRANULA_PARSER_SOURCES ${PROJECT_SOURCE_DIR}/src/io/case_file.cpp ${PROJECT_SOURCE_DIR}/src/io/case_tray.cpp)
if(EXISTS ${PROJECT_SOURCE_DIR}/src/io/case_clumps.cpp)
  list(APPEND GRANULA_PARSER_SOURCES ${PROJECT_SOURCE_DIR}/src/io/case_clumps.cpp)
endif()
add_executable(fuzz_case fuzz_case.cpp ${GRANULA_PARSER_SOURCES})
target_include_directories(fuzz_case PRIVATE ${PROJECT_SOURCE_DIR}/include ${PROJECT_SOURCE_DIR}/src/io)
target_compile_features(fuzz_case PRIVATE cxx_std_20)
target_compile_options(fuzz_case PRIVATE -g -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined
                                         -fno-omit-frame-pointer)
target_link_options(fuzz_case PRIVATE -fsanitize=fuzzer,address,undefined)
target_link_libraries(fuzz_case PRIVATE Eigen3::Eigen tomlplusplus::tomlplusplus)

set(GRANULA_FUZZ_CORPUS ${CMAKE_CURRENT_BINARY_DIR}/corpus)
file(MAKE_DIRECTORY ${GRANULA_FUZZ_CORPUS})
add_test(NAME fuzz_case_smoke
         COMMAND $<TARGET_FILE:fuzz_case> -max_total_time=20 -timeout=10 -rss_limit_mb=2048
                 -artifact_prefix=${CMAKE_CURRENT_BINARY_DIR}/ ${GRANULA_FUZZ_CORPUS}
                 ${PROJECT_SOURCE_DIR}/cases ${PROJECT_SOURCE_DIR}/tests/bad_cases)
set_tests_properties(fuzz_case_smoke PROPERTIES LABELS fuzz TIMEOUT 120)

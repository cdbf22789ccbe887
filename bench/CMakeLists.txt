# Benchmarks print their figures (CSV + a table); they are not tests.
add_executable(work_precision work_precision.cpp)
target_link_libraries(work_precision PRIVATE granula_lib)
add_executable(stability stability.cpp)
target_link_libraries(stability PRIVATE granula_lib)

# Benchmarks print their figures (CSV + a table); they are not tests.
add_executable(work_precision work_precision.cpp)
target_link_libraries(work_precision PRIVATE granula::sim CLI11::CLI11)
granula_warnings(work_precision)
add_executable(stability stability.cpp)
target_link_libraries(stability PRIVATE granula::sim CLI11::CLI11)
granula_warnings(stability)
# Output throughput through io::H5Writer (bench/output_bench.py runs it next to dd).
add_executable(output_bench output_bench.cpp)
target_link_libraries(output_bench PRIVATE granula::io)
granula_warnings(output_bench)
# Checkpoint write and read time through io::write_checkpoint (bench/notes/checksums.md).
add_executable(checkpoint_bench checkpoint_bench.cpp)
target_link_libraries(checkpoint_bench PRIVATE granula::io)
granula_warnings(checkpoint_bench)
# Roofline of the contact loop: stream / flop probes and the loop's counts (issue 8).
add_executable(roofline roofline.cpp)
target_link_libraries(roofline PRIVATE granula::sim CLI11::CLI11)
granula_warnings(roofline)
# The network's latency, bandwidth and allreduce time (bench/scaling_model.py).
add_executable(net_probe net_probe.cpp)
target_link_libraries(net_probe PRIVATE MPI::MPI_CXX CLI11::CLI11)
granula_warnings(net_probe)

find_package(benchmark REQUIRED)

# One program per component: benchmarks/<component>_bench.cpp -> bench_<component>.
add_executable(bench_env env_bench.cpp)
target_link_libraries(bench_env PRIVATE elemental::physics benchmark::benchmark)
elemental_own_target(bench_env)

add_executable(hbake_bench bench_engine.cpp)
target_link_libraries(hbake_bench PRIVATE hbake_bake CLI11::CLI11 hbake_warnings)

add_executable(hbake_accuracy accuracy.cpp)
target_link_libraries(hbake_accuracy PRIVATE hbake_bake CLI11::CLI11 hbake_warnings)

pkg_check_modules(HTTPLIB_BENCH REQUIRED IMPORTED_TARGET cpp-httplib)
add_executable(hbake_service_bench service_bench.cpp)
target_link_libraries(hbake_service_bench PRIVATE hbake_io PkgConfig::HTTPLIB_BENCH CLI11::CLI11
                      nlohmann_json::nlohmann_json hbake_warnings)

# Claim latency of the PostgreSQL store with a deep queue (bench/cluster.sh).
pkg_check_modules(LIBPQ_BENCH REQUIRED IMPORTED_TARGET libpq)
add_executable(hbake_claim_bench claim_bench.cpp)
target_link_libraries(hbake_claim_bench PRIVATE hbake_service PkgConfig::LIBPQ_BENCH CLI11::CLI11
                      hbake_warnings)

add_executable(hbake_comparison comparison.cpp)
target_link_libraries(hbake_comparison PRIVATE hbake_bake CLI11::CLI11 hbake_warnings)

add_executable(hbake_bench_encode bench_encode.cpp)
target_link_libraries(hbake_bench_encode PRIVATE hbake_bake CLI11::CLI11 hbake_warnings)

# The cost model's time and memory per map size (bench/sizing.sh, docs/sizing.md).
add_executable(hbake_sizing sizing.cpp)
target_link_libraries(hbake_sizing PRIVATE hbake_bake CLI11::CLI11 hbake_warnings)

add_executable(hbake_scenes scenes.cpp)
target_link_libraries(hbake_scenes PRIVATE hbake_bake CLI11::CLI11 hbake_warnings)

# The native scalar baseline (issue 12): plain C++ with OpenMP, the yardstick for the sweep.
find_package(OpenMP REQUIRED)
add_library(hbake_native STATIC native_sweep.cpp)
target_include_directories(hbake_native PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(hbake_native PUBLIC hbake_bake OpenMP::OpenMP_CXX PRIVATE hbake_warnings)
target_link_libraries(hbake_bench PRIVATE hbake_native)
if(HBAKE_BUILD_TESTS)
  find_package(GTest REQUIRED)
  include(GoogleTest)
  # Its maps against the engine's (label device: it bakes on the OpenCL device too).
  hbake_test(native_sweep_tests device ${CMAKE_SOURCE_DIR}/tests/native_sweep_test.cpp)
  target_link_libraries(native_sweep_tests PRIVATE hbake_native)
endif()

# The per-record cost of the typed job record on a status read (bench/record.sh).
add_executable(hbake_record_bench record_bench.cpp)
target_link_libraries(hbake_record_bench PRIVATE hbake_service CLI11::CLI11 hbake_warnings)

add_executable(hbake_bench bench_engine.cpp)
target_link_libraries(hbake_bench PRIVATE hbake_bake CLI11::CLI11 hbake_warnings)

add_executable(hbake_accuracy accuracy.cpp)
target_link_libraries(hbake_accuracy PRIVATE hbake_bake CLI11::CLI11 hbake_warnings)

pkg_check_modules(HTTPLIB_BENCH REQUIRED IMPORTED_TARGET cpp-httplib)
add_executable(hbake_service_bench service_bench.cpp)
target_link_libraries(hbake_service_bench PRIVATE hbake_io PkgConfig::HTTPLIB_BENCH CLI11::CLI11
                      nlohmann_json::nlohmann_json hbake_warnings)

add_executable(hbake_comparison comparison.cpp)
target_link_libraries(hbake_comparison PRIVATE hbake_bake CLI11::CLI11 hbake_warnings)

add_executable(hbake_bench_encode bench_encode.cpp)
target_link_libraries(hbake_bench_encode PRIVATE hbake_bake CLI11::CLI11 hbake_warnings)

add_executable(hbake_scenes scenes.cpp)
target_link_libraries(hbake_scenes PRIVATE hbake_bake CLI11::CLI11 hbake_warnings)

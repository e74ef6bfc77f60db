add_executable(hbake_bench bench_engine.cpp)
target_link_libraries(hbake_bench PRIVATE hbake_bake CLI11::CLI11 hbake_warnings)

add_executable(hbake_accuracy accuracy.cpp)
target_link_libraries(hbake_accuracy PRIVATE hbake_bake CLI11::CLI11 hbake_warnings)

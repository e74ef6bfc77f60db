# libFuzzer targets (clang only; HBAKE_FUZZ=ON: presets "fuzz" and "asan"). Each links the
# engine with -fsanitize=fuzzer,address,undefined; scripts/fuzz.sh runs them for a bounded time.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "HBAKE_FUZZ needs clang (cmake --preset fuzz)")
endif()
find_package(GTest REQUIRED)
foreach(target fuzz_spec fuzz_engine)
  add_executable(${target} ${target}.cpp)
  target_link_libraries(${target} PRIVATE hbake_bake GTest::gtest hbake_warnings)
  target_include_directories(${target} PRIVATE ${CMAKE_SOURCE_DIR}/tests)
  target_compile_options(${target} PRIVATE -fsanitize=fuzzer)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
endforeach()

# Raw request bytes through the daemon's parser and routes, in process.
add_executable(fuzz_http fuzz_http.cpp)
target_link_libraries(fuzz_http PRIVATE hbake_service hbake_warnings)
target_compile_options(fuzz_http PRIVATE -fsanitize=fuzzer)
target_link_options(fuzz_http PRIVATE -fsanitize=fuzzer)

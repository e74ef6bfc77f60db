cmake_minimum_required(VERSION 3.25)
project(hbake VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "" FORCE)
endif()

option(HBAKE_WERROR "Treat warnings as errors on hbake's own targets" OFF)
option(HBAKE_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(HBAKE_BUILD_TESTS "Build the test suite" ON)
option(HBAKE_BUILD_BENCH "Build the benchmarks" ON)
option(HBAKE_FUZZ "Build the libFuzzer targets (clang; tests/fuzz)" OFF)

find_package(PkgConfig REQUIRED)
find_package(OpenCL REQUIRED)
# Debian's OpenImageIO CMake config references missing paths (opencv4, Imath): use pkg-config.
pkg_check_modules(OIIO REQUIRED IMPORTED_TARGET OpenImageIO)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(OpenSSL REQUIRED)
find_package(Threads REQUIRED)

# Warnings for our own targets only (system headers stay quiet).
add_library(hbake_warnings INTERFACE)
# -Wno-restrict: GCC 12 reports false overlaps inside std::string concatenation (GCC bug 105329).
target_compile_options(hbake_warnings INTERFACE -Wall -Wextra -Wpedantic
                       $<$<CXX_COMPILER_ID:GNU>:-Wno-restrict>
                       $<$<BOOL:${HBAKE_WERROR}>:-Werror>)
if(HBAKE_SANITIZE)
  target_compile_options(hbake_warnings INTERFACE -fsanitize=address,undefined
                         -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  target_link_options(hbake_warnings INTERFACE -fsanitize=address,undefined)
endif()
if(HBAKE_FUZZ)
  # Everything the fuzz targets link is instrumented for coverage and checked by ASan + UBSan.
  target_compile_options(hbake_warnings INTERFACE -fsanitize=fuzzer-no-link,address,undefined
                         -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  target_link_options(hbake_warnings INTERFACE -fsanitize=address,undefined)
endif()

add_subdirectory(kernels)
add_subdirectory(server)
add_subdirectory(client)
if(HBAKE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(HBAKE_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(HBAKE_FUZZ)
  add_subdirectory(tests/fuzz)
endif()

# Portability (issue 27; label portability): what other OpenCL implementations and a GPU
# driver's compiler would see, checked on this machine.

# Strict compiles: every program the engine can build with every -D set it can pass
# (bake/program_variants.hpp, written out by kernel_variants), by clang as OpenCL C 1.2 and 3.0,
# no extensions or optional features, -Werror -Wall -Wextra (scripts/strict-kernels.sh).
add_executable(kernel_variants kernel_variants.cpp)
target_link_libraries(kernel_variants PRIVATE hbake_bake hbake_warnings)
add_test(NAME Portability.StrictKernelCompiles
         COMMAND bash ${CMAKE_SOURCE_DIR}/scripts/strict-kernels.sh $<TARGET_FILE:kernel_variants>)
set_tests_properties(Portability.StrictKernelCompiles PROPERTIES
  LABELS portability TIMEOUT 300 SKIP_RETURN_CODE 77)

# Every kernel under Oclgrind (scripts/oclgrind-kernels.sh): tiny bakes of every map, march and
# sweep, wrap and clamp, and a scene with a fixed light and one bounce, with --data-races
# --check-api --uninitialized; fails on any report, on a kernel of the engine that no run
# executed, and on any map that differs from PoCL's by a bit. Skipped (77) without oclgrind.
add_library(oclgrind_keep_buffers MODULE keep_buffers.c)
target_link_libraries(oclgrind_keep_buffers PRIVATE OpenCL::OpenCL)
add_test(NAME Portability.EveryKernelUnderOclgrind
         COMMAND bash ${CMAKE_SOURCE_DIR}/scripts/oclgrind-kernels.sh $<TARGET_FILE:hbaked>
                 $<TARGET_FILE:kernel_variants> $<TARGET_FILE:oclgrind_keep_buffers>
                 ${CMAKE_SOURCE_DIR}/examples/rocks.png)
set_tests_properties(Portability.EveryKernelUnderOclgrind PROPERTIES
  LABELS portability TIMEOUT 600 SKIP_RETURN_CODE 77
  ENVIRONMENT "POCL_CACHE_DIR=${CMAKE_BINARY_DIR}/pocl-cache")

# Mesa's rusticl as a second implementation (scripts/rusticl-suite.sh): a stated subset of the
# device and golden tests (every kernel, both horizon passes, every map, wrap and clamp, lanes 1,
# the GPU launch branch) on rusticl:0 alone, against the same references and tolerances as on
# PoCL. Rusticl's backend compiles go through Mesa's shader cache (kept in the build tree); its
# program binaries still compile on load, so hbake's binary cache does not spare them. Skipped
# (77) without mesa-opencl-icd.
add_test(NAME Portability.DeviceAndGoldenSubsetOnRusticl
         COMMAND bash ${CMAKE_SOURCE_DIR}/scripts/rusticl-suite.sh $<TARGET_FILE:hbaked>
                 $<TARGET_FILE:device_tests> $<TARGET_FILE:device_sweep_tests>
                 $<TARGET_FILE:golden_tests>)
set_tests_properties(Portability.DeviceAndGoldenSubsetOnRusticl PROPERTIES
  LABELS portability TIMEOUT 600 SKIP_RETURN_CODE 77
  ENVIRONMENT "HBAKE_CACHE_DIR=${CMAKE_BINARY_DIR}/kernel-cache;MESA_SHADER_CACHE_DIR=${CMAKE_BINARY_DIR}/mesa-cache;HBAKE_TEST_DATA=${CMAKE_SOURCE_DIR}/tests/data")

# Every map baked on PoCL and on rusticl in one process, compared (max difference per map printed,
# the stated tolerance of docs/numerics.md). Skipped when either is absent.
add_executable(implementations_tests implementations_test.cpp)
target_link_libraries(implementations_tests PRIVATE hbake_bake GTest::gtest GTest::gtest_main
                      hbake_warnings)
target_include_directories(implementations_tests PRIVATE ${CMAKE_SOURCE_DIR}/tests)
add_test(NAME Portability.RusticlBakesEveryMapAsPocl COMMAND implementations_tests)
set_tests_properties(Portability.RusticlBakesEveryMapAsPocl PROPERTIES
  LABELS portability TIMEOUT 300 SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]"
  ENVIRONMENT "RUSTICL_ENABLE=llvmpipe;HBAKE_CACHE_DIR=${CMAKE_BINARY_DIR}/kernel-cache;POCL_CACHE_DIR=${CMAKE_BINARY_DIR}/pocl-cache;MESA_SHADER_CACHE_DIR=${CMAKE_BINARY_DIR}/mesa-cache")

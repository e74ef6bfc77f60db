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

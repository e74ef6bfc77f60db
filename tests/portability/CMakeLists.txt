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

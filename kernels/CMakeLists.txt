# Device code is embedded into the binary at build time: each file becomes one named string
# (kernels/embed.cmake). Host code composes programs from these names.
# Every .cl file here and the shared parameter header, by name (a new kernel needs no line here).
file(GLOB HBAKE_KERNEL_FILES RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} CONFIGURE_DEPENDS
     ${CMAKE_CURRENT_SOURCE_DIR}/*.cl ${CMAKE_CURRENT_SOURCE_DIR}/shared/*.h)
list(SORT HBAKE_KERNEL_FILES)
set(_inputs "")
foreach(f IN LISTS HBAKE_KERNEL_FILES)
  list(APPEND _inputs ${CMAKE_CURRENT_SOURCE_DIR}/${f})
endforeach()
set(_out ${CMAKE_CURRENT_BINARY_DIR}/embedded_kernels.cpp)
string(REPLACE ";" "," _files "${HBAKE_KERNEL_FILES}")
add_custom_command(
  OUTPUT ${_out}
  COMMAND ${CMAKE_COMMAND} -DOUT=${_out} -DROOT=${CMAKE_CURRENT_SOURCE_DIR}
          -DFILES=${_files} -P ${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake
  DEPENDS ${_inputs} ${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake
  COMMENT "Embedding OpenCL kernels"
  VERBATIM)
add_library(hbake_kernels STATIC ${_out})
target_include_directories(hbake_kernels PUBLIC ${CMAKE_SOURCE_DIR}/server)
# The shared parameter header is also used by host code.
target_include_directories(hbake_kernels PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

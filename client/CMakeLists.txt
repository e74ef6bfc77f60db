# hbake, the HTTP client: talks HTTP and JSON only; nothing from server/ is linked or included.

# Debian ships cpp-httplib as a compiled library with a pkg-config file and no CMake config.
if(NOT TARGET PkgConfig::HTTPLIB)
  pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
endif()

# The flags that build a bake spec, shared with `hbaked bake`: nlohmann_json and CLI11 only, so
# hbaked links it without the HTTP client and the client without anything of the server.
add_library(hbake_spec_flags STATIC spec_flags.cpp)
target_include_directories(hbake_spec_flags PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(hbake_spec_flags PUBLIC nlohmann_json::nlohmann_json CLI11::CLI11
                      PRIVATE hbake_warnings)

add_library(hbake_client STATIC
  api_client.cpp
  sse_parser.cpp
  job_watch.cpp
  fetch.cpp
  commands.cpp
  batch.cpp
)
target_include_directories(hbake_client PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(hbake_client PUBLIC nlohmann_json::nlohmann_json hbake_spec_flags
                      PRIVATE PkgConfig::HTTPLIB OpenSSL::Crypto hbake_warnings)

add_executable(hbake main.cpp)
target_link_libraries(hbake PRIVATE hbake_client CLI11::CLI11 hbake_warnings)

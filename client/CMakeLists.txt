# hbake, the HTTP client: talks HTTP and JSON only; of server/ it links only the spec field table
# (server/spec, library hbake_spec), which knows nothing of the rest of the server.

# Debian ships cpp-httplib as a compiled library with a pkg-config file and no CMake config.
if(NOT TARGET PkgConfig::HTTPLIB)
  pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
endif()

add_library(hbake_client STATIC
  api_client.cpp
  sse_parser.cpp
  job_watch.cpp
  fetch.cpp
  commands.cpp
  command.cpp
  submit_command.cpp
  status_command.cpp
  watch_command.cpp
  fetch_command.cpp
  cancel_command.cpp
  list_command.cpp
  devices_command.cpp
  batch.cpp
  batch_command.cpp
)
target_include_directories(hbake_client PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(hbake_client PUBLIC nlohmann_json::nlohmann_json hbake_spec
                      PRIVATE PkgConfig::HTTPLIB OpenSSL::Crypto hbake_warnings)

add_executable(hbake main.cpp)
target_link_libraries(hbake PRIVATE hbake_client CLI11::CLI11 hbake_warnings)

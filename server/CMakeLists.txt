# Layers, bottom up: common -> io (OpenImageIO) and cl (OpenCL) -> bake (engine) -> store (jobs,
# leases, tokens) -> service (HTTP) -> hbaked (main). scripts/check_layers.py holds them to it.

# The bake spec's field table and the flags built from it (spec/): nlohmann-json and CLI11 only,
# so the C++ client links it without anything else of the server.
add_library(hbake_spec STATIC spec/spec_fields.cpp spec/spec_flags.cpp spec/spec_params.cpp)
target_include_directories(hbake_spec PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(hbake_spec PUBLIC nlohmann_json::nlohmann_json CLI11::CLI11
                      PRIVATE hbake_warnings)

add_library(hbake_common STATIC common/error.cpp common/sha256.cpp common/durable_file.cpp)
target_include_directories(hbake_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(hbake_common PUBLIC OpenSSL::Crypto PRIVATE hbake_warnings)

add_library(hbake_io STATIC io/height_reader.cpp io/height_channels.cpp io/map_writer.cpp)
target_link_libraries(hbake_io PUBLIC hbake_common PRIVATE PkgConfig::OIIO hbake_warnings)

add_library(hbake_cl STATIC cl/cl_error.cpp cl/devices.cpp cl/fault_injection.cpp cl/program_cache.cpp
                            cl/kernel_source.cpp)
target_compile_definitions(hbake_cl PUBLIC CL_HPP_TARGET_OPENCL_VERSION=120
                           CL_HPP_MINIMUM_OPENCL_VERSION=120 CL_HPP_ENABLE_EXCEPTIONS)
target_link_libraries(hbake_cl PUBLIC hbake_common hbake_kernels OpenCL::OpenCL
                      PRIVATE hbake_warnings)

add_library(hbake_bake STATIC
  bake/spec.cpp
  bake/spec_data.cpp
  bake/scene.cpp
  bake/maps.cpp
  bake/map_file.cpp
  bake/planner.cpp
  bake/plan_json.cpp
  bake/engine.cpp
  bake/engine_testing.cpp
  bake/horizon_algorithm.cpp
  bake/device_bake.cpp
  bake/program_variants.cpp
  bake/device_layout.cpp
  bake/march_pass.cpp
  bake/sweep_pass.cpp
  bake/exact_bake.cpp
  bake/height_check.cpp
  bake/march_schedule.cpp
  bake/search_bound.cpp
  bake/reference.cpp
  bake/reference_slices.cpp
  bake/monte_carlo.cpp
  bake/pipeline.cpp
  bake/cost_model.cpp
  bake/device_fit.cpp
  bake/work_groups.cpp
  bake/render.cpp
  bake/preview.cpp
)
target_link_libraries(hbake_bake PUBLIC hbake_common hbake_spec hbake_cl hbake_io nlohmann_json::nlohmann_json
                      Threads::Threads PRIVATE hbake_warnings)
target_compile_definitions(hbake_bake PUBLIC HBAKE_VERSION="${PROJECT_VERSION}")

add_executable(hbaked main/hbaked.cpp main/bake_command.cpp main/serve_command.cpp
                      main/token_command.cpp main/store_command.cpp main/render_command.cpp
                      main/devices_command.cpp)
target_link_libraries(hbaked PRIVATE hbake_bake CLI11::CLI11 hbake_warnings)

# The store: job records, leases and tokens in SQLite (one daemon) or PostgreSQL (a farm); the
# only SQLite and libpq user.
find_package(SQLite3 REQUIRED)
pkg_check_modules(LIBPQ REQUIRED IMPORTED_TARGET libpq)
add_library(hbake_store STATIC
  store/job.cpp
  store/job_store.cpp
  store/open_store.cpp
  store/lease_keeper.cpp
  store/sqlite_db.cpp
  store/sqlite_job_store.cpp
  store/pg_conn.cpp
  store/pg_schema.cpp
  store/pg_job_store.cpp
  store/token_table.cpp
)
target_link_libraries(hbake_store PUBLIC hbake_bake hbake_common nlohmann_json::nlohmann_json Threads::Threads
                      PRIVATE SQLite::SQLite3 PkgConfig::LIBPQ hbake_warnings)

# The service: the only HTTP code on the server side.
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
set(_openapi_cpp ${CMAKE_CURRENT_BINARY_DIR}/openapi_document.cpp)
add_custom_command(
  OUTPUT ${_openapi_cpp}
  COMMAND ${CMAKE_COMMAND} -DIN=${CMAKE_SOURCE_DIR}/docs/openapi.json -DOUT=${_openapi_cpp}
          -DNAME=openapi_document -DNAMESPACE=hbake::service
          -P ${CMAKE_SOURCE_DIR}/cmake/embed_text.cmake
  DEPENDS ${CMAKE_SOURCE_DIR}/docs/openapi.json ${CMAKE_SOURCE_DIR}/cmake/embed_text.cmake
  COMMENT "Embedding docs/openapi.json"
  VERBATIM)
# The web page (web/): plain HTML, CSS and ES modules, embedded like the kernels.
file(GLOB _web_files CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/web/*.html ${CMAKE_SOURCE_DIR}/web/*.js
     ${CMAKE_SOURCE_DIR}/web/*.css)
list(SORT _web_files)
set(_web_cpp ${CMAKE_CURRENT_BINARY_DIR}/web_files.cpp)
add_custom_command(
  OUTPUT ${_web_cpp}
  COMMAND ${CMAKE_COMMAND} "-DFILES=${_web_files}" -DOUT=${_web_cpp} -DNAME=web_files
          -DNAMESPACE=hbake::service -P ${CMAKE_SOURCE_DIR}/cmake/embed_files.cmake
  DEPENDS ${_web_files} ${CMAKE_SOURCE_DIR}/cmake/embed_files.cmake
  COMMENT "Embedding web/"
  VERBATIM)
add_library(hbake_service STATIC
  service/job_view.cpp
  service/data_dir.cpp
  service/event_hub.cpp
  service/event_log.cpp
  service/metrics.cpp
  service/scheduler.cpp
  service/notifier.cpp
  service/job_body_cache.cpp
  service/api_errors.cpp
  service/disk_reserve.cpp
  service/api_query.cpp
  service/api_identity.cpp
  service/api_admission.cpp
  service/api_submissions.cpp
  service/api_jobs.cpp
  service/api_files.cpp
  service/byte_ranges.cpp
  service/api_renders.cpp
  service/api_events.cpp
  service/api_devices.cpp
  service/http_api.cpp
  service/front_connection.cpp
  service/front_head.cpp
  service/front_stream.cpp
  service/front_request.cpp
  service/front_handlers.cpp
  service/front_gate.cpp
  service/front_body.cpp
  service/front_outbox.cpp
  service/front_tls.cpp
  service/http_front.cpp
  service/auth.cpp
  service/serve_config.cpp
  service/service.cpp
  service/web_ui.cpp
  ${_openapi_cpp}
  ${_web_cpp}
)
target_link_libraries(hbake_service PUBLIC hbake_bake hbake_store PkgConfig::HTTPLIB
                      PRIVATE OpenSSL::SSL hbake_warnings)
target_link_libraries(hbaked PRIVATE hbake_service)

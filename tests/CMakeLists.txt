find_package(GTest REQUIRED)
include(GoogleTest)

# hbake_test(NAME LABEL SOURCES...): one GoogleTest binary, every test labelled for ctest.
# Value-parametrised tests name their instances (Algorithms/HardCases.Test/sweep): NO_PRETTY_VALUES
# keeps ctest's name to that, without a "# GetParam() = ..." tail.
function(hbake_test name label)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE hbake_bake GTest::gtest GTest::gtest_main hbake_warnings)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  gtest_discover_tests(${name}
    NO_PRETTY_VALUES
    PROPERTIES LABELS ${label}
    ENVIRONMENT "HBAKE_CACHE_DIR=${CMAKE_BINARY_DIR}/kernel-cache;POCL_CACHE_DIR=${CMAKE_BINARY_DIR}/pocl-cache;HBAKE_TEST_DATA=${CMAKE_CURRENT_SOURCE_DIR}/data"
    DISCOVERY_TIMEOUT 60)
endfunction()

hbake_test(unit_tests unit
  spec_test.cpp
  spec_schema_test.cpp
  planner_test.cpp
  plan_json_test.cpp
  march_schedule_test.cpp
  reference_test.cpp
  monte_carlo_test.cpp
  io_test.cpp
  cost_model_test.cpp
  render_test.cpp
  maps_test.cpp
  device_layout_test.cpp
  scene_spec_test.cpp
  search_bound_test.cpp
  work_groups_test.cpp
)
hbake_test(device_tests device
  device_exact_test.cpp
  device_reference_test.cpp
  device_engine_test.cpp
  curvature_test.cpp
  cavity_test.cpp
  scene_bake_test.cpp
  bounce_test.cpp
  launch_policy_test.cpp
)
hbake_test(device_sweep_tests device device_sweep_test.cpp)
hbake_test(cli_tests device cli_test.cpp)
target_compile_definitions(cli_tests PRIVATE HBAKE_HBAKED="$<TARGET_FILE:hbaked>"
                           HBAKE_EXAMPLES="${CMAKE_SOURCE_DIR}/examples")
add_dependencies(cli_tests hbaked)
# The hard-case catalog and the invariants (docs/numerics.md): maps vs the CPU reference and
# vs themselves under symmetries, with stated tolerances.
hbake_test(golden_tests golden hard_cases_test.cpp invariants_test.cpp)

# Other OpenCL implementations, a simulator and strict compiles (label portability).
add_subdirectory(portability)

# The job store on temporary SQLite files, the data-dir guards, the event hub and the checks on
# the daemon's options (serve_config_test.cpp): no device, no daemon.
find_package(SQLite3 REQUIRED)
hbake_test(job_store_tests unit job_store_test.cpp job_store_contract_test.cpp event_hub_test.cpp
           serve_config_test.cpp)
target_link_libraries(job_store_tests PRIVATE hbake_service SQLite::SQLite3)

# The same store contract on a real PostgreSQL server the binary starts on loopback (initdb in a
# temporary directory, pg_ctl on a free port; pg_server.hpp): one ctest entry, so one server
# serves every test of the binary.
pkg_check_modules(LIBPQ REQUIRED IMPORTED_TARGET libpq)
add_executable(pg_store_tests pg_store_test.cpp job_store_contract_test.cpp)
target_link_libraries(pg_store_tests PRIVATE hbake_service PkgConfig::LIBPQ GTest::gtest
                      GTest::gtest_main hbake_warnings)
target_include_directories(pg_store_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
add_test(NAME pg_store COMMAND pg_store_tests)
set_tests_properties(pg_store PROPERTIES LABELS cluster TIMEOUT 300)

# The deploy kit's offline checks (deploy/validate.sh: systemd-analyze verify and security,
# docker-compose config, YAML and the kit's cross-file checks, and the smoke test running the
# Compose farm's command lines on loopback); a check whose tool is absent is skipped, not passed.
add_test(NAME deploy_kit COMMAND bash ${CMAKE_SOURCE_DIR}/deploy/validate.sh)
set_tests_properties(deploy_kit PROPERTIES LABELS cluster TIMEOUT 300 RUN_SERIAL TRUE
  ENVIRONMENT "HBAKED=$<TARGET_FILE:hbaked>")

# Backup and restore of a data dir with the commands docs/deploy.md gives (a daemon, two jobs,
# a token; backed up running, destroyed, restored, served the same).
add_test(NAME backup_restore COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/deploy/backup_restore.sh
  $<TARGET_FILE:hbaked> $<TARGET_FILE:hbake> ${CMAKE_SOURCE_DIR}/examples/rocks.png)
set_tests_properties(backup_restore PROPERTIES LABELS service TIMEOUT 300
  ENVIRONMENT "HBAKE_CACHE_DIR=${CMAKE_BINARY_DIR}/kernel-cache;POCL_CACHE_DIR=${CMAKE_BINARY_DIR}/pocl-cache")

# Daemons on a PostgreSQL store (pg_server.hpp): one ctest entry, one server for the binary.
add_executable(cluster_tests cluster_test.cpp cluster_faults_test.cpp)
target_link_libraries(cluster_tests PRIVATE hbake_service PkgConfig::LIBPQ PkgConfig::HTTPLIB
                      GTest::gtest GTest::gtest_main hbake_warnings)
target_include_directories(cluster_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(cluster_tests PRIVATE HBAKE_HBAKED="$<TARGET_FILE:hbaked>"
                           HBAKE_EXAMPLES="${CMAKE_SOURCE_DIR}/examples")
add_dependencies(cluster_tests hbaked)
add_test(NAME cluster COMMAND cluster_tests)
# RUN_SERIAL: its farms of three daemons fill both cores; the timing-bound service tests (slow
# bodies, deadlines) must not share the machine with them.
set_tests_properties(cluster PROPERTIES LABELS cluster TIMEOUT 900 RUN_SERIAL TRUE ENVIRONMENT
  "HBAKE_CACHE_DIR=${CMAKE_BINARY_DIR}/kernel-cache;POCL_CACHE_DIR=${CMAKE_BINARY_DIR}/pocl-cache")

# The spec flags `hbake submit` and `hbaked bake` share: the library, and both binaries' --help.
add_executable(spec_flags_tests spec_flags_test.cpp)
target_link_libraries(spec_flags_tests PRIVATE hbake_spec GTest::gtest GTest::gtest_main
                      hbake_warnings)
target_compile_definitions(spec_flags_tests PRIVATE HBAKE_HBAKED="$<TARGET_FILE:hbaked>"
                           HBAKE_CLIENT_BIN="$<TARGET_FILE:hbake>"
                           HBAKE_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
add_dependencies(spec_flags_tests hbaked hbake)
gtest_discover_tests(spec_flags_tests PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)

# The HTTP client against an in-process fake server: no engine, no device.
if(NOT TARGET PkgConfig::HTTPLIB)
  pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
endif()
add_executable(client_tests client_test.cpp)
target_link_libraries(client_tests PRIVATE hbake_client PkgConfig::HTTPLIB GTest::gtest
                      GTest::gtest_main hbake_warnings)
target_compile_definitions(client_tests PRIVATE HBAKE_CLIENT_BIN="$<TARGET_FILE:hbake>")
add_dependencies(client_tests hbake)
gtest_discover_tests(client_tests PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)

# The daemon end to end on loopback (it starts hbaked serve itself).
hbake_test(service_tests service service_test.cpp)
target_link_libraries(service_tests PRIVATE hbake_service PkgConfig::HTTPLIB SQLite::SQLite3)
target_compile_definitions(service_tests PRIVATE HBAKE_HBAKED="$<TARGET_FILE:hbaked>"
                           HBAKE_CLIENT="$<TARGET_FILE:hbake>"
                           HBAKE_EXAMPLES="${CMAKE_SOURCE_DIR}/examples")
add_dependencies(service_tests hbaked hbake)

# Webhooks: the URL rules and the signature, and the daemon calling receivers on loopback.
hbake_test(notify_tests service notify_test.cpp)
target_link_libraries(notify_tests PRIVATE hbake_service PkgConfig::HTTPLIB)
target_compile_definitions(notify_tests PRIVATE HBAKE_HBAKED="$<TARGET_FILE:hbaked>"
                           HBAKE_EXAMPLES="${CMAKE_SOURCE_DIR}/examples")
add_dependencies(notify_tests hbaked)

# The HTTP front in process on loopback: deadlines, keep-alive, pipelining, TLS.
hbake_test(http_front_tests service http_front_test.cpp)
target_link_libraries(http_front_tests PRIVATE hbake_service OpenSSL::SSL)

# The HTTP rules with no socket: byte ranges, and the front's check of a request head.
hbake_test(http_rules_tests unit byte_ranges_test.cpp front_head_test.cpp)
target_link_libraries(http_rules_tests PRIVATE hbake_service)

# The front's and the API's strictness against the real daemon (issue 29).
hbake_test(http_strictness_tests service http_strictness_test.cpp)
target_link_libraries(http_strictness_tests PRIVATE PkgConfig::HTTPLIB)
target_compile_definitions(http_strictness_tests PRIVATE HBAKE_HBAKED="$<TARGET_FILE:hbaked>"
                           HBAKE_EXAMPLES="${CMAKE_SOURCE_DIR}/examples")
add_dependencies(http_strictness_tests hbaked)

# Tokens, scopes and tenants: the store directly, then the real daemon with --auth token.
hbake_test(auth_tests service auth_test.cpp)
target_link_libraries(auth_tests PRIVATE hbake_service PkgConfig::HTTPLIB)
target_compile_definitions(auth_tests PRIVATE HBAKE_HBAKED="$<TARGET_FILE:hbaked>"
                           HBAKE_CLIENT="$<TARGET_FILE:hbake>"
                           HBAKE_EXAMPLES="${CMAKE_SOURCE_DIR}/examples")
add_dependencies(auth_tests hbaked hbake)

# Hostile bytes in every request field against the real daemon.
hbake_test(hostile_input_tests service hostile_input_test.cpp)
target_link_libraries(hostile_input_tests PRIVATE PkgConfig::HTTPLIB)
target_compile_definitions(hostile_input_tests PRIVATE HBAKE_HBAKED="$<TARGET_FILE:hbaked>"
                           HBAKE_EXAMPLES="${CMAKE_SOURCE_DIR}/examples")
add_dependencies(hostile_input_tests hbaked)

# Schemathesis against a live daemon (--auth token), cases from the OpenAPI document: no 5xx, and
# every status, content type, header and body as documented. Bounded: 20 examples per operation.
add_test(NAME Schemathesis.LiveDaemonConformsToItsOpenApi
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/schemathesis.sh $<TARGET_FILE:hbaked> 20)
set_tests_properties(Schemathesis.LiveDaemonConformsToItsOpenApi PROPERTIES
  LABELS service TIMEOUT 600
  ENVIRONMENT "HBAKE_CACHE_DIR=${CMAKE_BINARY_DIR}/kernel-cache;POCL_CACHE_DIR=${CMAKE_BINARY_DIR}/pocl-cache")

# The Python client (client/python, standard library only) with pytest against a live daemon it
# starts on loopback: routes and fields vs /v1/openapi.json, submit/wait/download, errors, tokens,
# stream refusal -> polling, and batch resume after the client is killed.
add_test(NAME PythonClient.PytestAgainstALiveDaemon
         COMMAND /usr/bin/python3 -m pytest -q -p no:cacheprovider
                 ${CMAKE_SOURCE_DIR}/client/python/tests
         WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}/client/python)
set_tests_properties(PythonClient.PytestAgainstALiveDaemon PROPERTIES
  LABELS studio TIMEOUT 900
  ENVIRONMENT "HBAKED=$<TARGET_FILE:hbaked>;HBAKE_CLIENT=$<TARGET_FILE:hbake>;HBAKE_EXAMPLES=${CMAKE_SOURCE_DIR}/examples;HBAKE_CACHE_DIR=${CMAKE_BINARY_DIR}/kernel-cache;POCL_CACHE_DIR=${CMAKE_BINARY_DIR}/pocl-cache;PYTHONDONTWRITEBYTECODE=1")

# The Blender add-on inside Blender (3.4, Debian): installed from its zip, a bake through its
# Submit operator against a live daemon, the loaded images vs the fetched EXRs, Cancel, and a
# Cycles render of its node group vs `hbaked render` of the same light. Blender's user folders go
# to the build tree, never the user's home.
find_program(BLENDER_EXECUTABLE blender)
if(BLENDER_EXECUTABLE)
  add_test(NAME BlenderAddon.BakesThroughTheDaemonAndItsNodeGroupMatchesHbakesRender
           COMMAND ${BLENDER_EXECUTABLE} -b --factory-startup --python-exit-code 1
                   --python ${CMAKE_CURRENT_SOURCE_DIR}/blender/test_addon.py
                   -- ${CMAKE_BINARY_DIR}/blender-test)
  set_tests_properties(BlenderAddon.BakesThroughTheDaemonAndItsNodeGroupMatchesHbakesRender
    PROPERTIES LABELS studio TIMEOUT 600
    ENVIRONMENT "HBAKED=$<TARGET_FILE:hbaked>;HBAKE_EXAMPLES=${CMAKE_SOURCE_DIR}/examples;HBAKE_CACHE_DIR=${CMAKE_BINARY_DIR}/kernel-cache;POCL_CACHE_DIR=${CMAKE_BINARY_DIR}/pocl-cache;BLENDER_USER_SCRIPTS=${CMAKE_BINARY_DIR}/blender-user/scripts;BLENDER_USER_CONFIG=${CMAKE_BINARY_DIR}/blender-user/config;PYTHONDONTWRITEBYTECODE=1")
else()
  message(WARNING "blender not found: the Blender add-on test is not registered "
                  "(deploy/install-deps.sh installs it)")
endif()

# The web page in headless Chromium (Debian's chromium + chromium-driver, WebGL2 through
# SwiftShader) driven by python3-selenium against daemons it starts on loopback: no console
# errors, a submission through the page reaching 100 %, the viewer's panes vs render.png within
# 2/255 RMS per method, token sign-in, 1,000 queued jobs paged, no-WebGL2 message. Screenshots go
# to the build tree (bench/web.sh copies them to docs/).
add_test(NAME Web.DashboardAndViewerInHeadlessChromium
         COMMAND /usr/bin/python3 -m pytest -q -p no:cacheprovider -rA
                 ${CMAKE_CURRENT_SOURCE_DIR}/web)
set_tests_properties(Web.DashboardAndViewerInHeadlessChromium PROPERTIES
  LABELS web TIMEOUT 900
  ENVIRONMENT "HBAKED=$<TARGET_FILE:hbaked>;HBAKE_EXAMPLES=${CMAKE_SOURCE_DIR}/examples;HBAKE_SCREENSHOTS=${CMAKE_BINARY_DIR}/screenshots;HBAKE_CACHE_DIR=${CMAKE_BINARY_DIR}/kernel-cache;POCL_CACHE_DIR=${CMAKE_BINARY_DIR}/pocl-cache;PYTHONDONTWRITEBYTECODE=1")

# The source tree's structure (scripts/check_layers.py): no include cycle, every layer's
# includes pointing down, each third-party library in its one home, no file over 600 lines,
# except the debts listed in scripts/layer_debts.txt (a list that may only shrink).
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_test(NAME Structure.LayersPointDownAndNothingCycles
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_SOURCE_DIR}/scripts/check_layers.py ${CMAKE_SOURCE_DIR}
          --debts ${CMAKE_SOURCE_DIR}/scripts/layer_debts.txt)
add_test(NAME Structure.CheckerCatchesEachRuleBroken
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_SOURCE_DIR}/scripts/check_layers.py --self-test)
set_tests_properties(Structure.LayersPointDownAndNothingCycles Structure.CheckerCatchesEachRuleBroken
  PROPERTIES LABELS unit TIMEOUT 60)

include(GoogleTest)

# Shared test helpers (surface sampling, Hausdorff, brute-force checks).
file(GLOB TEST_SUPPORT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/support/*.cc)
if(TEST_SUPPORT_SOURCES)
  add_library(shapeprobe_test_support STATIC ${TEST_SUPPORT_SOURCES})
  target_link_libraries(shapeprobe_test_support PUBLIC shapeprobe_sim GTest::gtest)
  target_include_directories(shapeprobe_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
else()
  add_library(shapeprobe_test_support INTERFACE)
  target_link_libraries(shapeprobe_test_support INTERFACE shapeprobe_sim GTest::gtest)
  target_include_directories(shapeprobe_test_support INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
endif()

# One test executable per area: tests/<area>/*_test.cc -> test_<area>.
function(shapeprobe_test_area area)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/*_test.cc)
  if(NOT sources)
    return()
  endif()
  add_executable(test_${area} ${sources})
  target_link_libraries(test_${area} PRIVATE shapeprobe_test_support GTest::gtest_main ${ARGN})
  target_compile_definitions(test_${area} PRIVATE SHAPEPROBE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             SHAPEPROBE_BINARY_DIR="${PROJECT_BINARY_DIR}")
  gtest_discover_tests(test_${area} WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR} DISCOVERY_TIMEOUT 60)
endfunction()

shapeprobe_test_area(core CGAL::CGAL)
shapeprobe_test_area(sim yaml-cpp PkgConfig::MUPARSER)
shapeprobe_test_area(apps nlohmann_json::nlohmann_json)
target_sources(test_apps PRIVATE ${PROJECT_SOURCE_DIR}/apps/progress_reporter.cc)  # its unit test
shapeprobe_test_area(controllers shapeprobe_controllers)
shapeprobe_test_area(bench shapeprobe_benchsuite nlohmann_json::nlohmann_json)
if(TARGET shapeprobe_mujoco)
  shapeprobe_test_area(mujoco shapeprobe_mujoco)
endif()

# core must not know MuJoCo or yaml-cpp (shared/DESIGN.md): enforced on every test run.
add_test(NAME core_includes_no_mujoco_or_yaml
         COMMAND ${CMAKE_COMMAND} -DDIR=${PROJECT_SOURCE_DIR}/core -P ${CMAKE_CURRENT_SOURCE_DIR}/check_core_includes.cmake)

# Issue 8: CI regresses the costs of bench/ci_suite.yaml against the committed bench/baseline.json on every
# submission (exit 5 and a per-entry diff on a regression; rebaseline command in the baseline's header).
if(TARGET shapeprobe)
  add_test(NAME bench_check_ci_suite
           COMMAND $<TARGET_FILE:shapeprobe> bench bench/ci_suite.yaml --check bench/baseline.json
                   --out ${CMAKE_CURRENT_BINARY_DIR}/bench_check_ci_suite
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(bench_check_ci_suite PROPERTIES TIMEOUT 300)
endif()

# The bench's --repeat runs each strategy twice and fails (exit 1) when the two runs' costs or meshes differ:
# the same scenario and seed give bitwise the same costs and mesh, across processes.
if(TARGET shapeprobe_bench)
  add_test(NAME bench_repeat_is_bitwise_deterministic
           COMMAND $<TARGET_FILE:shapeprobe_bench> --scenarios scenarios --shapes sphere,torus --eps 0.2
                   --strategy paper,nearest_shortest_line_reuse_defer --no-peer --repeat 2
                   --json ${CMAKE_CURRENT_BINARY_DIR}/bench_repeat.json
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(bench_repeat_is_bitwise_deterministic PROPERTIES TIMEOUT 120)
endif()

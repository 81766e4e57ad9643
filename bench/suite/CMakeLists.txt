# bench/suite: benchmark suites, their committed baseline and the check (issue 8). Used by `shapeprobe bench`
# (apps/bench_command.cc) and by tests/bench.
add_library(shapeprobe_benchsuite STATIC suite.cc baseline.cc report.cc)
target_include_directories(shapeprobe_benchsuite PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(shapeprobe_benchsuite PUBLIC shapeprobe_sim PRIVATE nlohmann_json::nlohmann_json yaml-cpp)
# BaselineCommand says "from the repository root" when run from this source tree's root (bench/baseline.json).
target_compile_definitions(shapeprobe_benchsuite PRIVATE SHAPEPROBE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
if(TARGET shapeprobe_mujoco)
  # The suite's device factory builds MuJoCo worlds too (SHAPEPROBE_HAS_MUJOCO comes with the target).
  target_link_libraries(shapeprobe_benchsuite PUBLIC shapeprobe_mujoco)
endif()

# bench/suite: the library behind `shapeprobe bench SUITE.yaml` (suites, baseline, check, reports).
add_subdirectory(suite)

# shapeprobe_bench: the reference shapes x epsilons x strategies beside CGAL's mesher (bench/bench.cc).
file(GLOB BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
if(BENCH_SOURCES)
  add_executable(shapeprobe_bench ${BENCH_SOURCES})
  target_link_libraries(shapeprobe_bench PRIVATE shapeprobe_sim CGAL::CGAL nlohmann_json::nlohmann_json)
  if(TARGET shapeprobe_mujoco)
    target_link_libraries(shapeprobe_bench PRIVATE shapeprobe_mujoco)
  endif()
endif()

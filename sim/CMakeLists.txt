# sim: scenario files, the analytic world, run-directory writers (no MuJoCo here).
file(GLOB SIM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_library(shapeprobe_sim STATIC ${SIM_SOURCES})
target_include_directories(shapeprobe_sim PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(shapeprobe_sim PUBLIC shapeprobe_core PRIVATE yaml-cpp PkgConfig::MUPARSER
                      nlohmann_json::nlohmann_json CGAL::CGAL)

# sim/mujoco: the MuJoCo world (gantry, device, viewer support). MuJoCo headers stay in these .cc files.
if(SHAPEPROBE_WITH_MUJOCO)
  file(GLOB SIM_MUJOCO_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/mujoco/*.cc)
  if(SIM_MUJOCO_SOURCES)
    add_library(shapeprobe_mujoco STATIC ${SIM_MUJOCO_SOURCES})
    target_include_directories(shapeprobe_mujoco PUBLIC ${PROJECT_SOURCE_DIR})
    target_link_libraries(shapeprobe_mujoco PUBLIC shapeprobe_sim shapeprobe_controllers PRIVATE mujoco::mujoco)
    target_compile_definitions(shapeprobe_mujoco PUBLIC SHAPEPROBE_HAS_MUJOCO=1)
  endif()
endif()

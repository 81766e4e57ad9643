cmake_minimum_required(VERSION 3.25)
project(shapeprobe VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
# Determinism: no fused multiply-add contraction differences between TUs, no fast-math.
add_compile_options(-Wall -Wextra -Wno-unused-parameter -ffp-contract=off)

option(SHAPEPROBE_WITH_MUJOCO "Build the MuJoCo world, controllers and viewer" ON)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(CGAL 5.5 REQUIRED)
find_package(yaml-cpp 0.7 REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(GTest REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(MUPARSER REQUIRED IMPORTED_TARGET muparser)
if(SHAPEPROBE_WITH_MUJOCO)
  find_package(mujoco 2.2 REQUIRED)
endif()

configure_file(core/version.h.in ${CMAKE_BINARY_DIR}/generated/shapeprobe/version.h @ONLY)

add_subdirectory(core)
add_subdirectory(sim)
add_subdirectory(controllers)
add_subdirectory(apps)
add_subdirectory(bench)

enable_testing()
add_subdirectory(tests)

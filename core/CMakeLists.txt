# core: the algorithm. Links Eigen and CGAL only; CGAL stays PRIVATE so its headers never leak.
file(GLOB CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_library(shapeprobe_core STATIC ${CORE_SOURCES})
target_include_directories(shapeprobe_core PUBLIC ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR}/generated)
target_link_libraries(shapeprobe_core PUBLIC Eigen3::Eigen PRIVATE CGAL::CGAL)

find_package(benchmark REQUIRED)
# Micro-benchmarks: one executable per benchmarks/bench_*.cc. Built, never run by ctest.
file(GLOB VDBSCAN_BENCH_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cc")
foreach(source ${VDBSCAN_BENCH_SOURCES})
  get_filename_component(name "${source}" NAME_WE)
  add_executable(${name} "${source}")
  target_compile_options(${name} PRIVATE ${VDBSCAN_WARNINGS})
  target_link_libraries(${name} PRIVATE vdbscan benchmark::benchmark)
  # Fixtures shared with the tests (tests/support/*_fixtures.h, header-only).
  target_include_directories(${name} PRIVATE "${CMAKE_SOURCE_DIR}/tests")
endforeach()
# bench_fusion: OctoMap (Debian's liboctomap-dev) is the peer of the labels.
find_package(octomap QUIET)
if(octomap_FOUND AND TARGET bench_fusion)
  target_include_directories(bench_fusion PRIVATE ${OCTOMAP_INCLUDE_DIRS})
  target_link_libraries(bench_fusion PRIVATE ${OCTOMAP_LIBRARIES})
elseif(TARGET bench_fusion)
  set_target_properties(bench_fusion PROPERTIES EXCLUDE_FROM_ALL TRUE)
endif()

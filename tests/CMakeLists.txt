find_package(GTest REQUIRED)
include(GoogleTest)

# One test executable per folder: tests/<module>/*.cc becomes test_<module>, linked against
# vdbscan_<module> (plus the extra modules listed below for its ground truth), so that a
# module's tests build without the rest. tests/cli holds end-to-end tests of the command.
set(VDBSCAN_TEST_EXTRA_geometry vdbscan_io vdbscan_synth)
set(VDBSCAN_TEST_EXTRA_io vdbscan_synth vdbscan_ct)
set(VDBSCAN_TEST_EXTRA_mesh vdbscan_synth vdbscan_io)
set(VDBSCAN_TEST_EXTRA_carve vdbscan_synth vdbscan_mesh vdbscan_turntable)
set(VDBSCAN_TEST_EXTRA_turntable vdbscan_synth)
set(VDBSCAN_TEST_EXTRA_calib vdbscan_synth)
set(VDBSCAN_TEST_EXTRA_ct vdbscan_synth vdbscan_io)
set(VDBSCAN_TEST_EXTRA_inspect vdbscan_synth vdbscan_io vdbscan_ct)
set(VDBSCAN_TEST_EXTRA_cli vdbscan)
# Shared fixtures (tests/support) that only some folders use, because of what they link.
set(VDBSCAN_TEST_SOURCES_carve "${CMAKE_CURRENT_SOURCE_DIR}/support/dino_fixture.cc")
set(VDBSCAN_TEST_SOURCES_turntable "${CMAKE_CURRENT_SOURCE_DIR}/support/dino_fixture.cc")

file(GLOB VDBSCAN_TEST_DIRS LIST_DIRECTORIES true RELATIVE "${CMAKE_CURRENT_SOURCE_DIR}"
     CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*")
foreach(module ${VDBSCAN_TEST_DIRS})
  if(NOT IS_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}/${module}" OR module STREQUAL "support")
    continue()
  endif()
  file(GLOB module_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/${module}/*.cc")
  if(NOT module_sources)
    continue()
  endif()
  set(target test_${module})
  add_executable(${target} ${module_sources} "${CMAKE_CURRENT_SOURCE_DIR}/support/test_support.cc"
                 ${VDBSCAN_TEST_SOURCES_${module}})
  target_include_directories(${target} PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}")
  target_compile_options(${target} PRIVATE ${VDBSCAN_WARNINGS})
  set(module_lib vdbscan_${module})
  if(module STREQUAL "cli" OR NOT TARGET ${module_lib})
    set(module_lib vdbscan)
  endif()
  target_link_libraries(${target} PRIVATE ${module_lib} ${VDBSCAN_TEST_EXTRA_${module}}
                        GTest::gtest GTest::gtest_main)
  if(module STREQUAL "cli")
    target_compile_definitions(${target} PRIVATE VDBSCAN_CLI_PATH="$<TARGET_FILE:vdbscan_cli>")
    add_dependencies(${target} vdbscan_cli)
  endif()
  gtest_discover_tests(${target} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 900)
endforeach()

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
set(VDBSCAN_TEST_EXTRA_laser vdbscan_synth)
set(VDBSCAN_TEST_EXTRA_multiview vdbscan_synth vdbscan_calib)
set(VDBSCAN_TEST_EXTRA_ct vdbscan_synth vdbscan_io)
set(VDBSCAN_TEST_EXTRA_inspect vdbscan_synth vdbscan_io vdbscan_ct)
set(VDBSCAN_TEST_EXTRA_fusion vdbscan_synth vdbscan_io)
set(VDBSCAN_TEST_EXTRA_plan vdbscan_synth vdbscan_io)
set(VDBSCAN_TEST_EXTRA_view vdbscan_synth vdbscan_io)
set(VDBSCAN_TEST_EXTRA_cli vdbscan)
# The fuzz harnesses' replay test (tests/fuzz) needs the readers only.
set(VDBSCAN_TEST_LIB_fuzz vdbscan_io)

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
  add_executable(${target} ${module_sources} "${CMAKE_CURRENT_SOURCE_DIR}/support/test_support.cc")
  target_include_directories(${target} PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}")
  target_compile_options(${target} PRIVATE ${VDBSCAN_WARNINGS})
  set(module_lib vdbscan_${module})
  if(module STREQUAL "cli" OR NOT TARGET ${module_lib})
    set(module_lib vdbscan)
  endif()
  if(VDBSCAN_TEST_LIB_${module})
    set(module_lib ${VDBSCAN_TEST_LIB_${module}})
  endif()
  target_link_libraries(${target} PRIVATE ${module_lib} ${VDBSCAN_TEST_EXTRA_${module}}
                        GTest::gtest GTest::gtest_main)
  if(module STREQUAL "cli")
    target_compile_definitions(${target} PRIVATE VDBSCAN_CLI_PATH="$<TARGET_FILE:vdbscan_cli>")
    add_dependencies(${target} vdbscan_cli)
  endif()
  # Label: the module's name (the sanitizer job selects its suites with
  # `ctest -L '^(core|io|fuzz)$'`; a second label per test was dropped by gtest_discover_tests,
  # which splits a list-valued property into separate arguments).
  set(labels ${module})
  if(module STREQUAL "io" OR module STREQUAL "fuzz")
    target_link_libraries(${target} PRIVATE gdcmMSFF)  # tests write small DICOM files
  endif()
  if(module STREQUAL "fuzz")
    target_compile_definitions(${target} PRIVATE
                               VDBSCAN_FUZZ_REGRESSIONS="${CMAKE_CURRENT_SOURCE_DIR}/fuzz/regressions")
  endif()
  gtest_discover_tests(${target} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 900 LABELS "${labels}")
endforeach()

# The MPI test of `vdbscan ct` (tests/cli/test_cli_ct.cc, CliCtMpi.*) runs mpirun when the
# command is built with MPI; it skips with a message otherwise.
if(VDBSCAN_HAVE_MPI AND TARGET test_cli)
  target_compile_definitions(test_cli PRIVATE VDBSCAN_MPIEXEC="${MPIEXEC_EXECUTABLE}")
endif()

# test_fusion's OctoMap agreement test links Debian's liboctomap-dev when CMake finds it (it
# skips with a message otherwise; tools/scripts/install-deps.sh --bench installs it).
find_package(octomap QUIET)
if(octomap_FOUND AND TARGET test_fusion)
  target_include_directories(test_fusion PRIVATE ${OCTOMAP_INCLUDE_DIRS})
  target_link_libraries(test_fusion PRIVATE ${OCTOMAP_LIBRARIES})
  target_compile_definitions(test_fusion PRIVATE VDBSCAN_HAVE_OCTOMAP=1)
endif()

# libFuzzer harnesses of the readers (VDBSCAN_FUZZ, clang): one binary, the reader picked by
# VDBSCAN_FUZZ_TARGET (tools/scripts/fuzz.sh runs each).
if(VDBSCAN_FUZZ)
  add_executable(fuzz_readers "${CMAKE_CURRENT_SOURCE_DIR}/fuzz/libfuzzer/fuzz_main.cc"
                              "${CMAKE_CURRENT_SOURCE_DIR}/fuzz/fuzz_targets.cc")
  target_include_directories(fuzz_readers PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}")
  target_link_libraries(fuzz_readers PRIVATE vdbscan_io gdcmMSFF)
  target_link_options(fuzz_readers PRIVATE -fsanitize=fuzzer)
endif()

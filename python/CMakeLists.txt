# The `vdbscan` Python module (docs/python.md): pybind11 over the library, for Debian's system
# interpreter (/usr/bin/python3 unless VDBSCAN_PYTHON says otherwise). Built into
# build/python/ (importable with PYTHONPATH=build/python); `cmake --install` puts it in that
# interpreter's site-packages (platlib). Its pytest suite (python/tests) runs under ctest.
set(VDBSCAN_PYTHON "/usr/bin/python3" CACHE FILEPATH "Interpreter the Python module is built for")
set(Python_EXECUTABLE "${VDBSCAN_PYTHON}")
set(PYBIND11_FINDPYTHON ON)
find_package(pybind11 CONFIG QUIET)
if(NOT pybind11_FOUND)
  message(STATUS "vdbscan: pybind11 not found (apt-get install pybind11-dev python3-pybind11): "
                 "the Python module is not built")
  return()
endif()
message(STATUS "vdbscan: Python module for ${Python_EXECUTABLE} (${Python_VERSION})")

pybind11_add_module(vdbscan_python vdbscan_module.cc)
set_target_properties(vdbscan_python PROPERTIES OUTPUT_NAME vdbscan
                      LIBRARY_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/python")
target_compile_options(vdbscan_python PRIVATE ${VDBSCAN_WARNINGS})
# Only the modules it binds (not view).
target_link_libraries(vdbscan_python PRIVATE vdbscan_turntable vdbscan_inspect vdbscan_synth vdbscan_ct vdbscan_fusion vdbscan_plan vdbscan_laser
                                             vdbscan_calib vdbscan_multiview)
# Python dlopens the module with its dependencies in its local scope, module first: any inline
# OpenVDB symbol it exported (e.g. the std::call_once trampolines of Tree::treeType()) would
# interpose libopenvdb's own and crash openvdb::initialize(). Export PyInit_vdbscan only.
target_link_options(vdbscan_python PRIVATE "LINKER:--version-script=${CMAKE_CURRENT_SOURCE_DIR}/exports.map")
set_property(TARGET vdbscan_python APPEND PROPERTY LINK_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/exports.map")

execute_process(COMMAND "${Python_EXECUTABLE}" -c "import sysconfig; print(sysconfig.get_path('platlib'))"
                OUTPUT_VARIABLE VDBSCAN_PYTHON_PLATLIB OUTPUT_STRIP_TRAILING_WHITESPACE)
install(TARGETS vdbscan_python LIBRARY DESTINATION "${VDBSCAN_PYTHON_PLATLIB}")

if(VDBSCAN_BUILD_TESTS)
  execute_process(COMMAND "${Python_EXECUTABLE}" -c "import pytest, numpy" RESULT_VARIABLE VDBSCAN_PYTEST_MISSING
                  OUTPUT_QUIET ERROR_QUIET)
  if(VDBSCAN_PYTEST_MISSING)
    message(STATUS "vdbscan: pytest or numpy missing for ${Python_EXECUTABLE}: the Python tests are not run "
                   "(apt-get install python3-pytest python3-numpy)")
  else()
    # One ctest test for the whole pytest suite; VDBSCAN_DATA passes through from the
    # environment (data tests skip when it is unset, fail when it is set and a file is missing).
    add_test(NAME python.pytest
             COMMAND "${Python_EXECUTABLE}" -m pytest -q -p no:cacheprovider "${CMAKE_CURRENT_SOURCE_DIR}/tests")
    set_tests_properties(python.pytest PROPERTIES TIMEOUT 900 LABELS python
                         ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;VDBSCAN_CLI=$<TARGET_FILE:vdbscan_cli>;VDBSCAN_BUILD_DIR=${CMAKE_BINARY_DIR}")
  endif()
endif()

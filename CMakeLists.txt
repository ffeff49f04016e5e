cmake_minimum_required(VERSION 3.18)
project(vdbscan VERSION 0.1.0 LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(VDBSCAN_BUILD_TESTS "Build the GoogleTest suite" ON)
option(VDBSCAN_BUILD_BENCHMARKS "Build the Google Benchmark micro-benchmarks" ON)
# The Python module (python/, docs/python.md): built when pybind11 is found. Its static
# libraries are linked into a shared module, so every target is position-independent.
option(VDBSCAN_BUILD_PYTHON "Build the pybind11 module vdbscan when pybind11 is found" ON)
if(VDBSCAN_BUILD_PYTHON)
  set(CMAKE_POSITION_INDEPENDENT_CODE ON)
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

# Order matters on Debian 12: TBB (config) and Ceres must come before OpenVDB, whose
# find module would otherwise define some of TBB's imported targets a second time.
find_package(TBB CONFIG REQUIRED)
find_package(Ceres REQUIRED)
list(APPEND CMAKE_MODULE_PATH "/usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/OpenVDB"
     "/usr/lib/cmake/OpenVDB" "/usr/local/lib/cmake/OpenVDB")
find_package(OpenVDB REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs calib3d)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(embree 3 REQUIRED)

set(VDBSCAN_WARNINGS -Wall -Wextra)

# Hardening builds (docs/reliability.md). VDBSCAN_SANITIZE: AddressSanitizer + UBSan on all
# of our code (GCC or clang), for the core, io and fuzz suites in build-asan
# (tools/scripts/sanitize.sh). VDBSCAN_FUZZ: clang only,
# the same plus libFuzzer's coverage; adds the fuzz_readers target (tests/fuzz).
option(VDBSCAN_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(VDBSCAN_FUZZ "Build the libFuzzer harnesses of the readers (clang)" OFF)
if(VDBSCAN_SANITIZE OR VDBSCAN_FUZZ)
  set(VDBSCAN_SANITIZER_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=undefined
                              -fno-omit-frame-pointer)
  if(VDBSCAN_FUZZ)
    if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
      message(FATAL_ERROR "VDBSCAN_FUZZ needs clang (cmake -DCMAKE_CXX_COMPILER=clang++-14)")
    endif()
    list(APPEND VDBSCAN_SANITIZER_FLAGS -fsanitize=fuzzer-no-link
         "-fsanitize-ignorelist=${CMAKE_CURRENT_SOURCE_DIR}/tests/fuzz/ubsan_ignorelist.txt")
  endif()
  add_compile_options(${VDBSCAN_SANITIZER_FLAGS})
  add_link_options(-fsanitize=address,undefined)
endif()

# The library is one static library per module (libvdbscan/src/<module>/*.cc), each linking
# only the modules it builds on, so a module and its tests build without the others.
# `vdbscan::vdbscan` is all of them.
function(vdbscan_module name)
  cmake_parse_arguments(M "" "" "DEPS;PRIVATE_DEPS" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/libvdbscan/src/${name}/*.cc")
  set(target vdbscan_${name})
  if(sources)
    add_library(${target} STATIC ${sources})
    target_compile_options(${target} PRIVATE ${VDBSCAN_WARNINGS})
    target_link_libraries(${target} PUBLIC ${M_DEPS} PRIVATE ${M_PRIVATE_DEPS})
    target_include_directories(${target} PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/libvdbscan/include")
  else()
    add_library(${target} INTERFACE)
    target_link_libraries(${target} INTERFACE ${M_DEPS})
    target_include_directories(${target} INTERFACE "${CMAKE_CURRENT_SOURCE_DIR}/libvdbscan/include")
  endif()
  set_property(GLOBAL APPEND PROPERTY VDBSCAN_MODULES ${target})
endfunction()

vdbscan_module(core DEPS OpenVDB::openvdb TBB::tbb nlohmann_json::nlohmann_json)
target_compile_definitions(vdbscan_core PUBLIC VDBSCAN_VERSION="${PROJECT_VERSION}")
# Ray casting against triangles (geometry/raycaster): Embree, linked privately (no public
# header includes it).
vdbscan_module(geometry DEPS vdbscan_core Eigen3::Eigen PRIVATE_DEPS embree)
# CT volumes (io/volume_io): DICOM series through GDCM's image layer only, linked privately (its
# config file does not pull VTK in); zlib for gzip-encoded NRRD.
set(GDCM_SKIP_USE_VTK ON)
find_package(GDCM REQUIRED CONFIG)
find_package(ZLIB REQUIRED)
vdbscan_module(io DEPS vdbscan_geometry ${OpenCV_LIBS} PRIVATE_DEPS gdcmMSFF ZLIB::ZLIB)
vdbscan_module(synth DEPS vdbscan_io vdbscan_calib vdbscan_laser PRIVATE_DEPS vdbscan_ct ZLIB::ZLIB)
vdbscan_module(mesh DEPS vdbscan_geometry)
# The carving engine uses geometry and OpenCV's core (masks as cv::Mat) only (docs/architecture.md).
vdbscan_module(carve DEPS vdbscan_geometry opencv_core)
# The turntable pipeline: segmentation, silhouettes of a data set, colour from the views and
# the end-to-end reconstructTurntable.
vdbscan_module(turntable DEPS vdbscan_carve vdbscan_mesh vdbscan_io)
vdbscan_module(ct DEPS vdbscan_mesh vdbscan_io)
vdbscan_module(calib DEPS vdbscan_io PRIVATE_DEPS Ceres::ceres)
vdbscan_module(laser DEPS vdbscan_calib PRIVATE_DEPS Ceres::ceres)
vdbscan_module(multiview DEPS vdbscan_io PRIVATE_DEPS Ceres::ceres)
# Inspection against CAD (ICP, deviations, report): nanoflann (header-only, libnanoflann-dev)
# for the k-d tree of point-cloud targets; ct for CT volumes, mesh and io (the report's files).
vdbscan_module(inspect DEPS vdbscan_ct vdbscan_mesh vdbscan_io)
# Range-scan fusion (docs/range-scans.md): range solids as carving evidence, labels, surface tags.
vdbscan_module(fusion DEPS vdbscan_carve vdbscan_mesh)
# Next-best-view planning (docs/range-scans.md, "Planning"): ray marching over the fusion solid.
vdbscan_module(plan DEPS vdbscan_fusion)
# The browser viewer (docs/viewer.md): self-contained HTML of a mesh, workspace or result folder.
vdbscan_module(view DEPS vdbscan_inspect vdbscan_fusion)

get_property(VDBSCAN_ALL_MODULES GLOBAL PROPERTY VDBSCAN_MODULES)
add_library(vdbscan INTERFACE)
target_link_libraries(vdbscan INTERFACE ${VDBSCAN_ALL_MODULES} Ceres::ceres)
add_library(vdbscan::vdbscan ALIAS vdbscan)

# The command: tools/*.cc; each subcommand registers itself (tools/command.h).
file(GLOB VDBSCAN_TOOL_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/tools/*.cc")
list(REMOVE_ITEM VDBSCAN_TOOL_SOURCES "${CMAKE_CURRENT_SOURCE_DIR}/tools/ct_mpi.cc")  # below
add_executable(vdbscan_cli ${VDBSCAN_TOOL_SOURCES})
set_target_properties(vdbscan_cli PROPERTIES OUTPUT_NAME vdbscan)
# `cmake --install build` puts the command in PREFIX/bin (default /usr/local) and the Python
# module in the interpreter's site-packages (python/CMakeLists.txt).
include(GNUInstallDirs)
install(TARGETS vdbscan_cli RUNTIME DESTINATION "${CMAKE_INSTALL_BINDIR}")
target_compile_options(vdbscan_cli PRIVATE ${VDBSCAN_WARNINGS})
target_link_libraries(vdbscan_cli PRIVATE vdbscan CLI11::CLI11)
# `mpirun -np N vdbscan ct` over MPI ranks (docs/scaling.md), used when CMake finds MPI (Debian:
# libopenmpi-dev openmpi-bin); the library and the tests do not need it. Only tools/ct_mpi.cc
# sees mpi.h.
option(VDBSCAN_MPI "Build vdbscan ct over MPI ranks when MPI is found" ON)
add_library(vdbscan_cli_mpi STATIC tools/ct_mpi.cc)
target_compile_options(vdbscan_cli_mpi PRIVATE ${VDBSCAN_WARNINGS})
target_link_libraries(vdbscan_cli_mpi PUBLIC vdbscan_ct)
set(VDBSCAN_HAVE_MPI OFF)
if(VDBSCAN_MPI)
  set(MPI_CXX_SKIP_MPICXX ON)  # the C API only, not the deprecated C++ bindings
  find_package(MPI QUIET COMPONENTS CXX)
  if(MPI_CXX_FOUND)
    set(VDBSCAN_HAVE_MPI ON)
    target_link_libraries(vdbscan_cli_mpi PRIVATE MPI::MPI_CXX)
    target_compile_definitions(vdbscan_cli_mpi PRIVATE VDBSCAN_HAVE_MPI=1)
  else()
    message(STATUS "vdbscan: MPI not found, `vdbscan ct` runs on one process only")
  endif()
endif()
target_link_libraries(vdbscan_cli PRIVATE vdbscan_cli_mpi)
# `vdbscan bench` finds the peer scripts in the source tree.
set_source_files_properties(tools/cmd_bench.cc PROPERTIES COMPILE_DEFINITIONS
                            VDBSCAN_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")

if(VDBSCAN_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(VDBSCAN_BUILD_PYTHON)
  add_subdirectory(python)
endif()
if(VDBSCAN_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()

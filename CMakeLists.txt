cmake_minimum_required(VERSION 3.20)
# Debian's older CMake config files (octomap, dynamicEDT3D, ompl) declare ancient policy
# versions that CMake 4 refuses; accept them instead of asking users to pass a flag.
set(CMAKE_POLICY_VERSION_MINIMUM 3.5 CACHE STRING "Oldest policy version accepted from package configs")
project(dapcf VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# colcon sets COLCON=1 in the environment of the builds it runs (colcon_core/command.py): a ROS 2
# workspace builds the libraries and their CMake package, not our tests and benchmarks.
if(DEFINED ENV{COLCON})
  set(_dapcf_dev_default OFF)
else()
  set(_dapcf_dev_default ON)
endif()
option(DAPCF_BUILD_TESTS "Build the gtest suites" ${_dapcf_dev_default})
option(DAPCF_BUILD_BENCH "Build the Google Benchmark programs" ${_dapcf_dev_default})
option(DAPCF_BUILD_PYTHON "Build the pybind11 module dapcf._core" ${SKBUILD})
# The flight code runs where it is built (the vehicle's computer or the simulation host), so it
# is compiled for that CPU's vector units (AVX2 / AVX-512 with FMA here): Eigen's fixed-size
# kernels in the MPC's Riccati recursion and RK4 Jacobians take about a third less time (RTI
# step in flight 0.51 → 0.34 ms, measured side by side). OFF for binaries meant for other CPUs.
option(DAPCF_NATIVE_ARCH "Compile for the build machine's CPU (-march=native)" ON)
if(DAPCF_NATIVE_ARCH)
  include(CheckCXXCompilerFlag)
  check_cxx_compiler_flag(-march=native DAPCF_HAS_MARCH_NATIVE)
  if(DAPCF_HAS_MARCH_NATIVE)
    add_compile_options($<$<COMPILE_LANGUAGE:CXX>:-march=native>)
  else()
    message(STATUS "dapcf: the compiler does not take -march=native; building for the generic CPU")
  endif()
endif()

include(cmake/DapcfLayers.cmake)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)

# Layers of DESIGN §3, each its own target; dapcf_layer() also rejects includes that point
# against the dependency direction.
dapcf_layer(core)
target_link_libraries(dapcf_core PUBLIC Eigen3::Eigen)
dapcf_layer(model DEPS core)
dapcf_layer(sim DEPS model core)
dapcf_layer(estimation DEPS model core)
dapcf_layer(control DEPS model core)
dapcf_layer(planning DEPS model core)
dapcf_layer(runtime DEPS sim estimation control planning model core)
target_link_libraries(dapcf_runtime PUBLIC Threads::Threads)
dapcf_layer(link DEPS runtime sim estimation control planning model core)

include(cmake/DapcfVendors.cmake)
include(cmake/DapcfMavlink.cmake)
include(cmake/DapcfInstall.cmake)

# Test rigs shared by the benchmarks, the bindings and their tests (bench/*_rig.cpp): closed
# loops with their own simple controllers that exist to measure a component, not to fly.
file(GLOB _rig_srcs CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/bench/*_rig.cpp)
add_library(dapcf_bench_rigs STATIC ${_rig_srcs})
target_link_libraries(dapcf_bench_rigs PUBLIC dapcf_runtime)
target_include_directories(dapcf_bench_rigs PUBLIC ${PROJECT_SOURCE_DIR}/bench)
target_compile_options(dapcf_bench_rigs PRIVATE ${DAPCF_WARNINGS})

if(DAPCF_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  foreach(layer core model sim estimation control planning runtime link bench)
    file(GLOB _tests CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tests/cpp/${layer}/*_test.cpp)
    foreach(test_src ${_tests})
      get_filename_component(test_name ${test_src} NAME_WE)
      add_executable(${test_name} ${test_src})
      set(_lib dapcf_${layer})
      if(layer STREQUAL "bench")
        set(_lib dapcf_bench_rigs)
      endif()
      target_link_libraries(${test_name} PRIVATE ${_lib} GTest::gtest GTest::gtest_main)
      target_include_directories(${test_name} PRIVATE ${PROJECT_SOURCE_DIR}/tests/cpp)
      gtest_discover_tests(${test_name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
    endforeach()
  endforeach()
  # A downstream project finds the installed package and links it (tests/cmake/downstream).
  # A cross build hands the downstream project its toolchain and runs the program under its emulator.
  set(_downstream_cross)
  if(CMAKE_CROSSCOMPILING)
    string(REPLACE ";" "|" _emulator "${CMAKE_CROSSCOMPILING_EMULATOR}")
    list(APPEND _downstream_cross -DDAPCF_TOOLCHAIN_FILE=${CMAKE_TOOLCHAIN_FILE} "-DDAPCF_EMULATOR=${_emulator}")
    if(DEFINED DAPCF_AARCH64_SYSROOT)
      list(APPEND _downstream_cross -DDAPCF_AARCH64_SYSROOT=${DAPCF_AARCH64_SYSROOT})
    endif()
  endif()
  add_test(NAME cmake_package_downstream
           COMMAND ${CMAKE_COMMAND} -DDAPCF_BUILD_DIR=${CMAKE_BINARY_DIR} -DDAPCF_SOURCE_DIR=${PROJECT_SOURCE_DIR}
                   -DDAPCF_CXX_COMPILER=${CMAKE_CXX_COMPILER} ${_downstream_cross}
                   -P ${PROJECT_SOURCE_DIR}/tests/cmake/downstream_test.cmake)
  set_tests_properties(cmake_package_downstream PROPERTIES TIMEOUT 300)
endif()

if(DAPCF_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  file(GLOB _benches CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/bench/*_bench.cpp)
  foreach(bench_src ${_benches})
    get_filename_component(bench_name ${bench_src} NAME_WE)
    add_executable(${bench_name} ${bench_src})
    target_link_libraries(${bench_name} PRIVATE dapcf_link dapcf_bench_rigs benchmark::benchmark)
    if(SKBUILD)
      install(TARGETS ${bench_name} DESTINATION dapcf/bin)
    endif()
  endforeach()
endif()

if(DAPCF_BUILD_PYTHON)
  find_package(Python COMPONENTS Interpreter Development.Module REQUIRED)
  # Prefer the pybind11 of the Python environment that builds us over Debian's older copy.
  execute_process(COMMAND ${Python_EXECUTABLE} -m pybind11 --cmakedir
                  OUTPUT_VARIABLE _pybind11_dir OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  if(_pybind11_dir)
    set(pybind11_DIR ${_pybind11_dir})
  endif()
  find_package(pybind11 CONFIG REQUIRED)
  file(GLOB _binding_srcs CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/bindings/*.cpp)
  pybind11_add_module(_core NO_EXTRAS ${_binding_srcs})
  target_link_libraries(_core PRIVATE dapcf_link dapcf_bench_rigs)
  target_include_directories(_core PRIVATE ${PROJECT_SOURCE_DIR}/bindings)
  string(TOUPPER "${CMAKE_BUILD_TYPE}" _bt)
  target_compile_definitions(_core PRIVATE DAPCF_BUILD_TYPE="${CMAKE_BUILD_TYPE}"
                             DAPCF_CXX_FLAGS="${CMAKE_CXX_FLAGS} ${CMAKE_CXX_FLAGS_${_bt}}"
                             DAPCF_NATIVE_ARCH_STR="$<IF:$<AND:$<BOOL:${DAPCF_NATIVE_ARCH}>,$<BOOL:${DAPCF_HAS_MARCH_NATIVE}>>,-march=native,generic>")
  # Developer builds (no pip install) leave the module in <build>/python_module; set
  # DAPCF_CORE_DIR to that folder and PYTHONPATH=python to import it from the source tree.
  set_target_properties(_core PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python_module)
  install(TARGETS _core DESTINATION dapcf)
  install(DIRECTORY configs/ DESTINATION dapcf/configs)
endif()

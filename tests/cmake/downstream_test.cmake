# ctest cmake_package_downstream: install the built tree's dapcf_cmake component into a fresh prefix, then configure and
# build tests/cmake/downstream against it with find_package(dapcf) and run the program. The
# program prints the default vehicle's mass (VehicleParams::mass_kg, 1.05 kg) and the end of a
# 2 m rest-to-rest trajectory (x = 2): a wrong header or a missing library fails here.
foreach(v DAPCF_BUILD_DIR DAPCF_SOURCE_DIR DAPCF_CXX_COMPILER)
  if(NOT DEFINED ${v})
    message(FATAL_ERROR "${v} not set")
  endif()
endforeach()
set(work ${DAPCF_BUILD_DIR}/cmake_package_downstream)
file(REMOVE_RECURSE ${work})
# Only the CMake package's component: the libraries, headers and config (not the Python module).
execute_process(COMMAND ${CMAKE_COMMAND} --install ${DAPCF_BUILD_DIR} --prefix ${work}/prefix --component dapcf_cmake
                RESULT_VARIABLE rc OUTPUT_QUIET)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "install failed (${rc})")
endif()
# Cross builds (DAPCF_TOOLCHAIN_FILE): the same toolchain, dapcf's package named by its folder
# (the toolchain confines package searches to the target's root), the program run under
# DAPCF_EMULATOR ('|'-separated command).
set(cross_args)
set(emulator)
if(DAPCF_TOOLCHAIN_FILE)
  file(GLOB_RECURSE config ${work}/prefix/*/dapcfConfig.cmake)
  get_filename_component(config_dir "${config}" DIRECTORY)
  list(APPEND cross_args -DCMAKE_TOOLCHAIN_FILE=${DAPCF_TOOLCHAIN_FILE} -Ddapcf_DIR=${config_dir})
  if(DAPCF_AARCH64_SYSROOT)
    list(APPEND cross_args -DDAPCF_AARCH64_SYSROOT=${DAPCF_AARCH64_SYSROOT})
  endif()
  string(REPLACE "|" ";" emulator "${DAPCF_EMULATOR}")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} -S ${DAPCF_SOURCE_DIR}/tests/cmake/downstream -B ${work}/build
                        -DCMAKE_PREFIX_PATH=${work}/prefix -DCMAKE_CXX_COMPILER=${DAPCF_CXX_COMPILER}
                        -DCMAKE_BUILD_TYPE=Release ${cross_args}
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "downstream configure failed:\n${out}\n${err}")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} --build ${work}/build -j1 RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "downstream build failed:\n${out}\n${err}")
endif()
execute_process(COMMAND ${emulator} ${work}/build/downstream RESULT_VARIABLE rc OUTPUT_VARIABLE out)
if(NOT rc EQUAL 0 OR NOT out MATCHES "mass_kg=1\\.050000 end_x=2\\.000000")
  message(FATAL_ERROR "downstream program: rc ${rc}, printed '${out}'")
endif()
message(STATUS "downstream project found dapcf in ${work}/prefix: ${out}")

# Installs the layer libraries, the public headers and a CMake package (dapcfConfig.cmake with
# the exported targets dapcf::<layer>), so that a downstream CMake or colcon package can
# find_package(dapcf) and target_link_libraries(... dapcf::runtime). All of it is the install
# component dapcf_cmake; the Python wheel (scikit-build) leaves it out of its default install.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(DAPCF_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/dapcf CACHE STRING "Where dapcfConfig.cmake goes")
set(_dapcf_layers core model sim estimation control planning runtime link)
set(_dapcf_targets)
foreach(layer ${_dapcf_layers})
  set_target_properties(dapcf_${layer} PROPERTIES EXPORT_NAME ${layer})
  add_library(dapcf::${layer} ALIAS dapcf_${layer})
  list(APPEND _dapcf_targets dapcf_${layer})
endforeach()
# Fixed-size Eigen members change size and alignment with the vector ISA (AVX: 32-byte
# alignment), so code that includes our headers must be compiled for the same CPU as the
# libraries were.
if(DAPCF_NATIVE_ARCH AND DAPCF_HAS_MARCH_NATIVE)
  target_compile_options(dapcf_core INTERFACE $<INSTALL_INTERFACE:$<$<COMPILE_LANGUAGE:CXX>:-march=native>>)
endif()

set(_c COMPONENT dapcf_cmake)
if(SKBUILD)
  list(APPEND _c EXCLUDE_FROM_ALL)
endif()
install(TARGETS ${_dapcf_targets} EXPORT dapcfTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} ${_c}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} ${_c}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/cpp/include/dapcf DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} ${_c})
install(EXPORT dapcfTargets NAMESPACE dapcf:: DESTINATION ${DAPCF_INSTALL_CMAKEDIR} ${_c})
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/dapcfConfig.cmake.in
                              ${CMAKE_BINARY_DIR}/dapcfConfig.cmake INSTALL_DESTINATION ${DAPCF_INSTALL_CMAKEDIR})
write_basic_package_version_file(${CMAKE_BINARY_DIR}/dapcfConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_BINARY_DIR}/dapcfConfig.cmake ${CMAKE_BINARY_DIR}/dapcfConfigVersion.cmake
        DESTINATION ${DAPCF_INSTALL_CMAKEDIR} ${_c})
# colcon/ament: register the package in the install prefix's ament index, so ROS 2 tools list it.
install(FILES ${PROJECT_SOURCE_DIR}/package.xml DESTINATION ${CMAKE_INSTALL_DATADIR}/dapcf ${_c})
file(WRITE ${CMAKE_BINARY_DIR}/ament_index_marker "")
install(FILES ${CMAKE_BINARY_DIR}/ament_index_marker DESTINATION ${CMAKE_INSTALL_DATADIR}/ament_index/resource_index/packages
        RENAME dapcf ${_c})

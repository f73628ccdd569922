# Vendor libraries, each linked PRIVATE into the one layer whose adapter wraps it, so no
# vendor header reaches our public headers (DESIGN §3).
function(dapcf_vendor target)
  cmake_parse_arguments(V "" "" "INCLUDES;LIBS" ${ARGN})
  get_target_property(_type ${target} TYPE)
  set(_scope PRIVATE)
  if(_type STREQUAL "INTERFACE_LIBRARY")
    set(_scope INTERFACE)
  endif()
  if(V_INCLUDES)
    target_include_directories(${target} SYSTEM ${_scope} ${V_INCLUDES})
  endif()
  if(V_LIBS)
    target_link_libraries(${target} ${_scope} ${V_LIBS})
  endif()
endfunction()

find_package(PkgConfig REQUIRED)
pkg_check_modules(IPOPT REQUIRED IMPORTED_TARGET ipopt)
dapcf_vendor(dapcf_control LIBS PkgConfig::IPOPT)

find_package(octomap REQUIRED)
find_package(dynamicEDT3D REQUIRED)
find_package(ompl REQUIRED)
find_path(LBFGSPP_INCLUDE_DIR LBFGS.h REQUIRED)
dapcf_vendor(dapcf_planning
  INCLUDES ${OCTOMAP_INCLUDE_DIRS} ${DYNAMICEDT3D_INCLUDE_DIRS} ${OMPL_INCLUDE_DIRS} ${LBFGSPP_INCLUDE_DIR}
  LIBS ${OCTOMAP_LIBRARIES} ${DYNAMICEDT3D_LIBRARIES} ${OMPL_LIBRARIES})

# Vendor libraries, each linked PRIVATE into the one layer whose adapter wraps it, so no
# vendor header reaches our public headers (DESIGN §3).
find_package(PkgConfig REQUIRED)
pkg_check_modules(IPOPT REQUIRED IMPORTED_TARGET ipopt)
target_link_libraries(dapcf_control PRIVATE PkgConfig::IPOPT)

find_package(octomap REQUIRED)
find_package(dynamicEDT3D REQUIRED)
find_package(ompl REQUIRED)
find_path(LBFGSPP_INCLUDE_DIR LBFGS.h REQUIRED)
target_include_directories(dapcf_planning SYSTEM PRIVATE
  ${OCTOMAP_INCLUDE_DIRS} ${DYNAMICEDT3D_INCLUDE_DIRS} ${OMPL_INCLUDE_DIRS} ${LBFGSPP_INCLUDE_DIR})
target_link_libraries(dapcf_planning PRIVATE
  ${OCTOMAP_LIBRARIES} ${DYNAMICEDT3D_LIBRARIES} ${OMPL_LIBRARIES})

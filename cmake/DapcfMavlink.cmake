# The MAVLink C library, generated at build time from the dialect XML that pymavlink ships
# (ardupilotmega, MAVLink 2) with pymavlink's own C generator: the same XML as the Python side,
# so both agree on message layouts and CRC extras. Nothing is vendored. The headers go to
# <build>/mavlink and reach only the link layer's .cpp files (DESIGN §3: one adapter).
if(NOT Python_EXECUTABLE)
  find_package(Python COMPONENTS Interpreter REQUIRED)
endif()
execute_process(
  COMMAND ${Python_EXECUTABLE} -c "import os, pymavlink; print(os.path.dirname(pymavlink.__file__))"
  OUTPUT_VARIABLE _pymavlink_dir OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _pymavlink_rc ERROR_QUIET)
if(NOT _pymavlink_rc EQUAL 0 OR NOT EXISTS ${_pymavlink_dir}/dialects/v20/ardupilotmega.xml)
  message(FATAL_ERROR "pymavlink not found for ${Python_EXECUTABLE} (pip install pymavlink): it generates the MAVLink C library")
endif()

set(DAPCF_MAVLINK_XML ${_pymavlink_dir}/dialects/v20/ardupilotmega.xml)
set(DAPCF_MAVLINK_DIR ${CMAKE_BINARY_DIR}/mavlink)
file(GLOB _mavlink_xmls ${_pymavlink_dir}/dialects/v20/*.xml)  # ardupilotmega includes others
add_custom_command(
  OUTPUT ${DAPCF_MAVLINK_DIR}/ardupilotmega/mavlink.h
  COMMAND ${CMAKE_COMMAND} -E rm -rf ${DAPCF_MAVLINK_DIR}
  COMMAND ${Python_EXECUTABLE} -m pymavlink.tools.mavgen --lang=C --wire-protocol=2.0
          --output=${DAPCF_MAVLINK_DIR} ${DAPCF_MAVLINK_XML}
  DEPENDS ${_mavlink_xmls}
  COMMENT "Generating the MAVLink C library (pymavlink mavgen, ardupilotmega, MAVLink 2)"
  VERBATIM)
add_custom_target(dapcf_mavlink_generate DEPENDS ${DAPCF_MAVLINK_DIR}/ardupilotmega/mavlink.h)

add_library(dapcf_mavlink INTERFACE)
add_dependencies(dapcf_mavlink dapcf_mavlink_generate)
target_include_directories(dapcf_mavlink SYSTEM INTERFACE ${DAPCF_MAVLINK_DIR})

# LiDAR scan datagrams are authenticated with HMAC-SHA256 (OpenSSL's libcrypto).
find_package(OpenSSL REQUIRED COMPONENTS Crypto)

add_dependencies(dapcf_link dapcf_mavlink_generate)
# The generated headers are needed only to build the link layer, not by its users.
dapcf_vendor(dapcf_link LIBS $<BUILD_INTERFACE:dapcf_mavlink> OpenSSL::Crypto)

# No MAVLink header in a public header (DESIGN §3): such an include fails the configure.
file(GLOB_RECURSE _dapcf_public_headers CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/cpp/include/*.hpp)
foreach(h ${_dapcf_public_headers})
  file(STRINGS ${h} _mavlink_incs REGEX "^[ \t]*#[ \t]*include[ \t]*[<\"](ardupilotmega|common|standard|minimal|mavlink)[/_.]")
  if(_mavlink_incs)
    message(FATAL_ERROR "${h}: includes MAVLink; MAVLink stays in the link layer's .cpp files (DESIGN §3)")
  endif()
endforeach()

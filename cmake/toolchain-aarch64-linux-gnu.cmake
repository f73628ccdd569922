# Cross-compiling for the vehicle's computer (aarch64 Linux, e.g. the Jetson Orin NX) with Debian's
# cross toolchain (crossbuild-essential-arm64). The arm64 libraries come from a sysroot: by default
# <source>/build/aarch64-sysroot, which scripts/cross-aarch64 extracts from Debian's arm64 packages
# (the arm64 -dev packages of Ipopt and OMPL are not Multi-Arch: same, so installing them with
# dpkg would remove the amd64 ones the native build needs). Set DAPCF_AARCH64_SYSROOT=/ to use
# arm64 packages installed with dpkg's multiarch instead. Test programs run under qemu-user.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(_triplet aarch64-linux-gnu)
set(CMAKE_C_COMPILER ${_triplet}-gcc)
set(CMAKE_CXX_COMPILER ${_triplet}-g++)

if(NOT DEFINED DAPCF_AARCH64_SYSROOT)
  if(DEFINED ENV{DAPCF_AARCH64_SYSROOT})
    set(DAPCF_AARCH64_SYSROOT $ENV{DAPCF_AARCH64_SYSROOT})
  else()
    get_filename_component(DAPCF_AARCH64_SYSROOT ${CMAKE_CURRENT_LIST_DIR}/../build/aarch64-sysroot ABSOLUTE)
  endif()
endif()
set(DAPCF_AARCH64_SYSROOT ${DAPCF_AARCH64_SYSROOT} CACHE PATH "Root holding the arm64 libraries (/ for dpkg multiarch)")
# try_compile projects re-read this file; hand them the same root.
list(APPEND CMAKE_TRY_COMPILE_PLATFORM_VARIABLES DAPCF_AARCH64_SYSROOT)

if(DAPCF_AARCH64_SYSROOT STREQUAL "/")
  # Multiarch: arm64 headers and libraries beside the host's, the C library of the cross toolchain.
  set(CMAKE_FIND_ROOT_PATH /usr/${_triplet} /usr/lib/${_triplet} /usr)
  set(_runtime_root /usr/${_triplet})
  set(ENV{PKG_CONFIG_LIBDIR} /usr/lib/${_triplet}/pkgconfig:/usr/share/pkgconfig)
else()
  if(NOT EXISTS ${DAPCF_AARCH64_SYSROOT}/usr/lib/${_triplet})
    message(FATAL_ERROR "DAPCF_AARCH64_SYSROOT=${DAPCF_AARCH64_SYSROOT}: no usr/lib/${_triplet} in it (run scripts/cross-aarch64)")
  endif()
  # The compiler keeps its own C and C++ runtime (/usr/${_triplet}); headers and libraries of the
  # dependencies are looked up under the sysroot's multiarch directories.
  set(CMAKE_SYSROOT ${DAPCF_AARCH64_SYSROOT})
  set(CMAKE_FIND_ROOT_PATH ${DAPCF_AARCH64_SYSROOT})
  set(_runtime_root ${DAPCF_AARCH64_SYSROOT})
  set(ENV{PKG_CONFIG_LIBDIR} ${DAPCF_AARCH64_SYSROOT}/usr/lib/${_triplet}/pkgconfig:${DAPCF_AARCH64_SYSROOT}/usr/lib/pkgconfig:${DAPCF_AARCH64_SYSROOT}/usr/share/pkgconfig)
  set(ENV{PKG_CONFIG_SYSROOT_DIR} ${DAPCF_AARCH64_SYSROOT})
  # Shared libraries pulled in by other shared libraries (Ipopt → MUMPS → BLAS, ...).
  set(CMAKE_EXE_LINKER_FLAGS_INIT "-Wl,-rpath-link,${DAPCF_AARCH64_SYSROOT}/usr/lib/${_triplet} -Wl,-rpath-link,${DAPCF_AARCH64_SYSROOT}/lib/${_triplet}")
  set(CMAKE_SHARED_LINKER_FLAGS_INIT "${CMAKE_EXE_LINKER_FLAGS_INIT}")
endif()
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)   # build tools (Python for mavgen, ...) are the host's
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)

# ctest (and gtest_discover_tests) run each aarch64 program under qemu-user, its dynamic loader
# and libraries taken from the runtime root.
find_program(DAPCF_QEMU_AARCH64 qemu-aarch64-static qemu-aarch64)
if(DAPCF_QEMU_AARCH64)
  set(CMAKE_CROSSCOMPILING_EMULATOR ${DAPCF_QEMU_AARCH64} -L ${_runtime_root})
endif()

# SDP layer (docs/sdp.md): problem builder, SDPA and DSDP backends, SDPA-format export.
# Debian's libsdpa-dev (7.3.16) ships only a static libsdpa.a and no pkg-config file; it needs
# the sequential MUMPS and LAPACK/BLAS after it.  libdsdp-dev ships libdsdp.so.
find_library(RCVS_SDPA_LIB NAMES sdpa REQUIRED)
find_library(RCVS_DMUMPS_SEQ_LIB NAMES dmumps_seq REQUIRED)
find_library(RCVS_DSDP_LIB NAMES dsdp REQUIRED)
find_package(LAPACK REQUIRED)
find_path(RCVS_SDPA_INCLUDE_DIR NAMES sdpa_call.h REQUIRED)
find_path(RCVS_DSDP_INCLUDE_DIR NAMES dsdp/dsdp5.h REQUIRED)

rcvs_add_stage(sdp
  SOURCES
    program.cc
    solver.cc
    sdpa_backend.cc
    dsdp_backend.cc
    internal/linear_elimination.cc
    internal/sdpa_format.cc
    internal/solve_common.cc
    internal/status_mapping.cc
  DEPS rcvs_core
  PRIVATE_DEPS ${RCVS_SDPA_LIB} ${RCVS_DMUMPS_SEQ_LIB} ${RCVS_DSDP_LIB} LAPACK::LAPACK ${CMAKE_DL_LIBS})
target_include_directories(rcvs_sdp PRIVATE ${RCVS_SDPA_INCLUDE_DIR} ${RCVS_DSDP_INCLUDE_DIR})
# sdpa_call.h trips -Wpedantic/-Wextra; keep our own warnings on everything else.
set_source_files_properties(sdpa_backend.cc PROPERTIES COMPILE_OPTIONS "-Wno-pedantic;-Wno-unused-parameter")

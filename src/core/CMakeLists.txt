set(core_mpi_deps "")
if(RCVS_WITH_MPI)
  set(core_mpi_deps MPI::MPI_CXX)
endif()
rcvs_add_stage(core
  SOURCES scenario.cc io.cc json_io.cc log.cc stage_runner.cc cluster.cc seeds.cc blas.cc definiteness.cc
  DEPS Eigen3::Eigen spdlog::spdlog nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE_DEPS PkgConfig::TOMLPP ${core_mpi_deps})
if(RCVS_WITH_MPI)
  # Only cluster.cc includes mpi.h (core/cluster.h is MPI-free).
  set_source_files_properties(cluster.cc PROPERTIES COMPILE_DEFINITIONS RCVS_HAVE_MPI=1)
endif()

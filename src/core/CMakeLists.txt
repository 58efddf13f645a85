rcvs_add_stage(core
  SOURCES scenario.cc io.cc log.cc stage_runner.cc
  DEPS Eigen3::Eigen spdlog::spdlog nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE_DEPS PkgConfig::TOMLPP)

# `rcvs sweep`: the sweep file, the shared store of stage outputs, the case scheduler (local
# threads or MPI ranks through core/cluster.h) and the summary (docs/sweep.md).
rcvs_add_stage(sweep
  SOURCES sweep_file.cc store.cc case_record.cc sweep.cc summary.cc
  DEPS rcvs_pipeline
  PRIVATE_DEPS PkgConfig::TOMLPP)

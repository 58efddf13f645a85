rcvs_add_stage(funnel
  SOURCES problem.cc mproblem.cc qmax.cc qproblem.cc qproblem_build.cc vertex_matrices.cc diagnosis.cc gamma_iteration.cc certificate.cc design_search.cc terminal_bound.cc remainder_bound.cc sampled_data.cc fov_border.cc
  DEPS rcvs_sdp rcvs_errormodel rcvs_guidance rcvs_camera)

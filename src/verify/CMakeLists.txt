rcvs_add_stage(verify
  SOURCES verify.cc
  DEPS rcvs_funnel)

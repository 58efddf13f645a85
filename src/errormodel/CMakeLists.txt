rcvs_add_stage(errormodel
  SOURCES error_profile.cc
  DEPS rcvs_guidance)

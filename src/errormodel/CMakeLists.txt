rcvs_add_stage(errormodel
  SOURCES error_profile.cc error_model.cc
  DEPS rcvs_guidance)

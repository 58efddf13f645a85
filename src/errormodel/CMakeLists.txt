rcvs_add_stage(errormodel
  SOURCES error_profile.cc error_model.cc calibration.cc
  DEPS rcvs_guidance)

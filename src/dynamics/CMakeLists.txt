rcvs_add_stage(dynamics
  SOURCES mrp.cc attitude.cc hcw.cc two_body.cc truth.cc
  DEPS rcvs_core)

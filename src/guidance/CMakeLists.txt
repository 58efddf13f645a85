rcvs_add_stage(guidance
  SOURCES pointing.cc controller.cc nominal.cc
  DEPS rcvs_dynamics rcvs_camera)

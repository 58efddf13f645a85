# Perception (SPEC §6, issues 4-5): the image sets S0/S1/S2 (dataset.cc, rendering through the
# render stage) and the CNN (pose_net.cc, the only file that includes torch headers).
rcvs_add_stage(perception
  SOURCES dataset.cc
  DEPS rcvs_render rcvs_guidance
  PRIVATE_DEPS Threads::Threads)

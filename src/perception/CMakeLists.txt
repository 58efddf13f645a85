# Perception (SPEC §6, issue 5): the pose CNN.  pose_net.cc is the only file of RCVS that
# includes LibTorch headers; every header of this stage compiles without torch.
find_package(Torch REQUIRED)
rcvs_add_stage(perception
  SOURCES
    pose_net.cc
  DEPS rcvs_render
  PRIVATE_DEPS ${TORCH_LIBRARIES} ${CMAKE_DL_LIBS})

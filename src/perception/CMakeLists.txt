# Perception (docs/dataset.md, docs/perception.md): the image sets S0/S1/S2 (dataset.cc, rendered
# through the render stage), the pose CNN (pose_net.cc: the only file of RCVS that includes LibTorch
# headers; every header of this stage compiles without torch) and the composed perception map.
find_package(Torch REQUIRED)
find_package(Threads REQUIRED)
rcvs_add_stage(perception
  SOURCES
    dataset.cc
    pose_net.cc
    perception_map.cc
  DEPS rcvs_render rcvs_guidance
  PRIVATE_DEPS ${TORCH_LIBRARIES} ${CMAKE_DL_LIBS} Threads::Threads)
# Alone, outside the unity batch: LibTorch's headers stay in one translation unit, and GCC warns
# (-Wsubobject-linkage) about the file-local network type when the file is included in a batch.
set_source_files_properties(pose_net.cc PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)

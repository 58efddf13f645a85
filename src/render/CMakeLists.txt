# Renderer: the only stage that includes Embree headers (renderer.cc) and assimp
# headers (mesh_file.cc).
find_package(embree 3.13 REQUIRED)
find_package(assimp 5.2 REQUIRED)
find_package(Threads REQUIRED)
rcvs_add_stage(render
  SOURCES camera.cc image.cc sensor.cc satellite.cc stars.cc mesh_file.cc renderer.cc
  DEPS rcvs_guidance
  PRIVATE_DEPS embree assimp::assimp stb Threads::Threads)

# Renderer: the only stage that includes Embree headers (renderer.cc) and assimp
# headers (mesh_file.cc).
find_package(embree 3.13 REQUIRED)
find_package(assimp 5.2 REQUIRED)
find_package(Threads REQUIRED)
rcvs_add_stage(render
  SOURCES image.cc sensor.cc satellite.cc stars.cc mesh_file.cc target.cc renderer.cc
  DEPS rcvs_camera rcvs_guidance
  # stb (Debian's libstb: image.cc's PNG/JPEG codec) before assimp: libdraco, which assimp brings,
  # exports its own copy of the stbi_* functions, and with LibTorch's -Wl,--as-needed a later
  # -lstb was dropped and image.cc bound to that copy (tests/render/image_test.cc checks).
  PRIVATE_DEPS embree stb assimp::assimp Threads::Threads)

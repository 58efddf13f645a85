# Renderer (SPEC §5, issue 4): the only stage that includes Embree headers (renderer.cc).
find_package(embree 3.13 REQUIRED)
find_package(Threads REQUIRED)
rcvs_add_stage(render
  SOURCES camera.cc image.cc sensor.cc satellite.cc renderer.cc
  DEPS rcvs_guidance
  PRIVATE_DEPS embree stb Threads::Threads)

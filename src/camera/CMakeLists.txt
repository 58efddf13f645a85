# The camera model (docs/rendering.md § Camera model): intrinsics, lens distortion,
# the image border and the field-of-view constraint, cone and facets.  Pure geometry on Eigen,
# below every stage that projects through a camera: the renderer and the dataset draw with it,
# the synthesis and the verifier constrain and check with it, without the renderer's libraries.
rcvs_add_stage(camera
  SOURCES camera.cc fov.cc
  DEPS rcvs_core)

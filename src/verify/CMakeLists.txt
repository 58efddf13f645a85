# Verification (docs/verify.md): the dense certificate check, the γ re-check, the model-error Monte
# Carlo and vision in the loop (rendered images through the CNN: render and perception stages;
# the field of view through the camera model).
rcvs_add_stage(verify
  SOURCES verify.cc verify_record.cc closed_loop.cc vision.cc run_share.cc provenance.cc export_check.cc state_limits.cc robustness_margin.cc flight_calibration.cc premises.cc
  DEPS rcvs_funnel rcvs_camera rcvs_perception rcvs_render)

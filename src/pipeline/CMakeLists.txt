# The pipeline: one file per stage (inputs, outputs, acceptance policy, summary), the stage
# registry and the run summary; the CLI, the Python module and the sweep call it.
file(GLOB pipeline_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
rcvs_add_stage(pipeline
  SOURCES ${pipeline_srcs}
  DEPS rcvs_report rcvs_verify rcvs_funnel rcvs_errormodel rcvs_perception)

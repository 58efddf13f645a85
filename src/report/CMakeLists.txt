# Report (docs/report.md): figures drawn by gnuplot (pngcairo + svg terminals) from
# generated data and script files, and the self-contained report.html.
find_program(RCVS_GNUPLOT gnuplot REQUIRED)
rcvs_add_stage(report
  SOURCES gnuplot.cc report.cc html.cc artifacts.cc figures.cc headline.cc
  DEPS rcvs_render rcvs_errormodel rcvs_guidance rcvs_funnel rcvs_verify)
target_compile_definitions(rcvs_report PRIVATE RCVS_GNUPLOT_PATH="${RCVS_GNUPLOT}")

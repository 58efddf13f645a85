# The Python module's tests (docs/python.md), run by ctest through the interpreter the module is
# built for.  test_pipeline runs every stage function once on the tiny scenario tiny.toml into
# a shared run directory (the fixture python_tiny_run); the other tests read that run.
set(rcvs_py_run ${CMAKE_CURRENT_BINARY_DIR}/tiny_run)
set(rcvs_py_env
  "PYTHONPATH=${PROJECT_BINARY_DIR}/python"
  "RCVS_TEST_RUN=${rcvs_py_run}"
  "RCVS_TEST_SCENARIO=${CMAKE_CURRENT_SOURCE_DIR}/tiny.toml"
  "RCVS_TEST_SCRATCH=${CMAKE_CURRENT_BINARY_DIR}/scratch"
  "RCVS_BINARY=$<TARGET_FILE:rcvs>"
  "RCVS_GAIN_SCHEDULE_EXAMPLE=$<TARGET_FILE:gain_schedule_example>"
  "RCVS_SOURCE_DIR=${PROJECT_SOURCE_DIR}"
  "MPLBACKEND=Agg")
if(RCVS_SANITIZE)
  # The interpreter is not instrumented: the sanitizer runtimes must be loaded before the module,
  # and CPython's own allocations that live until exit are not the module's leaks.
  execute_process(COMMAND ${CMAKE_CXX_COMPILER} -print-file-name=libasan.so OUTPUT_VARIABLE rcvs_asan OUTPUT_STRIP_TRAILING_WHITESPACE)
  execute_process(COMMAND ${CMAKE_CXX_COMPILER} -print-file-name=libubsan.so OUTPUT_VARIABLE rcvs_ubsan OUTPUT_STRIP_TRAILING_WHITESPACE)
  list(APPEND rcvs_py_env "LD_PRELOAD=${rcvs_asan}:${rcvs_ubsan}" "ASAN_OPTIONS=detect_leaks=0:abort_on_error=1")
  set(rcvs_py_preload "LD_PRELOAD='${rcvs_asan}:${rcvs_ubsan}' ASAN_OPTIONS=detect_leaks=0:abort_on_error=1 ")
endif()

function(rcvs_add_python_test name)
  # FIXTURE_SETUP: this test makes the tiny run; NO_RUN: it does not read it.
  cmake_parse_arguments(ARG "FIXTURE_SETUP;NO_RUN" "" "" ${ARGN})
  add_test(NAME python_${name}
           COMMAND ${Python_EXECUTABLE} -m unittest -v test_${name}
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(python_${name} PROPERTIES ENVIRONMENT "${rcvs_py_env}" TIMEOUT 600 LABELS python)
  if(ARG_FIXTURE_SETUP)
    set_tests_properties(python_${name} PROPERTIES FIXTURES_SETUP python_tiny_run)
  elseif(NOT ARG_NO_RUN)
    set_tests_properties(python_${name} PROPERTIES FIXTURES_REQUIRED python_tiny_run)
  endif()
endfunction()

rcvs_add_python_test(pipeline FIXTURE_SETUP)
rcvs_add_python_test(scenario NO_RUN)
rcvs_add_python_test(funnel)
rcvs_add_python_test(gain_schedule)
rcvs_add_python_test(perception)
rcvs_add_python_test(example)

# `cmake --install` of the component python into a scratch prefix: the package lands in
# RCVS_PYTHON_INSTALL_DIR and imports from there (the installed module needs only system libraries;
# in the sanitizer build the interpreter preloads the sanitizer runtimes, as above).
set(rcvs_py_prefix ${CMAKE_CURRENT_BINARY_DIR}/install_prefix)
add_test(NAME python_install
         COMMAND ${CMAKE_COMMAND} -E env PYTHONPATH=${rcvs_py_prefix}/${RCVS_PYTHON_INSTALL_DIR}
                 sh -c "rm -rf '${rcvs_py_prefix}' && '${CMAKE_COMMAND}' --install '${PROJECT_BINARY_DIR}' --component python --prefix '${rcvs_py_prefix}' > /dev/null && cd / && ${rcvs_py_preload}'${Python_EXECUTABLE}' -c 'import rcvs, sys; assert rcvs.__file__.startswith(sys.argv[1]), rcvs.__file__; print(rcvs.Scenario.default())' '${rcvs_py_prefix}'")
set_tests_properties(python_install PROPERTIES LABELS python TIMEOUT 120)

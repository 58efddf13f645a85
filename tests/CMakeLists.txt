# One test executable per stage, mirroring src/<stage>/; each TEST becomes one CTest test.
function(rcvs_add_stage_tests stage)
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${stage}/*_test.cc)
  if(NOT srcs)
    return()
  endif()
  add_executable(${stage}_tests ${srcs})
  target_link_libraries(${stage}_tests PRIVATE rcvs::rcvs GTest::gtest GTest::gtest_main GTest::gmock)
  target_include_directories(${stage}_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${stage}_tests PRIVATE
    RCVS_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/${stage}/data"
    RCVS_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    RCVS_BINARY_PATH="$<TARGET_FILE:rcvs>"
    RCVS_MPIEXEC="${RCVS_MPIEXEC}"
    RCVS_SANITIZER_BUILD=$<BOOL:${RCVS_SANITIZE}>)
  # The tests of the certificate path (negative tests, independent oracles, the lemmas and the
  # error model; docs/verify.md § How the verifier itself is tested) also carry the label
  # `certificate`: the set scripts/mutate.sh runs against each mutation.  All of them stay in
  # the default run.  The timeout is a guard, not a budget: on a slow 2-core virtual machine
  # (2026-12-21) the longest test took 495 s, against 139 s on the machine of the earlier runs.
  gtest_discover_tests(${stage}_tests DISCOVERY_TIMEOUT 60 TEST_FILTER "${RCVS_CERTIFICATE_TESTS}"
                       PROPERTIES TIMEOUT 1800 LABELS certificate)
  gtest_discover_tests(${stage}_tests DISCOVERY_TIMEOUT 60 TEST_FILTER "-${RCVS_CERTIFICATE_TESTS}"
                       PROPERTIES TIMEOUT 1800)
endfunction()

# A stage's test files are compiled in unity batches like the library (RCVS_UNITY_BUILD): a
# helper local to one file must not share its name with one in another file of the same stage
# (shared helpers go into a header beside the tests, e.g. funnel/funnel_like_bound.h).

# gtest filter of the `certificate` label (suite patterns, ':'-separated).
set(RCVS_CERTIFICATE_TESTS
    "Negative*:*Oracle.*:ErrorModel*:ErrorProfileMaxima.*:Lemma.*:VisionMonteCarlo.*:VisionCamera*:NonlinearityChannel.Direct*:Provenance.*:FixedGain*:ChannelFit.*:ErrorChannelBasis.*:RemainderBound.*:NodeBoundsEveryT.*:SampledData.*:Robustness.*:QProblem.ASolutionFailingTheVertexCheck*:FovCone.*:FovBorder*.*:IssForm.*:TerminalPointingBound.*:Definiteness.*:FlightCalibration.*:Uncertainty.*:StampCells.*")

foreach(stage IN LISTS RCVS_STAGES)
  if(TARGET rcvs_${stage})
    rcvs_add_stage_tests(${stage})
  endif()
endforeach()
if(rcvs_with_python)
  add_subdirectory(python)
endif()

# The mutation list (scripts/mutations.txt) against the code: each mutation still applies and
# names a test of the label, so a refactor that moves the code a mutation targets fails here,
# not only when the harness next runs.  Standard library only: any python3 will do.
find_program(RCVS_PYTHON3 python3 REQUIRED)
add_test(NAME MutationList.EveryMutationAppliesAndNamesALabelTest
         COMMAND ${RCVS_PYTHON3} ${PROJECT_SOURCE_DIR}/scripts/mutate.py --check --build-dir ${PROJECT_BINARY_DIR})
set_tests_properties(MutationList.EveryMutationAppliesAndNamesALabelTest PROPERTIES TIMEOUT 120)

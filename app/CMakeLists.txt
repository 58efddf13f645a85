file(GLOB app_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_executable(rcvs ${app_srcs})
target_include_directories(rcvs PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(rcvs PRIVATE rcvs::rcvs CLI11::CLI11)
# The binary sits at the top of the build tree: build/release/rcvs.
set_target_properties(rcvs PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}
                      UNITY_BUILD_BATCH_SIZE ${RCVS_LIBRARY_UNITY_BATCH_SIZE})
target_compile_options(rcvs PRIVATE $<$<CONFIG:Release>:-O1>)  # cold code (RCVS_COLD_STAGES)

# Each stage folder that exists defines a static library rcvs_<stage>.
# rcvs_add_stage(<stage> SOURCES ... DEPS ...) keeps every stage library alike.
function(rcvs_add_stage stage)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(rcvs_${stage} STATIC ${ARG_SOURCES})
  target_include_directories(rcvs_${stage} PUBLIC ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR}/include)
  target_link_libraries(rcvs_${stage} PUBLIC ${ARG_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  set_target_properties(rcvs_${stage} PROPERTIES POSITION_INDEPENDENT_CODE ON
                        UNITY_BUILD_BATCH_SIZE ${RCVS_LIBRARY_UNITY_BATCH_SIZE})
  if(stage IN_LIST RCVS_COLD_STAGES)
    target_compile_options(rcvs_${stage} PRIVATE $<$<CONFIG:Release>:-O1>)
  endif()
endfunction()

add_library(rcvs_all INTERFACE)
foreach(stage IN LISTS RCVS_STAGES)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${stage}/CMakeLists.txt)
    add_subdirectory(${stage})
    target_link_libraries(rcvs_all INTERFACE rcvs_${stage})
  endif()
endforeach()
add_library(rcvs::rcvs ALIAS rcvs_all)

# The Python module `rcvs` (docs/python.md): the C++ extension rcvs._rcvs (pybind11; only the .cc
# files here include pybind11) inside the pure-Python package python/rcvs/.  The package is laid
# out in the build tree as <build>/python/rcvs/ (PYTHONPATH=<build>/python) and installed into
# RCVS_PYTHON_INSTALL_DIR, which /usr/bin/python3 searches by default under /usr/local.
file(GLOB rcvs_python_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
# NO_EXTRAS: no link-time optimisation (minutes of extra link time on 2 cores).
pybind11_add_module(rcvs_python MODULE NO_EXTRAS ${rcvs_python_srcs})
target_link_libraries(rcvs_python PRIVATE rcvs::rcvs)
target_include_directories(rcvs_python PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
set(rcvs_python_pkg ${PROJECT_BINARY_DIR}/python/rcvs)
set_target_properties(rcvs_python PROPERTIES OUTPUT_NAME _rcvs LIBRARY_OUTPUT_DIRECTORY ${rcvs_python_pkg})

# The pure-Python files of the package, copied beside the extension (again whenever they change).
file(GLOB rcvs_python_pyfiles CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/rcvs/*.py)
foreach(f IN LISTS rcvs_python_pyfiles)
  get_filename_component(name ${f} NAME)
  configure_file(${f} ${rcvs_python_pkg}/${name} COPYONLY)
endforeach()

set(RCVS_PYTHON_INSTALL_DIR "lib/python${Python_VERSION_MAJOR}.${Python_VERSION_MINOR}/dist-packages"
    CACHE STRING "Where `cmake --install` puts the package rcvs (relative to CMAKE_INSTALL_PREFIX)")
install(TARGETS rcvs_python LIBRARY DESTINATION ${RCVS_PYTHON_INSTALL_DIR}/rcvs COMPONENT python)
install(FILES ${rcvs_python_pyfiles} DESTINATION ${RCVS_PYTHON_INSTALL_DIR}/rcvs COMPONENT python)

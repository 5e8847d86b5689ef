# `import vsl`: the pybind11 module (issue 30). The binding is thin: every computation is in
# the C++ libraries it links; these files only convert arguments, results and errors.
pybind11_add_module(vsl_python MODULE NO_EXTRAS
  ${CMAKE_CURRENT_SOURCE_DIR}/vsl_module.cc
  ${CMAKE_CURRENT_SOURCE_DIR}/vec_env_binding.cc
  ${CMAKE_CURRENT_SOURCE_DIR}/tools_binding.cc)
# The `vsl` executable target exists already: the target has another name, the module not.
set_target_properties(vsl_python PROPERTIES OUTPUT_NAME vsl
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python)
target_compile_options(vsl_python PRIVATE ${VSL_WARNINGS})
target_compile_definitions(vsl_python PRIVATE VSL_VERSION="${PROJECT_VERSION}")
# pybind11's and Python's headers are not ours: -Werror must not apply to their warnings.
target_include_directories(vsl_python SYSTEM PRIVATE ${pybind11_INCLUDE_DIRS}
  ${Python3_INCLUDE_DIRS})
target_link_libraries(vsl_python PRIVATE vsl_envs vsl_planner vsl_closed_loop)
# The libraries are static and built as position-dependent executable code (the default
# PIE of the compiler, not -fPIC): linked into a shared module their symbols must be local,
# which --exclude-libs makes them. So the module runs the same object code as the `vsl`
# binary (the throughput comparison compares like with like) and no library is rebuilt.
target_link_options(vsl_python PRIVATE -Wl,--exclude-libs,ALL)
# The pure-Python Stable Baselines 3 adapter, next to the module (one PYTHONPATH entry).
configure_file(${CMAKE_CURRENT_SOURCE_DIR}/vsl_sb3.py ${CMAKE_BINARY_DIR}/python/vsl_sb3.py
  COPYONLY)

if(VSL_BUILD_TESTS)
  # The pytest suite (tests/python), against the module just built and the `vsl` binary.
  add_test(NAME python_tests
           COMMAND ${Python3_EXECUTABLE} -m pytest ${CMAKE_SOURCE_DIR}/tests/python -q
                   -p no:cacheprovider)
  set_tests_properties(python_tests PROPERTIES TIMEOUT 300
    ENVIRONMENT "${VSL_TEST_BLAS_ENV};PYTHONPATH=${CMAKE_BINARY_DIR}/python;VSL_SOURCE_DIR=${CMAKE_SOURCE_DIR};VSL_BINARY=$<TARGET_FILE:vsl>")
endif()

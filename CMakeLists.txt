cmake_minimum_required(VERSION 3.18)
project(vsl VERSION 0.1.0 LANGUAGES CXX)

# vsl: Lagrangian variable speed limits with automated vehicles.
# Layout and dependency direction: ../shared/DESIGN.md section 2.
#   tools -> agents -> envs -> src/{io,design,model}
#   tools -> src/planner -> src/design -> src/model
# Only src/planner, agents and tools see LibTorch.

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(VSL_NATIVE "Tune for the build machine (-march=native)" ON)
option(VSL_BUILD_TESTS "Build the GoogleTest suite" ON)

set(VSL_WARNINGS -Wall -Wextra)
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")
if(VSL_NATIVE)
  add_compile_options($<$<COMPILE_LANGUAGE:CXX>:-march=native>)
endif()

find_package(TBB REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(HDF5 REQUIRED COMPONENTS CXX)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(TOMLPP REQUIRED IMPORTED_TARGET tomlplusplus)
pkg_check_modules(PLPLOT REQUIRED IMPORTED_TARGET plplot)  # PNG figures (pngcairo driver)
find_package(Torch REQUIRED)
find_package(Threads REQUIRED)

# One static library per directory of DESIGN.md section 2; every .cc in it belongs to it.
function(vsl_library name dir)
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/${dir}/*.cc)
  add_library(${name} STATIC ${srcs} ${CMAKE_SOURCE_DIR}/cmake/empty.cc)
  target_include_directories(${name} PUBLIC ${CMAKE_SOURCE_DIR})
  target_compile_options(${name} PRIVATE ${VSL_WARNINGS})
endfunction()

vsl_library(vsl_model src/model)
target_link_libraries(vsl_model PUBLIC TBB::tbb)

vsl_library(vsl_design src/design)
target_link_libraries(vsl_design PUBLIC vsl_model)

vsl_library(vsl_io src/io)
target_link_libraries(vsl_io PUBLIC vsl_model vsl_design PkgConfig::TOMLPP nlohmann_json::nlohmann_json
  ${HDF5_CXX_LIBRARIES} ${HDF5_LIBRARIES} PkgConfig::PLPLOT)
target_include_directories(vsl_io SYSTEM PUBLIC ${HDF5_INCLUDE_DIRS})
target_compile_definitions(vsl_io PUBLIC VSL_VERSION="${PROJECT_VERSION}")

vsl_library(vsl_envs envs)
target_link_libraries(vsl_envs PUBLIC vsl_model vsl_design vsl_io TBB::tbb)

vsl_library(vsl_planner src/planner)
target_link_libraries(vsl_planner PUBLIC vsl_design vsl_io "${TORCH_LIBRARIES}")

vsl_library(vsl_agents agents)
target_link_libraries(vsl_agents PUBLIC vsl_envs vsl_io "${TORCH_LIBRARIES}")

file(GLOB VSL_TOOL_SRCS CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tools/*.cc)
add_executable(vsl ${VSL_TOOL_SRCS})
target_compile_options(vsl PRIVATE ${VSL_WARNINGS})
target_compile_definitions(vsl PRIVATE VSL_VERSION="${PROJECT_VERSION}")
target_link_libraries(vsl PRIVATE vsl_agents vsl_planner vsl_envs vsl_io CLI11::CLI11 Threads::Threads)

if(VSL_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  # One test binary per module, mirroring the tree: tests/<dir>/*_test.cc.
  function(vsl_tests name dir)
    file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tests/${dir}/*.cc)
    if(srcs)
      add_executable(${name} ${srcs})
      target_compile_options(${name} PRIVATE ${VSL_WARNINGS})
      target_link_libraries(${name} PRIVATE ${ARGN} GTest::gtest GTest::gtest_main GTest::gmock)
      target_compile_definitions(${name} PRIVATE VSL_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
        VSL_BINARY="${CMAKE_BINARY_DIR}/vsl")
      gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
    endif()
  endfunction()
  vsl_tests(model_tests model vsl_model)
  vsl_tests(design_tests design vsl_design)
  vsl_tests(io_tests io vsl_io)
  vsl_tests(envs_tests envs vsl_envs)
  vsl_tests(planner_tests planner vsl_planner vsl_agents)
  vsl_tests(agents_tests agents vsl_agents)
  # End-to-end tests run the built binary (exit codes, no half-written outputs).
  vsl_tests(tools_tests tools vsl_io)
  if(TARGET tools_tests)
    add_dependencies(tools_tests vsl)
  endif()
endif()

# Google Benchmark micro-benchmarks (not part of the test suite).
find_package(benchmark QUIET)
if(benchmark_FOUND)
  file(GLOB VSL_BENCH_SRCS CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/bench/*.cc)
  if(VSL_BENCH_SRCS)
    add_executable(vsl_microbench ${VSL_BENCH_SRCS})
    target_link_libraries(vsl_microbench PRIVATE vsl_envs vsl_planner benchmark::benchmark)
  endif()
endif()

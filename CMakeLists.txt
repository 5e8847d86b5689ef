cmake_minimum_required(VERSION 3.18)
project(vsl VERSION 0.1.0 LANGUAGES CXX)

# vsl: Lagrangian variable speed limits with automated vehicles.
# Layout and dependency direction: ../shared/DESIGN.md section 2 (README "Layout").
#   tools -> agents -> envs -> src/control -> src/design -> src/model
#   tools -> src/planner -> src/control;  tools -> src/closed_loop -> src/{control,microsim}
#   src/io and src/tse below the control floor; src/util (errors, random, atomic files) under
#   all of them; nothing imports upward.
# Only src/planner, agents and tools see LibTorch; -DVSL_TORCH=OFF builds everything else.

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

# Portable by default: a binary built here runs on any x86-64 CPU it is copied to, and the
# solver's hot loops pick an AVX2 or AVX-512 path at start-up (src/model/isa.h). Native
# tuning (-march=native, one path) is opt-in; README "Portable and fast" has the ratios.
option(VSL_NATIVE "Tune for the build machine (-march=native; not portable)" OFF)
# OFF: only the torch-free libraries and their tests (model, design, io, mpc, tse, envs,
# microsim; no vsl binary). The CI sanitizer job (scripts/test.sh --sanitize-core) uses it.
option(VSL_TORCH "Build the LibTorch parts (src/planner, agents, tools, the vsl binary)" ON)
option(VSL_WERROR "Treat compiler warnings as errors (CI: .ci/run)" OFF)
# ASan + UBSan build of everything (scripts/test.sh --sanitize uses it in build-sanitize/).
option(VSL_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(VSL_FUZZ "Build the libFuzzer targets of tests/fuzz (clang; scripts/fuzz.sh)" OFF)
option(VSL_BUILD_TESTS "Build the GoogleTest suite" ON)

set(VSL_WARNINGS -Wall -Wextra)
if(VSL_WERROR)
  list(APPEND VSL_WARNINGS -Werror)
endif()
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")
# The same numbers on every CPU: GCC fuses a * b + c into one FMA (one rounding instead of
# two) wherever the target has FMA, so an AVX2 path or a -march=native build would round
# differently from the baseline path. With contraction off every path and build does the
# same IEEE operations (tests/model/step_kernels_test.cc, tests/tools/isa_cli_test.cc).
add_compile_options($<$<COMPILE_LANGUAGE:CXX>:-ffp-contract=off>)
if(VSL_NATIVE)
  add_compile_options($<$<COMPILE_LANGUAGE:CXX>:-march=native>)
  add_compile_definitions(VSL_NATIVE_BUILD)
endif()
if(VSL_SANITIZE)
  # Halt on the first UB report so a test fails instead of printing and going on.
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(VSL_FUZZ)
  # Coverage instrumentation for every library the fuzz targets link (clang only).
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(TBB REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(HDF5 REQUIRED COMPONENTS CXX)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(TOMLPP REQUIRED IMPORTED_TARGET tomlplusplus)
pkg_check_modules(PLPLOT REQUIRED IMPORTED_TARGET plplot)  # PNG figures (pngcairo driver)
if(VSL_TORCH)
  find_package(Torch REQUIRED)
  # Distributed training (agents/communicator.cc) includes LibTorch's c10d headers, which
  # include Gloo's (libgloo-dev; libtorch_cpu has Gloo built in and TORCH_LIBRARIES defines
  # USE_C10D_GLOO).
  find_path(GLOO_INCLUDE_DIR gloo/algorithm.h REQUIRED)
endif()
find_package(Threads REQUIRED)
find_package(ZLIB REQUIRED)  # CRC-32 / inflate of policy archives (src/planner/policy_archive.h)

# The Python module `import vsl` (python/, issue 30): a pybind11 module over the libraries.
# On by default when pybind11 and the Python headers are found. Debian's interpreter is the
# default (its python3-numpy and python3-torch match the LibTorch linked here), not whatever
# python3 comes first on PATH; -DPython3_EXECUTABLE=... picks another one.
if(VSL_TORCH)
  if(EXISTS /usr/bin/python3)
    set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Python of the vsl module")
  endif()
  find_package(Python3 QUIET COMPONENTS Interpreter Development.Module)
  if(Python3_FOUND)
    find_package(pybind11 CONFIG QUIET)
  endif()
endif()
# Not under the sanitizers: an instrumented module cannot load into an uninstrumented python.
if(VSL_SANITIZE OR VSL_FUZZ)
  set(VSL_PYTHON_DEFAULT OFF)
elseif(VSL_TORCH AND Python3_FOUND AND pybind11_FOUND)
  set(VSL_PYTHON_DEFAULT ON)
else()
  set(VSL_PYTHON_DEFAULT OFF)
  message(STATUS "vsl: the Python module is off (needs VSL_TORCH, pybind11-dev, python3-dev)")
endif()
option(VSL_PYTHON "Build the Python module (python/, build/python/vsl*.so)" ${VSL_PYTHON_DEFAULT})
if(VSL_PYTHON AND NOT (VSL_TORCH AND Python3_FOUND AND pybind11_FOUND))
  message(FATAL_ERROR "VSL_PYTHON=ON needs VSL_TORCH=ON, pybind11-dev and python3-dev")
endif()

set(VSL_LIBRARY_FOR_PYTHON ${VSL_PYTHON})

# One static library per directory of DESIGN.md section 2; every .cc in it belongs to it.
function(vsl_library name dir)
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/${dir}/*.cc)
  add_library(${name} STATIC ${srcs} ${CMAKE_SOURCE_DIR}/cmake/empty.cc)
  target_include_directories(${name} PUBLIC ${CMAKE_SOURCE_DIR})
  target_compile_options(${name} PRIVATE ${VSL_WARNINGS})
  # The Python module (python/) links these libraries into a shared object: position-
  # independent code. No semantic interposition: a library's own calls still inline and
  # bind directly, as in the executables (the module and `vsl` run the same code).
  if(VSL_LIBRARY_FOR_PYTHON)
    set_target_properties(${name} PROPERTIES POSITION_INDEPENDENT_CODE ON)
    target_compile_options(${name} PRIVATE -fno-semantic-interposition)
  endif()
endfunction()

# The BLAS vsl owns (issue 29; src/util/blas.h, docs/performance.md "Which BLAS"): Debian's
# serial OpenBLAS, linked explicitly into every binary (no --as-needed: the executables call
# no BLAS themselves, LibTorch and Ipopt do), so that its sgemm_ comes before the
# libblas.so.3 that LibTorch and Ipopt name, whatever that alternative points to. Its kernel
# is pinned to Prescott (SSE3, on every x86-64 CPU): `vsl` re-executes itself with
# OPENBLAS_CORETYPE set, ctest sets it for the tests. -DVSL_OWN_BLAS=OFF links only what
# LibTorch names (the machine's libblas.so.3: other bits than the shipped checkpoints).
option(VSL_OWN_BLAS "Link the serial OpenBLAS explicitly and pin its kernel" ON)
set(VSL_OPENBLAS_CORETYPE "")
set(VSL_OPENBLAS_LIBRARY "")
add_library(vsl_blas INTERFACE)
if(VSL_OWN_BLAS)
  find_file(VSL_OPENBLAS_LIBRARY_FILE libopenblas.so.0
    PATHS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/openblas-serial NO_DEFAULT_PATH)
  if(NOT VSL_OPENBLAS_LIBRARY_FILE)
    message(FATAL_ERROR "vsl: the serial OpenBLAS is missing (/usr/lib/"
      "${CMAKE_LIBRARY_ARCHITECTURE}/openblas-serial/libopenblas.so.0): install Debian's "
      "libopenblas0-serial (scripts/setup.sh does), or configure with -DVSL_OWN_BLAS=OFF")
  endif()
  set(VSL_OPENBLAS_LIBRARY ${VSL_OPENBLAS_LIBRARY_FILE})
  if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
    set(VSL_OPENBLAS_CORETYPE Prescott)
  endif()
  target_link_libraries(vsl_blas INTERFACE
    "-Wl,--push-state,--no-as-needed" ${VSL_OPENBLAS_LIBRARY} "-Wl,--pop-state")
  get_filename_component(VSL_OPENBLAS_DIR ${VSL_OPENBLAS_LIBRARY} DIRECTORY)
  # The soname libopenblas.so.0 is found in the serial directory first, not through the
  # libopenblas.so.0 alternative (which may be the pthreads or OpenMP build).
  set(CMAKE_BUILD_RPATH ${VSL_OPENBLAS_DIR})
  set(CMAKE_INSTALL_RPATH ${VSL_OPENBLAS_DIR})
  message(STATUS "vsl: BLAS ${VSL_OPENBLAS_LIBRARY}, kernel '${VSL_OPENBLAS_CORETYPE}'")
else()
  message(STATUS "vsl: VSL_OWN_BLAS=OFF: LibTorch's libblas.so.3, whatever it points to")
endif()
# What the tests' processes get before any library loads (the vsl binary pins itself).
if(VSL_OPENBLAS_CORETYPE)
  set(VSL_TEST_BLAS_ENV "OPENBLAS_CORETYPE=${VSL_OPENBLAS_CORETYPE}")
else()
  set(VSL_TEST_BLAS_ENV "OPENBLAS_NUM_THREADS=1")
endif()

# The utility floor (src/util): errors, random draws, atomic output files, the BLAS check;
# below everything.
vsl_library(vsl_util src/util)
target_link_libraries(vsl_util PUBLIC vsl_blas ${CMAKE_DL_LIBS})
set_source_files_properties(${CMAKE_SOURCE_DIR}/src/util/blas.cc PROPERTIES COMPILE_DEFINITIONS
  "VSL_OPENBLAS_LIBRARY=\"${VSL_OPENBLAS_LIBRARY}\";VSL_OPENBLAS_CORETYPE=\"${VSL_OPENBLAS_CORETYPE}\"")

vsl_library(vsl_model src/model)
# The kernels' square roots (shock states) vectorize only without errno: sqrt of a
# negative number would set it. The results are the same IEEE square roots either way.
set_source_files_properties(${CMAKE_SOURCE_DIR}/src/model/step_kernels.cc PROPERTIES
  COMPILE_OPTIONS -fno-math-errno)
target_link_libraries(vsl_model PUBLIC vsl_util TBB::tbb)

vsl_library(vsl_design src/design)
target_link_libraries(vsl_design PUBLIC vsl_model)

vsl_library(vsl_io src/io)
target_link_libraries(vsl_io PUBLIC vsl_util vsl_model PkgConfig::TOMLPP nlohmann_json::nlohmann_json
  ${HDF5_CXX_LIBRARIES} ${HDF5_LIBRARIES} PkgConfig::PLPLOT)
target_include_directories(vsl_io SYSTEM PUBLIC ${HDF5_INCLUDE_DIRS})
target_compile_definitions(vsl_io PUBLIC VSL_VERSION="${PROJECT_VERSION}")

# TSE prediction without LibTorch (src/tse: dataset, frontier tracking, speed filling,
# predictor interfaces); envs and the planner use it, the Transformer lives in agents/.
vsl_library(vsl_tse src/tse)
target_link_libraries(vsl_tse PUBLIC vsl_model vsl_design vsl_io)

# The control layer (src/control, no LibTorch): the target-speed pipeline every planner
# caller shares (fusion, smoothing, bottleneck sites, buffer design or the Ipopt MPC), the
# BufferPolicy interface and the controller registry.
pkg_check_modules(IPOPT REQUIRED IMPORTED_TARGET ipopt)
vsl_library(vsl_control src/control)
target_link_libraries(vsl_control PUBLIC vsl_design vsl_io PRIVATE PkgConfig::IPOPT)

vsl_library(vsl_envs envs)
target_link_libraries(vsl_envs PUBLIC vsl_model vsl_design vsl_io vsl_control vsl_tse TBB::tbb)

if(VSL_TORCH)
  vsl_library(vsl_planner src/planner)
  target_link_libraries(vsl_planner PUBLIC vsl_control vsl_design vsl_io vsl_tse "${TORCH_LIBRARIES}" ZLIB::ZLIB)

  set(VSL_LIBRARY_FOR_PYTHON OFF)  # agents is not in the module: code as without it
  vsl_library(vsl_agents agents)
  # The TSE trainer family (agents/tse/: model, options, trainer, checkpoint, export).
  file(GLOB VSL_AGENTS_TSE_SRCS CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/agents/tse/*.cc)
  target_sources(vsl_agents PRIVATE ${VSL_AGENTS_TSE_SRCS})
  set(VSL_LIBRARY_FOR_PYTHON ${VSL_PYTHON})
  target_link_libraries(vsl_agents PUBLIC vsl_envs vsl_io "${TORCH_LIBRARIES}")
endif()

# The SUMO microsimulation (src/microsim): libsumo, SUMO's C++ library (Debian package
# sumo: /usr/include/libsumo, libsumocpp.so). No LibTorch; tools/ wires it to the planner.
find_library(LIBSUMO_LIBRARY NAMES sumocpp REQUIRED)
find_path(LIBSUMO_INCLUDE_DIR libsumo/libsumo.h REQUIRED)
vsl_library(vsl_microsim src/microsim)
target_include_directories(vsl_microsim SYSTEM PUBLIC ${LIBSUMO_INCLUDE_DIR})
target_link_libraries(vsl_microsim PUBLIC vsl_model vsl_io ${LIBSUMO_LIBRARY})

# The microsimulation's closed loop (src/closed_loop): SUMO with the control layer in the
# loop, and the process pool of multi-run experiments. No LibTorch.
vsl_library(vsl_closed_loop src/closed_loop)
target_link_libraries(vsl_closed_loop PUBLIC vsl_microsim vsl_control)

if(VSL_TORCH)
  file(GLOB VSL_TOOL_SRCS CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tools/*.cc)
  add_executable(vsl ${VSL_TOOL_SRCS})
  target_compile_options(vsl PRIVATE ${VSL_WARNINGS})
  target_compile_definitions(vsl PRIVATE VSL_VERSION="${PROJECT_VERSION}")
  target_link_libraries(vsl PRIVATE vsl_agents vsl_planner vsl_envs vsl_io CLI11::CLI11 Threads::Threads)
  target_link_libraries(vsl PRIVATE vsl_closed_loop vsl_microsim)
endif()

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
      gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600
        ENVIRONMENT ${VSL_TEST_BLAS_ENV})
    endif()
  endfunction()
  # Torch-free tests: also built and run under ASan + UBSan by the CI sanitizer job
  # (-DVSL_TORCH=OFF; scripts/test.sh --sanitize-core). A new torch-free module adds its
  # line here; one that needs LibTorch goes in the if(VSL_TORCH) block below.
  vsl_tests(util_tests util vsl_util)
  vsl_tests(model_tests model vsl_model)
  vsl_tests(design_tests design vsl_design)
  vsl_tests(tse_tests tse vsl_tse)
  vsl_tests(io_tests io vsl_io)
  vsl_tests(control_tests control vsl_control)
  vsl_tests(envs_tests envs vsl_envs)
  vsl_tests(microsim_tests microsim vsl_microsim)
  vsl_tests(closed_loop_tests closed_loop vsl_closed_loop)
endif()
if(VSL_BUILD_TESTS AND VSL_TORCH)
  vsl_tests(planner_tests planner vsl_planner vsl_agents)
  vsl_tests(agents_tests agents vsl_agents)
  file(GLOB VSL_AGENTS_TSE_TEST_SRCS CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tests/agents/tse/*.cc)
  target_sources(agents_tests PRIVATE ${VSL_AGENTS_TSE_TEST_SRCS})
  # One rank of a distributed toy run: the multi-process tests of tests/agents start it.
  add_executable(agents_dist_worker ${CMAKE_SOURCE_DIR}/tests/agents/worker/dist_worker.cc)
  target_link_libraries(agents_dist_worker PRIVATE vsl_agents)
  add_dependencies(agents_tests agents_dist_worker)
  target_compile_definitions(agents_tests PRIVATE
    VSL_DIST_WORKER="$<TARGET_FILE:agents_dist_worker>")
  # End-to-end tests run the built binary (exit codes, no half-written outputs).
  vsl_tests(tools_tests tools vsl_io vsl_envs)
  if(TARGET tools_tests)
    add_dependencies(tools_tests vsl)
  endif()
  # The fuzz targets' seed corpora and regression inputs, replayed in the normal suite
  # (scripts/fuzz.sh runs the targets themselves under libFuzzer).
  vsl_tests(fuzz_tests fuzz vsl_planner vsl_envs)
  # The planner service soak (scripts/soak_planner.py; the README's figures are its
  # 10,000-update run): a shorter run of the same checks.
  find_program(VSL_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
  if(VSL_PYTHON3)
    add_test(NAME PlannerServiceSoak
             COMMAND ${VSL_PYTHON3} ${CMAKE_SOURCE_DIR}/scripts/soak_planner.py 1000
                     --vsl $<TARGET_FILE:vsl> --timeout-s 300)
    set_tests_properties(PlannerServiceSoak PROPERTIES TIMEOUT 400 PASS_REGULAR_EXPRESSION "soak_ok=1")
  endif()
  # Every command of the README runs as written (scripts/check_readme.sh; the long ones are
  # checked with --help; docs/testing.md), and the check fails naming the README line.
  find_program(VSL_BASH bash)
  if(VSL_BASH)
    add_test(NAME ReadmeCommands
             COMMAND ${VSL_BASH} ${CMAKE_SOURCE_DIR}/scripts/check_readme.sh
                     ${CMAKE_SOURCE_DIR}/README.md)
    set_tests_properties(ReadmeCommands PROPERTIES ENVIRONMENT "VSL_BIN=$<TARGET_FILE:vsl>"
                         TIMEOUT 900 PASS_REGULAR_EXPRESSION "README.md: [0-9]+ commands ran")
    add_test(NAME ReadmeCheckCatchesAFailure
             COMMAND ${VSL_BASH} ${CMAKE_SOURCE_DIR}/scripts/check_readme.sh
                     ${CMAKE_SOURCE_DIR}/tests/tools/data/readme_bad.md)
    set_tests_properties(ReadmeCheckCatchesAFailure PROPERTIES
                         ENVIRONMENT "VSL_BIN=$<TARGET_FILE:vsl>" TIMEOUT 120
                         PASS_REGULAR_EXPRESSION "FAILED at [^ ]*readme_bad.md:5 \\(exit 2\\)")
  endif()
endif()

if(VSL_PYTHON)
  add_subdirectory(python)
endif()

# libFuzzer targets (clang only): cmake -DCMAKE_CXX_COMPILER=clang++ -DVSL_FUZZ=ON; see
# scripts/fuzz.sh. One binary per target, every library instrumented for coverage.
if(VSL_FUZZ AND VSL_TORCH)
  foreach(t config:config_fuzzer tse:csv_fuzzer pings:csv_fuzzer policy:policy_fuzzer)
    string(REPLACE ":" ";" parts ${t})
    list(GET parts 0 name)
    list(GET parts 1 src)
    string(TOUPPER ${name} upper)
    add_executable(fuzz_${name} ${CMAKE_SOURCE_DIR}/tests/fuzz/${src}.cc)
    target_compile_definitions(fuzz_${name} PRIVATE VSL_LIBFUZZER_TARGET_${upper}
      VSL_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
    target_compile_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
    target_link_libraries(fuzz_${name} PRIVATE vsl_planner vsl_envs)
  endforeach()
endif()

# Google Benchmark micro-benchmarks (not part of the test suite).
find_package(benchmark QUIET)
if(benchmark_FOUND AND VSL_TORCH)
  file(GLOB VSL_BENCH_SRCS CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/bench/*.cc)
  if(VSL_BENCH_SRCS)
    add_executable(vsl_microbench ${VSL_BENCH_SRCS})
    target_link_libraries(vsl_microbench PRIVATE vsl_envs vsl_planner benchmark::benchmark)
  endif()
endif()

# Catch2 v2 test executables, one per library, run through CTest. A test whose
# outside fixture or display is missing exits with 77 (tests/support/test_paths.h),
# which CTest reports as skipped, with the reason in its output.
add_library(boldcast_test_support STATIC support/catch_main.cpp support/md5.cpp support/test_paths.cpp support/run_command.cpp)
target_include_directories(boldcast_test_support PUBLIC support)
target_link_libraries(boldcast_test_support PUBLIC Catch2::Catch2 boldcast_formats)
# Under emscripten every test executable is a node program (CTest's emulator, from the
# toolchain file, is node, and catch_discover_tests lists the cases through it too).
if(TARGET boldcast_web_node)
  target_link_libraries(boldcast_test_support PUBLIC boldcast_web_node)
endif()
target_compile_definitions(boldcast_test_support PUBLIC
  BOLDCAST_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  BOLDCAST_MRICRON_DIR="/usr/share/mricron")
set(skip_code 77)
# The single-threaded wasm build (emscripten without -pthread, BOLDCAST_PARALLEL=serial)
# cannot start a std::thread at all: the test cases that start their own are left out of
# discovery and registered instead as skipped, with the reason (executable|test case).
set(boldcast_threaded_cases
  "formats_tests|bcv reader: first use from several threads at once"
  "player_tests|sequence: concurrent writers of one folder and one file all succeed")
set(boldcast_no_threads OFF)
if(EMSCRIPTEN AND BOLDCAST_PARALLEL STREQUAL "serial")
  set(boldcast_no_threads ON)
endif()
# catch_discover_tests with the skip code among the properties (every call here ends in PROPERTIES ...).
function(boldcast_discover_tests target)
  set(spec "")
  if(boldcast_no_threads)
    cmake_parse_arguments(arg "" "TEST_PREFIX" "" ${ARGN})
    foreach(entry IN LISTS boldcast_threaded_cases)
      string(REPLACE "|" ";" entry "${entry}")
      list(GET entry 0 exe)
      list(GET entry 1 name)
      if(exe STREQUAL target)
        list(APPEND spec "~\"${name}\"")
        add_test(NAME "${arg_TEST_PREFIX}${name}"
                 COMMAND ${CMAKE_CROSSCOMPILING_EMULATOR} -e
                         "console.log('skipped: it starts threads, and this wasm build has none (BOLDCAST_PARALLEL=serial)'); process.exit(${skip_code})")
        set_tests_properties("${arg_TEST_PREFIX}${name}" PROPERTIES SKIP_RETURN_CODE ${skip_code})
      endif()
    endforeach()
  endif()
  if(spec)
    catch_discover_tests(${target} TEST_SPEC ${spec} ${ARGN} SKIP_RETURN_CODE ${skip_code})
  else()
    catch_discover_tests(${target} ${ARGN} SKIP_RETURN_CODE ${skip_code})
  endif()
endfunction()

# The GL tests (and the player's) run under a virtual X server when xvfb-run is
# installed; without it on the display the tests find, and skipped when there is none.
find_program(XVFB_RUN xvfb-run)
if(XVFB_RUN)
  set(gl_emulator "${XVFB_RUN};-a")
else()
  set(gl_emulator "")
  message(STATUS "xvfb-run not found: the GL tests use DISPLAY at test time, and skip without one")
endif()

file(GLOB formats_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/formats/*.cpp)
add_executable(formats_tests ${formats_test_sources})
target_link_libraries(formats_tests PRIVATE boldcast_test_support)
boldcast_warnings(formats_tests)
# One CTest entry per Catch2 test case so failures are reported by name.
include(Catch)
boldcast_discover_tests(formats_tests TEST_PREFIX "formats/" PROPERTIES TIMEOUT 600)

if(TARGET boldcast)
  file(GLOB cli_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.cpp)
  if(cli_test_sources)
    add_executable(cli_tests ${cli_test_sources})
    target_link_libraries(cli_tests PRIVATE boldcast_test_support boldcast_vdb boldcast_player_core OpenImageIO::OpenImageIO)
    target_compile_definitions(cli_tests PRIVATE BOLDCAST_EXE="$<TARGET_FILE:boldcast>")
    add_dependencies(cli_tests boldcast)
    boldcast_warnings(cli_tests)
    boldcast_discover_tests(cli_tests TEST_PREFIX "cli/" TEST_SPEC "~[player-cli]" PROPERTIES TIMEOUT 600)
    # boldcast-player --offscreen, under a virtual X server as player_gl (the second
    # discovery sees the emulator set here).
    if(TARGET boldcast-player)
      target_compile_definitions(cli_tests PRIVATE BOLDCAST_PLAYER_EXE="$<TARGET_FILE:boldcast-player>")
      add_dependencies(cli_tests boldcast-player)
      set_target_properties(cli_tests PROPERTIES CROSSCOMPILING_EMULATOR "${gl_emulator}")
      boldcast_discover_tests(cli_tests TEST_PREFIX "cli/" TEST_SPEC "[player-cli]" PROPERTIES TIMEOUT 600 RESOURCE_LOCK xvfb)
    endif()
  endif()
endif()

# Agreement with nibabel on real files (the reference reader users compare us to).
find_program(SYSTEM_PYTHON3 NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(TARGET boldcast AND SYSTEM_PYTHON3 AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/nibabel_agreement.py)
  # The NIfTI fixtures come from BOLDCAST_FIXTURES at test time (the script skips without them).
  add_test(NAME nibabel/info_agrees
           COMMAND ${SYSTEM_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/nibabel_agreement.py $<TARGET_FILE:boldcast>
                   /usr/share/mricron/templates)
  set_tests_properties(nibabel/info_agrees PROPERTIES SKIP_RETURN_CODE ${skip_code})
endif()

# OpenVDB I/O (not in the BOLDCAST_CORE_ONLY build).
if(TARGET boldcast_vdb)
  file(GLOB vdb_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/vdb/*.cpp)
  add_executable(vdb_tests ${vdb_test_sources})
  target_link_libraries(vdb_tests PRIVATE boldcast_test_support boldcast_vdb)
  target_compile_definitions(vdb_tests PRIVATE BOLDCAST_VDB_PRINT="/usr/bin/vdb_print")
  boldcast_warnings(vdb_tests)
  boldcast_discover_tests(vdb_tests TEST_PREFIX "vdb/" PROPERTIES TIMEOUT 600)
endif()

if(TARGET boldcast_preprocess)
  file(GLOB preprocess_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/preprocess/*.cpp)
  if(preprocess_test_sources)
    add_executable(preprocess_tests ${preprocess_test_sources})
    target_link_libraries(preprocess_tests PRIVATE boldcast_test_support boldcast_preprocess glm::glm)
    if(TARGET boldcast)
      target_compile_definitions(preprocess_tests PRIVATE BOLDCAST_EXE="$<TARGET_FILE:boldcast>")
      add_dependencies(preprocess_tests boldcast)
    endif()
    boldcast_warnings(preprocess_tests)
    boldcast_discover_tests(preprocess_tests TEST_PREFIX "preprocess/" PROPERTIES TIMEOUT 900)
  endif()
endif()

# The BIDS App and its reports (boldcast bids), with the executable for end-to-end runs.
if(TARGET boldcast_cohort)
  file(GLOB cohort_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cohort/*.cpp)
  if(cohort_test_sources)
    add_executable(cohort_tests ${cohort_test_sources})
    target_link_libraries(cohort_tests PRIVATE boldcast_test_support boldcast_cohort boldcast_preprocess boldcast_player_core)
    if(TARGET boldcast)
      target_compile_definitions(cohort_tests PRIVATE BOLDCAST_EXE="$<TARGET_FILE:boldcast>")
      add_dependencies(cohort_tests boldcast)
    endif()
    boldcast_warnings(cohort_tests)
    boldcast_discover_tests(cohort_tests TEST_PREFIX "cohort/" PROPERTIES TIMEOUT 900)
  endif()
  # workflow/Snakefile on a simulated cohort: locally at --cores 2, and through the Slurm profile.
  if(TARGET boldcast)
    add_test(NAME cohort/snakemake_workflow
             COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cohort/workflow_test.sh $<TARGET_FILE:boldcast> ${PROJECT_SOURCE_DIR}
                     ${CMAKE_CURRENT_BINARY_DIR}/cohort-workflow)
    set_tests_properties(cohort/snakemake_workflow PROPERTIES SKIP_RETURN_CODE ${skip_code} TIMEOUT 900)
  endif()
endif()

if(TARGET boldcast_player_core)
  file(GLOB player_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/player/*.cpp)
  if(NOT TARGET boldcast_preprocess)
    # BOLDCAST_CORE_ONLY: the golden images need prep's pipeline and OpenImageIO, the
    # annotations' drawing OpenImageIO.
    list(FILTER player_test_sources EXCLUDE REGEX "/test_golden\\.cpp$")
    list(FILTER player_test_sources EXCLUDE REGEX "/test_annotation_image\\.cpp$")
  endif()
  if(player_test_sources)
    add_executable(player_tests ${player_test_sources})
    target_link_libraries(player_tests PRIVATE boldcast_test_support boldcast_player_core)
    if(TARGET boldcast_preprocess)
      target_link_libraries(player_tests PRIVATE boldcast_preprocess boldcast_image_io OpenImageIO::OpenImageIO)
    endif()
    # The renderer's internal samplers, pinned to their scalar forms.
    target_include_directories(player_tests PRIVATE ${PROJECT_SOURCE_DIR}/player/src)
    # Eight-lane vectors in the sampler tests are inlined, never passed (see player/).
    target_compile_options(player_tests PRIVATE $<$<CXX_COMPILER_ID:GNU>:-Wno-psabi>)
    boldcast_warnings(player_tests)
    boldcast_discover_tests(player_tests TEST_PREFIX "player/" PROPERTIES TIMEOUT 900)
    # The baseline (SSE2/NEON, four samples per step) loop too, where the CPU would pick
    # the x86-64-v3 one: the same closed forms, skip identity and golden images.
    add_test(NAME player/baseline_loop COMMAND player_tests "[render],[golden]")
    set_tests_properties(player/baseline_loop PROPERTIES ENVIRONMENT BOLDCAST_CPU_BASELINE=1 TIMEOUT 900 SKIP_RETURN_CODE ${skip_code})
  endif()
endif()

# The interactive player's state and key bindings, without a display.
if(TARGET boldcast_player_state)
  file(GLOB player_app_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/player_app/*.cpp)
  add_executable(player_app_tests ${player_app_test_sources})
  target_link_libraries(player_app_tests PRIVATE boldcast_test_support boldcast_player_state)
  target_include_directories(player_app_tests PRIVATE ${PROJECT_SOURCE_DIR}/player/src)
  boldcast_warnings(player_app_tests)
  boldcast_discover_tests(player_app_tests TEST_PREFIX "player_app/" PROPERTIES TIMEOUT 600)
endif()

# The GL backend, on Mesa llvmpipe under a virtual X server (xvfb-run), against the CPU
# renderer. One at a time: parallel xvfb-run -a can race for a display number.
# The desktop GL renderer in a GLFW window (the WebGL2 build is tested in a browser: tests/web).
if(TARGET boldcast_player_gl AND TARGET boldcast_preprocess)
  file(GLOB player_gl_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/player_gl/*.cpp)
  add_executable(player_gl_tests ${player_gl_test_sources})
  target_link_libraries(player_gl_tests PRIVATE boldcast_test_support boldcast_player_gl boldcast_preprocess glfw)
  target_include_directories(player_gl_tests PRIVATE ${PROJECT_SOURCE_DIR}/player/src)
  set_target_properties(player_gl_tests PROPERTIES CROSSCOMPILING_EMULATOR "${gl_emulator}")
  boldcast_warnings(player_gl_tests)
  boldcast_discover_tests(player_gl_tests TEST_PREFIX "player_gl/" PROPERTIES TIMEOUT 900 RESOURCE_LOCK xvfb)
endif()

# `boldcast bench`'s report writers (its suite runs end to end in cli/).
if(TARGET boldcast_bench)
  file(GLOB bench_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench/*.cpp)
  add_executable(bench_tests ${bench_test_sources})
  target_link_libraries(bench_tests PRIVATE boldcast_test_support boldcast_bench OpenImageIO::OpenImageIO)
  target_include_directories(bench_tests PRIVATE ${PROJECT_SOURCE_DIR}/bench/src)
  boldcast_warnings(bench_tests)
  boldcast_discover_tests(bench_tests TEST_PREFIX "bench/" PROPERTIES TIMEOUT 600)
endif()

# The install tree and its CMake package, used by a program outside the tree.
if(TARGET boldcast)
  add_test(NAME install/find_package_consumer
           COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
                   -DSCRATCH=${CMAKE_CURRENT_BINARY_DIR}/install-consumer -DNIFTI=/usr/share/mricron/templates/ch2.nii.gz
                   -DVERSION=${PROJECT_VERSION} -P ${CMAKE_CURRENT_SOURCE_DIR}/install/install_consumer.cmake)
  set_tests_properties(install/find_package_consumer PROPERTIES TIMEOUT 600)
endif()

# bids-validator on the datasets `boldcast simulate --bids` writes (tests/bids: its npm package).
if(TARGET boldcast)
  add_test(NAME bids/simulated_datasets_validate
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/bids/validate_simulated.sh $<TARGET_FILE:boldcast> ${PROJECT_SOURCE_DIR}
                   ${CMAKE_CURRENT_BINARY_DIR}/bids-validate)
  set_tests_properties(bids/simulated_datasets_validate PROPERTIES TIMEOUT 600 SKIP_RETURN_CODE ${skip_code})
endif()

# The README's layout table against the tree.
add_test(NAME docs/layout_table_matches_tree
         COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -P ${CMAKE_CURRENT_SOURCE_DIR}/docs/layout_table.cmake)

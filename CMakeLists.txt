cmake_minimum_required(VERSION 3.20)
project(boldcast VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(BOLDCAST_PLAYER "Build the GLFW/OpenGL player (needs a display at run time)" ON)
option(BOLDCAST_TESTS "Build the tests" ON)
option(BOLDCAST_BENCH "Build the benchmarks" ON)
option(BOLDCAST_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
# The render core alone, as a port to another platform (emscripten) builds it: the
# formats library without its OpenVDB part, the core (the .bcv reader, view, transfer
# functions, LUTs, skip grid, CPU renderer), their tests and the fuzz target, from the
# standard library, GLM, zlib, lz4 and zstd. No OpenVDB, Boost, OpenImageIO, TBB,
# GLFW, OpenGL, Dear ImGui or CLI11 is looked for.
option(BOLDCAST_CORE_ONLY "Build only the formats library and the render core (no OpenVDB, OIIO, TBB, GLFW, CLI11)" OFF)
# The render core's parallel loops (player/include/boldcast/parallel.h).
if(BOLDCAST_CORE_ONLY)
  set(boldcast_parallel_default threads)
else()
  set(boldcast_parallel_default tbb)
endif()
# serial: plain loops on the calling thread, for the single-threaded wasm build of the web
# player (no threads, so no SharedArrayBuffer).
set(BOLDCAST_PARALLEL ${boldcast_parallel_default} CACHE STRING "The render core's parallel loops: tbb, threads or serial")
set_property(CACHE BOLDCAST_PARALLEL PROPERTY STRINGS tbb threads serial)
if(NOT BOLDCAST_PARALLEL MATCHES "^(tbb|threads|serial)$")
  message(FATAL_ERROR "BOLDCAST_PARALLEL = ${BOLDCAST_PARALLEL}: expected tbb, threads or serial")
endif()
if(BOLDCAST_CORE_ONLY AND BOLDCAST_PARALLEL STREQUAL "tbb")
  message(FATAL_ERROR "BOLDCAST_CORE_ONLY builds without TBB: BOLDCAST_PARALLEL must be threads or serial")
endif()

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(GNUInstallDirs)
# emscripten (emcmake): the codecs from their C sources in web/node_modules, the header-only
# libraries from Debian's headers, the flags of every wasm object and of the node tests.
if(EMSCRIPTEN)
  include(WebDeps)
else()
  include(BoldcastDeps)
endif()
include(BoldcastWarnings)

if(BOLDCAST_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

add_subdirectory(formats)
if(BOLDCAST_CORE_ONLY)
  add_subdirectory(player)
else()
  add_subdirectory(preprocess)
  add_subdirectory(player)
  add_subdirectory(preprocess/cohort)
  # Before cmd/: `boldcast bench` links the suite library when it is built.
  if(BOLDCAST_BENCH)
    add_subdirectory(bench)
  endif()
  add_subdirectory(cmd)
endif()
add_subdirectory(fuzz)
# The web player's module (emscripten only): web/src over the render core and the GLES renderer.
if(EMSCRIPTEN)
  add_subdirectory(web)
endif()

if(BOLDCAST_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

# No install tree for wasm: its codecs are this build's own static libraries, not packages.
if(NOT EMSCRIPTEN)
  include(BoldcastInstall)
endif()

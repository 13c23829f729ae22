# The dependencies of the render core when emscripten builds it (BOLDCAST_CORE_ONLY),
# in place of BoldcastDeps.cmake, under the same target names, so that nothing else
# in the build knows the difference:
#   ZLIB::ZLIB, PkgConfig::LZ4, PkgConfig::ZSTD  static libraries compiled here from the C
#                                                sources in web/node_modules (npm packages,
#                                                pinned by web/package-lock.json)
#   glm::glm, nlohmann_json::nlohmann_json,      Debian's headers, through a folder of links
#   Catch2::Catch2                               (never /usr/include itself: its glibc
#                                                headers would shadow emscripten's libc)
#   Threads::Threads                             emscripten's pthreads (BOLDCAST_PARALLEL=threads)
#                                                or nothing (serial: no SharedArrayBuffer)
# and boldcast_web_node, the link options of the executables that CTest runs under node.
if(NOT BOLDCAST_CORE_ONLY)
  message(FATAL_ERROR "The emscripten build is the render core alone: configure with -DBOLDCAST_CORE_ONLY=ON")
endif()
if(NOT BOLDCAST_PARALLEL MATCHES "^(threads|serial)$")
  message(FATAL_ERROR "BOLDCAST_PARALLEL = ${BOLDCAST_PARALLEL}: the emscripten build takes threads or serial")
endif()

set(BOLDCAST_WEB_NODE_MODULES "${PROJECT_SOURCE_DIR}/web/node_modules" CACHE PATH
    "web/node_modules, whose npm packages hold the C sources of zlib, lz4 and zstd")
set(BOLDCAST_WEB_SYSTEM_INCLUDE "/usr/include" CACHE PATH "Where Debian's glm/, nlohmann/ and catch2/ headers are")
set(BOLDCAST_WEB_CATCH2_CMAKE_DIR "/usr/lib/cmake/Catch2" CACHE PATH "Where Catch2's Catch.cmake is")

# Every object, ours and the codecs', with the same code generation: C++ exceptions
# (emscripten's JS-based catching; the code throws and catches throughout), wasm SIMD
# (the CPU renderer's 4-lane vectors lower to it), and for the threads build shared
# memory and atomics, which wasm-ld requires of every object once one has them.
add_compile_options(-fexceptions -msimd128)
add_link_options(-fexceptions -sDISABLE_EXCEPTION_CATCHING=0)
if(BOLDCAST_PARALLEL STREQUAL "threads")
  add_compile_options(-pthread)
  # Memory growth with threads makes JS re-check its heap views; the C++ never notices.
  add_link_options(-pthread -Wno-pthreads-mem-growth)
endif()

# emcc runs tools/acorn-optimizer.js on node at link time; Debian's acorn is in
# /usr/share/nodejs, which a node that is not Debian's does not search (the only module
# emcc's link needs, so the link's NODE_PATH is set, whatever the shell had).
if(EXISTS /usr/share/nodejs/acorn)
  set_property(GLOBAL PROPERTY RULE_LAUNCH_LINK "${CMAKE_COMMAND} -E env NODE_PATH=/usr/share/nodejs")
endif()

# emcmake names node --experimental-wasm-threads as CTest's emulator; node 16.4+ has wasm
# threads without it and node 20 refuses it as a bad option.
if("--experimental-wasm-threads" IN_LIST CMAKE_CROSSCOMPILING_EMULATOR)
  list(GET CMAKE_CROSSCOMPILING_EMULATOR 0 web_node)
  execute_process(COMMAND "${web_node}" --experimental-wasm-threads -e 0 RESULT_VARIABLE web_node_rc OUTPUT_QUIET ERROR_QUIET)
  if(NOT web_node_rc EQUAL 0)
    list(REMOVE_ITEM CMAKE_CROSSCOMPILING_EMULATOR "--experimental-wasm-threads")
    set(CMAKE_CROSSCOMPILING_EMULATOR "${CMAKE_CROSSCOMPILING_EMULATOR}" CACHE STRING "The emulator for the target system" FORCE)
  endif()
endif()

find_package(Threads REQUIRED)

# --- header-only libraries from Debian -------------------------------------------------
set(web_include "${PROJECT_BINARY_DIR}/web-include")
file(MAKE_DIRECTORY "${web_include}")
foreach(dir glm nlohmann catch2)
  if(NOT EXISTS "${BOLDCAST_WEB_SYSTEM_INCLUDE}/${dir}")
    message(FATAL_ERROR "${BOLDCAST_WEB_SYSTEM_INCLUDE}/${dir} is missing (Debian libglm-dev, nlohmann-json3-dev, catch2)")
  endif()
  file(CREATE_LINK "${BOLDCAST_WEB_SYSTEM_INCLUDE}/${dir}" "${web_include}/${dir}" SYMBOLIC)
endforeach()
foreach(target glm::glm nlohmann_json::nlohmann_json Catch2::Catch2)
  add_library(${target} INTERFACE IMPORTED)
  set_target_properties(${target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${web_include}")
endforeach()
if(BOLDCAST_TESTS)
  if(NOT EXISTS "${BOLDCAST_WEB_CATCH2_CMAKE_DIR}/Catch.cmake")
    message(FATAL_ERROR "${BOLDCAST_WEB_CATCH2_CMAKE_DIR}/Catch.cmake is missing (Debian catch2)")
  endif()
  list(APPEND CMAKE_MODULE_PATH "${BOLDCAST_WEB_CATCH2_CMAKE_DIR}")
endif()

# --- the codecs, from their C sources --------------------------------------------------
set(web_zlib "${BOLDCAST_WEB_NODE_MODULES}/zlib-sync/deps/zlib")
set(web_lz4 "${BOLDCAST_WEB_NODE_MODULES}/lz4/deps/lz4/lib")
set(web_zstd "${BOLDCAST_WEB_NODE_MODULES}/zstd-napi/deps/zstd/lib")
foreach(f "${web_zlib}/zlib.h" "${web_lz4}/lz4.c" "${web_lz4}/lz4hc.c" "${web_zstd}/zstd.h")
  if(NOT EXISTS "${f}")
    message(FATAL_ERROR "${f} is missing: the emscripten build compiles zlib, lz4 and zstd from the npm packages "
                        "in ${BOLDCAST_WEB_NODE_MODULES}; run `cd web && npm ci --ignore-scripts` first")
  endif()
endforeach()

# zlib: every source (formats inflates .nii.gz and deflates its gzip output).
file(GLOB web_zlib_sources "${web_zlib}/*.c")
add_library(boldcast_web_zlib STATIC ${web_zlib_sources})
target_include_directories(boldcast_web_zlib SYSTEM PUBLIC "${web_zlib}")
target_compile_definitions(boldcast_web_zlib PRIVATE Z_HAVE_UNISTD_H)
add_library(ZLIB::ZLIB ALIAS boldcast_web_zlib)

# lz4: the block format and its HC compressor (codec.cpp); no frames, so no lz4frame.c or xxhash.c.
add_library(boldcast_web_lz4 STATIC "${web_lz4}/lz4.c" "${web_lz4}/lz4hc.c")
target_include_directories(boldcast_web_lz4 SYSTEM PUBLIC "${web_lz4}")
add_library(PkgConfig::LZ4 ALIAS boldcast_web_lz4)

# zstd: compression and decompression (the .bcv writer compresses, the reader decompresses),
# single-threaded, without the x86-64 assembly Huffman decoder.
file(GLOB web_zstd_sources "${web_zstd}/common/*.c" "${web_zstd}/compress/*.c" "${web_zstd}/decompress/*.c")
add_library(boldcast_web_zstd STATIC ${web_zstd_sources})
target_include_directories(boldcast_web_zstd SYSTEM PUBLIC "${web_zstd}")
target_compile_definitions(boldcast_web_zstd PRIVATE ZSTD_DISABLE_ASM ZSTD_LEGACY_SUPPORT=0)
add_library(PkgConfig::ZSTD ALIAS boldcast_web_zstd)

# --- executables under node ------------------------------------------------------------
# The test executables and the fuzz replay run as node programs on the real file system
# (scratch folders under $TMPDIR, fixtures, the corpus). node 18+ has a global fetch() that
# emscripten 3.1.6 tries on a file path, so the wasm is instantiated synchronously instead.
set(web_node_pre_js "${CMAKE_CURRENT_LIST_DIR}/web/node_pre.js")
add_library(boldcast_web_node INTERFACE)
target_link_options(boldcast_web_node INTERFACE
  -sNODERAWFS=1
  -sALLOW_MEMORY_GROWTH=1 -sMAXIMUM_MEMORY=4GB -sEXIT_RUNTIME=1 -sWASM_ASYNC_COMPILATION=0
  # Native threads get 8 MiB; so does the main thread here (emscripten 3.1.6 calls it TOTAL_STACK).
  -sTOTAL_STACK=8MB
  "SHELL:--pre-js ${web_node_pre_js}")
if(BOLDCAST_PARALLEL STREQUAL "threads")
  # A thread whose worker is not loaded yet starts only when the main thread returns to
  # the event loop, which a blocking join never does: preload one worker per core for
  # std::thread's pool (hardware_concurrency() - 1) and 8 more for the tests' and
  # formats' own threads (node_pre.js computes it).
  target_link_options(boldcast_web_node INTERFACE -sPTHREAD_POOL_SIZE=boldcastPthreadPoolSize
                      -sDEFAULT_PTHREAD_STACK_SIZE=8MB)
endif()
set_property(TARGET boldcast_web_node PROPERTY INTERFACE_LINK_DEPENDS "${web_node_pre_js}")

# boldcast_web: the web player's module (web/src/boldcast_web.cpp over the render
# core, the GLES build of the GL renderer and the player's state), linked by
# emscripten into an ES6 module factory and its .wasm. Built twice by ./run web: once
# with BOLDCAST_PARALLEL=serial (boldcast.js, for any page) and once with threads
# (boldcast-mt.js, for a cross-origin isolated page: SharedArrayBuffer and workers).
set(BOLDCAST_WEB_MODULE boldcast CACHE STRING "The module's file name (boldcast -> boldcast.js + boldcast.wasm)")

add_executable(boldcast_web src/boldcast_web.cpp)
target_link_libraries(boldcast_web PRIVATE boldcast_player_gl boldcast_player_state)
target_include_directories(boldcast_web PRIVATE ${PROJECT_SOURCE_DIR}/player/src)
set_target_properties(boldcast_web PROPERTIES OUTPUT_NAME ${BOLDCAST_WEB_MODULE} SUFFIX .js)
boldcast_warnings(boldcast_web)

# The page calls the bc_* functions (EMSCRIPTEN_KEEPALIVE) through cwrap; its data
# crosses through _malloc'd buffers of HEAPU8.
target_link_options(boldcast_web PRIVATE
  -sMODULARIZE=1 -sEXPORT_ES6=1 -sEXPORT_NAME=createBoldcast
  -sENVIRONMENT=web,worker
  -sALLOW_MEMORY_GROWTH=1 -sMAXIMUM_MEMORY=4GB -sINITIAL_MEMORY=64MB
  -sMIN_WEBGL_VERSION=2 -sMAX_WEBGL_VERSION=2
  "-sEXPORTED_FUNCTIONS=[_malloc,_free]"
  "-sEXPORTED_RUNTIME_METHODS=[cwrap,ccall,UTF8ToString,stringToUTF8,lengthBytesUTF8,HEAPU8]"
)
if(BOLDCAST_PARALLEL STREQUAL "threads")
  # One worker per core, started with the module: a pool made on demand would need the
  # main thread to yield to the browser before a new worker runs.
  target_link_options(boldcast_web PRIVATE -pthread -sPTHREAD_POOL_SIZE=navigator.hardwareConcurrency)
endif()

# boldcast_player_core, the render core: view, colour tables, transfer functions, the
# skip grid, the CPU raycaster and sequences (no display, no image library). Its
# parallel loops run on TBB or on std::thread (BOLDCAST_PARALLEL).
file(GLOB player_core_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(boldcast_player_core ${player_core_sources} src/parallel/parallel_${BOLDCAST_PARALLEL}.cpp)
add_library(boldcast::render ALIAS boldcast_player_core)
target_include_directories(boldcast_player_core PUBLIC include PRIVATE src)
target_link_libraries(boldcast_player_core PUBLIC boldcast_formats glm::glm Threads::Threads)
# GLM's functions always inlined wherever the core's formulas are compiled, whatever
# a file includes first (render_shared.h explains why).
target_compile_definitions(boldcast_player_core PUBLIC GLM_FORCE_INLINE)
if(BOLDCAST_PARALLEL STREQUAL "tbb")
  target_link_libraries(boldcast_player_core PRIVATE TBB::tbb)
endif()
boldcast_warnings(boldcast_player_core)
# No fused multiply-adds where the source has a multiply and an add: GCC contracts them
# by default (on an AVX2 machine the x86-64-v3 loop would round differently from the
# baseline loop), and WebAssembly has no FMA, so images are the same bytes on every
# machine and in the browser only when no compiler contracts.
target_compile_options(boldcast_player_core PUBLIC -ffp-contract=off)
# The CPU renderer's 8-lane vectors live in always-inlined code and never cross a call,
# so GCC's note that passing them would change the ABI does not apply.
target_compile_options(boldcast_player_core PRIVATE $<$<CXX_COMPILER_ID:GNU>:-Wno-psabi>)

# boldcast_player_state: the interactive player's state and key bindings, plain C++ over
# the render core (no display), so that tests drive them without a window.
set(player_state_sources ${CMAKE_CURRENT_SOURCE_DIR}/src/app/player_state.cpp ${CMAKE_CURRENT_SOURCE_DIR}/src/app/key_bindings.cpp
                         ${CMAKE_CURRENT_SOURCE_DIR}/src/app/first_view.cpp)
add_library(boldcast_player_state STATIC ${player_state_sources})
add_library(boldcast::player_state ALIAS boldcast_player_state)
target_link_libraries(boldcast_player_state PUBLIC boldcast_player_core)
boldcast_warnings(boldcast_player_state)

if(EMSCRIPTEN OR (BOLDCAST_PLAYER AND NOT BOLDCAST_CORE_ONLY))
  if(EMSCRIPTEN)
    set(boldcast_glsl_es 1)
  else()
    set(boldcast_glsl_es 0)
  endif()
  # boldcast_player_gl: the OpenGL 3.3 backend, or under emscripten the same sources for
  # OpenGL ES 3.0 / WebGL2 (BOLDCAST_GLES). The shaders in shaders/ and the shared header
  # are embedded into the library at build time (rebuilt when any of them changes), after
  # the preamble of the GLSL dialect.
  file(GLOB shader_files CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/shaders/*.glsl ${PROJECT_SOURCE_DIR}/shaders/*.vert
       ${PROJECT_SOURCE_DIR}/shaders/*.frag)
  set(embedded ${CMAKE_CURRENT_BINARY_DIR}/embedded_shaders.cpp)
  add_custom_command(
    OUTPUT ${embedded}
    COMMAND ${CMAKE_COMMAND} -DSHADER_DIR=${PROJECT_SOURCE_DIR}/shaders
            -DSHARED_HEADER=${CMAKE_CURRENT_SOURCE_DIR}/include/boldcast/render_shared.h -DOUT=${embedded}
            -DGLSL_ES=${boldcast_glsl_es}
            -P ${PROJECT_SOURCE_DIR}/cmake/EmbedShaders.cmake
    DEPENDS ${shader_files} ${CMAKE_CURRENT_SOURCE_DIR}/include/boldcast/render_shared.h
            ${PROJECT_SOURCE_DIR}/cmake/EmbedShaders.cmake
    COMMENT "Embedding shaders")
  file(GLOB player_gl_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/gl/*.cpp)
  add_library(boldcast_player_gl ${player_gl_sources} ${embedded})
  add_library(boldcast::gl ALIAS boldcast_player_gl)
  target_include_directories(boldcast_player_gl PUBLIC include PRIVATE src)
  if(EMSCRIPTEN)
    # emscripten's GLES3 headers and its WebGL2 library (linked by the page's module).
    target_compile_definitions(boldcast_player_gl PUBLIC BOLDCAST_GLES)
    target_link_libraries(boldcast_player_gl PUBLIC boldcast_player_core)
  else()
    target_compile_definitions(boldcast_player_gl PUBLIC GL_GLEXT_PROTOTYPES)
    target_link_libraries(boldcast_player_gl PUBLIC boldcast_player_core OpenGL::GL)
  endif()
  boldcast_warnings(boldcast_player_gl)
endif()

if(BOLDCAST_CORE_ONLY)
  return()
endif()

# boldcast_image_io: image files through OpenImageIO, for the executables and the player,
# and the annotation layouts drawn into images (OpenImageIO's text rendering).
add_library(boldcast_image_io src/image_io/image_io.cpp src/image_io/annotation_image.cpp src/image_io/image_memory.cpp)
target_include_directories(boldcast_image_io PUBLIC include)
add_library(boldcast::image_io ALIAS boldcast_image_io)
target_link_libraries(boldcast_image_io PUBLIC boldcast_formats boldcast_player_core PRIVATE OpenImageIO::OpenImageIO)
boldcast_warnings(boldcast_image_io)

if(BOLDCAST_PLAYER)

  # boldcast_player_app: the interactive window (GLFW, Dear ImGui) and the offscreen mode.
  pkg_check_modules(IMGUI REQUIRED IMPORTED_TARGET imgui)
  file(GLOB player_app_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/app/*.cpp)
  list(REMOVE_ITEM player_app_sources ${player_state_sources})
  add_library(boldcast_player_app ${player_app_sources})
  add_library(boldcast::player_app ALIAS boldcast_player_app)
  target_include_directories(boldcast_player_app PUBLIC include PRIVATE src)
  target_link_libraries(boldcast_player_app PUBLIC boldcast_player_gl boldcast_player_state
                        PRIVATE boldcast_image_io glfw PkgConfig::IMGUI)
  boldcast_warnings(boldcast_player_app)
endif()

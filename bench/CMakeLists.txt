# Benchmarks (not run by CTest). See bench/README.md.
add_executable(bench_nifti_read nifti_read_bench.cpp)
target_link_libraries(bench_nifti_read PRIVATE boldcast_formats)
boldcast_warnings(bench_nifti_read)

add_executable(bench_bcv bcv_bench.cpp)
target_link_libraries(bench_bcv PRIVATE boldcast_formats)
boldcast_warnings(bench_bcv)

if(TARGET boldcast_player_core)
  add_executable(bench_render render_bench.cpp)
  target_link_libraries(bench_render PRIVATE boldcast_player_core)
  boldcast_warnings(bench_render)
endif()

if(TARGET boldcast_player_gl)
  add_executable(bench_gl gl_bench.cpp)
  target_link_libraries(bench_gl PRIVATE boldcast_player_gl glfw)
  boldcast_warnings(bench_gl)
endif()

# boldcast_bench: the suite and reports of `boldcast bench`.
if(TARGET boldcast_player_core AND TARGET boldcast_preprocess)
  file(GLOB bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
  add_library(boldcast_bench ${bench_sources})
  target_include_directories(boldcast_bench PUBLIC include PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(boldcast_bench PUBLIC boldcast_formats PRIVATE boldcast_player_core boldcast_preprocess OpenImageIO::OpenImageIO)
  if(TARGET boldcast_player_gl)
    target_link_libraries(boldcast_bench PRIVATE boldcast_player_gl glfw)
    target_compile_definitions(boldcast_bench PRIVATE BOLDCAST_BENCH_GL=1)
  endif()
  boldcast_warnings(boldcast_bench)
endif()

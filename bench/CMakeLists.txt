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

# Thin executables over the libraries.

# boldcast_cli: what the two executables share, the scene options (one
# parser: the same options give the same image in `boldcast render` and the player),
# bound to the render core's settings. Only the executables here link it.
add_library(boldcast_cli STATIC scene_options.cpp)
target_include_directories(boldcast_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(boldcast_cli PUBLIC boldcast_player_core CLI11::CLI11)
boldcast_warnings(boldcast_cli)

add_executable(boldcast main.cpp info.cpp verify.cpp prep.cpp render.cpp score.cpp simulate.cpp bids.cpp)
target_link_libraries(boldcast PRIVATE boldcast_cli boldcast_formats boldcast_vdb boldcast_preprocess boldcast_cohort boldcast_player_core
                      boldcast_image_io CLI11::CLI11 TBB::tbb)
boldcast_warnings(boldcast)
# `boldcast bench` when the benchmarks are built (BOLDCAST_BENCH).
if(TARGET boldcast_bench)
  target_sources(boldcast PRIVATE bench.cpp)
  target_link_libraries(boldcast PRIVATE boldcast_bench)
  target_compile_definitions(boldcast PRIVATE BOLDCAST_HAVE_BENCH=1 BOLDCAST_PEERS_DIR="${PROJECT_SOURCE_DIR}/bench/peers")
endif()

if(TARGET boldcast_player_app)
  add_executable(boldcast-player player_main.cpp)
  target_link_libraries(boldcast-player PRIVATE boldcast_player_app boldcast_cli CLI11::CLI11)
  boldcast_warnings(boldcast-player)
endif()

# Thin executables over the libraries.

# boldcast_cli: what the two executables share — flag values, the scene options (one
# parser: the same options give the same image in `boldcast render` and the player),
# the sequence rule and the image and statistics outputs.
add_library(boldcast_cli STATIC flags.cpp scene_options.cpp)
target_include_directories(boldcast_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(boldcast_cli PUBLIC boldcast_player_core CLI11::CLI11 PRIVATE OpenImageIO::OpenImageIO)
boldcast_warnings(boldcast_cli)

add_executable(boldcast main.cpp info.cpp verify.cpp prep.cpp render.cpp score.cpp simulate.cpp)
target_link_libraries(boldcast PRIVATE boldcast_cli boldcast_formats boldcast_vdb boldcast_preprocess boldcast_player_core CLI11::CLI11 TBB::tbb)
boldcast_warnings(boldcast)
# `boldcast bench` when the benchmarks are built (BOLDCAST_BENCH).
if(TARGET boldcast_bench)
  target_sources(boldcast PRIVATE bench.cpp)
  target_link_libraries(boldcast PRIVATE boldcast_bench)
  target_compile_definitions(boldcast PRIVATE BOLDCAST_HAVE_BENCH=1 BOLDCAST_PEERS_DIR="${PROJECT_SOURCE_DIR}/bench/peers")
endif()

if(TARGET boldcast_player_app)
  # The player's offscreen mode renders the same sequence as `boldcast render` and
  # writes the same frames and statistics, through boldcast_cli.
  target_link_libraries(boldcast_player_app PUBLIC boldcast_cli)
  add_executable(boldcast-player player_main.cpp)
  target_link_libraries(boldcast-player PRIVATE boldcast_player_app boldcast_cli CLI11::CLI11)
  boldcast_warnings(boldcast-player)
endif()

# Thin executables over the libraries.
configure_file(version.h.in ${CMAKE_CURRENT_BINARY_DIR}/boldcast_version.h @ONLY)
add_executable(boldcast main.cpp flags.cpp info.cpp verify.cpp prep.cpp render.cpp score.cpp simulate.cpp)
target_include_directories(boldcast PRIVATE ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(boldcast PRIVATE boldcast_formats boldcast_vdb boldcast_preprocess boldcast_player_core CLI11::CLI11 TBB::tbb)
boldcast_warnings(boldcast)

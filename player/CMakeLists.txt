# boldcast_player_core: colour tables, transfer functions and the CPU raycaster (no display needed).
file(GLOB player_core_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(boldcast_player_core ${player_core_sources})
target_include_directories(boldcast_player_core PUBLIC include PRIVATE src)
target_link_libraries(boldcast_player_core PUBLIC boldcast_formats glm::glm TBB::tbb OpenImageIO::OpenImageIO)
boldcast_warnings(boldcast_player_core)
# The CPU renderer's 8-lane vectors live in always-inlined code and never cross a call,
# so GCC's note that passing them would change the ABI does not apply.
target_compile_options(boldcast_player_core PRIVATE $<$<CXX_COMPILER_ID:GNU>:-Wno-psabi>)

# boldcast_cohort: `boldcast bids` (a BIDS App over raw BIDS and fMRIPrep derivatives)
# and its reports. Above the preprocess library and the render core: a report renders
# each run's pictures with the CPU renderer and writes them through image_io.
file(GLOB cohort_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(boldcast_cohort ${cohort_sources})
add_library(boldcast::cohort ALIAS boldcast_cohort)
target_include_directories(boldcast_cohort PUBLIC include PRIVATE src)
target_link_libraries(boldcast_cohort PUBLIC boldcast_preprocess boldcast_formats PRIVATE boldcast_player_core boldcast_image_io TBB::tbb glm::glm)
boldcast_warnings(boldcast_cohort)

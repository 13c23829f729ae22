# boldcast_preprocess: the prep pipeline's stages, the pipeline, and the simulator.
file(GLOB preprocess_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/src/simulate/*.cpp)
add_library(boldcast_preprocess ${preprocess_sources})
add_library(boldcast::preprocess ALIAS boldcast_preprocess)
target_include_directories(boldcast_preprocess PUBLIC include PRIVATE src)
target_link_libraries(boldcast_preprocess PUBLIC boldcast_formats boldcast_vdb TBB::tbb PRIVATE glm::glm)
boldcast_warnings(boldcast_preprocess)

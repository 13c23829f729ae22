# boldcast_formats: file formats: NIfTI, the packed .bcv, JSON, bricks.
add_library(boldcast_formats
  src/affine.cpp
  src/atomic_file.cpp
  src/bcv_common.cpp
  src/bcv_reader.cpp
  src/bcv_verify.cpp
  src/bcv_writer.cpp
  src/bricks.cpp
  src/codec.cpp
  src/gzip.cpp
  src/json.cpp
  src/mapped_file.cpp
  src/nifti_header.cpp
  src/nifti_image.cpp
  src/nifti_read.cpp
  src/nifti_write.cpp
  src/nifti_summary.cpp
  src/orientation.cpp
)
# boldcast/version.h is written into the build tree from version.h.in.
configure_file(include/boldcast/version.h.in ${PROJECT_BINARY_DIR}/include/boldcast/version.h @ONLY)
target_include_directories(boldcast_formats
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/include>
         $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE src)
set_target_properties(boldcast_formats PROPERTIES EXPORT_NAME formats)
add_library(boldcast::formats ALIAS boldcast_formats)
target_link_libraries(boldcast_formats PUBLIC ZLIB::ZLIB Threads::Threads PRIVATE PkgConfig::LZ4 PkgConfig::ZSTD nlohmann_json::nlohmann_json)
boldcast_warnings(boldcast_formats)

# boldcast_vdb: OpenVDB output and input, separate so that the render core builds
# without OpenVDB (BOLDCAST_CORE_ONLY).
if(NOT BOLDCAST_CORE_ONLY)
  add_library(boldcast_vdb src/vdb_io.cpp src/bcv_vdb.cpp)
  target_include_directories(boldcast_vdb PRIVATE src)
  target_link_libraries(boldcast_vdb PUBLIC boldcast_formats OpenVDB::openvdb)
  add_library(boldcast::vdb ALIAS boldcast_vdb)
  boldcast_warnings(boldcast_vdb)
endif()

# boldcast_formats: file formats (NIfTI now; the packed .bcv and OpenVDB I/O next).
add_library(boldcast_formats
  src/affine.cpp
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
target_include_directories(boldcast_formats PUBLIC include PRIVATE src)
target_link_libraries(boldcast_formats PUBLIC ZLIB::ZLIB Threads::Threads)
boldcast_warnings(boldcast_formats)

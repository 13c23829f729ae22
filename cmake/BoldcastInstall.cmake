# `cmake --install`: the two executables, the formats library with its headers and
# an exported CMake package, so that another project reads .bcv and NIfTI files with
#   find_package(boldcast 0.1 REQUIRED)
#   target_link_libraries(app PRIVATE boldcast::formats)
# (tests/install/ builds such a consumer against an install tree).
include(CMakePackageConfigHelpers)

set(BOLDCAST_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/boldcast)

install(TARGETS boldcast_formats EXPORT boldcastTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
# The formats headers, less the OpenVDB ones (boldcast_vdb is not installed).
install(DIRECTORY ${PROJECT_SOURCE_DIR}/formats/include/boldcast DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}
        FILES_MATCHING PATTERN "*.h" PATTERN "vdb_io.h" EXCLUDE PATTERN "bcv_vdb.h" EXCLUDE)
install(FILES ${PROJECT_BINARY_DIR}/include/boldcast/version.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/boldcast)

foreach(exe boldcast boldcast-player)
  if(TARGET ${exe})
    install(TARGETS ${exe} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  endif()
endforeach()

install(EXPORT boldcastTargets NAMESPACE boldcast:: DESTINATION ${BOLDCAST_CMAKE_DIR})
configure_package_config_file(${CMAKE_CURRENT_LIST_DIR}/boldcastConfig.cmake.in
                              ${PROJECT_BINARY_DIR}/boldcastConfig.cmake INSTALL_DESTINATION ${BOLDCAST_CMAKE_DIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/boldcastConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/boldcastConfig.cmake ${PROJECT_BINARY_DIR}/boldcastConfigVersion.cmake
        DESTINATION ${BOLDCAST_CMAKE_DIR})

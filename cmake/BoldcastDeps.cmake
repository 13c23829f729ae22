# Every dependency is found here, once, so that no later change meets a surprise.
# All come from Debian 12 packages (see ./run for the list).
find_package(Threads REQUIRED)
find_package(ZLIB REQUIRED)
find_package(glm REQUIRED)
# The JSON parser behind boldcast::Json (Debian nlohmann-json3-dev, header-only).
find_package(nlohmann_json 3.11 REQUIRED)
# .bcv section compression (Debian liblz4-dev, libzstd-dev).
find_package(PkgConfig REQUIRED)
pkg_check_modules(LZ4 REQUIRED IMPORTED_TARGET liblz4)
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)

if(BOLDCAST_TESTS)
  find_package(Catch2 2.13 REQUIRED)
endif()

# BOLDCAST_CORE_ONLY stops here: the render core needs nothing more.
if(NOT BOLDCAST_CORE_ONLY)
  find_package(TBB REQUIRED)
  find_package(CLI11 REQUIRED)
  # Debian's FindOpenVDB lives beside the library and needs Boost.Iostreams.
  list(APPEND CMAKE_MODULE_PATH "/usr/lib/x86_64-linux-gnu/cmake/OpenVDB" "/usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/OpenVDB")
  find_package(Boost REQUIRED COMPONENTS iostreams)
  find_package(OpenVDB REQUIRED)
  # Debian's FindOpenVDB sets BUILD_SHARED_LIBS ON for everything after it; our
  # libraries stay static (faster start-up of the thin executables, no rpaths).
  set(BUILD_SHARED_LIBS OFF)

  find_package(OpenImageIO CONFIG REQUIRED)
  # Debian's OpenImageIO config names /usr/include/opencv4, which is not installed: drop it.
  foreach(prop INTERFACE_INCLUDE_DIRECTORIES INTERFACE_SYSTEM_INCLUDE_DIRECTORIES)
    get_target_property(dirs OpenImageIO::OpenImageIO ${prop})
    if(dirs)
      list(FILTER dirs EXCLUDE REGEX "opencv4")
      set_target_properties(OpenImageIO::OpenImageIO PROPERTIES ${prop} "${dirs}")
    endif()
  endforeach()

  if(BOLDCAST_PLAYER)
    find_package(OpenGL REQUIRED)
    find_package(glfw3 3.3 REQUIRED)
  endif()
endif()

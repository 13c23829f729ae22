#include "test_paths.h"

#include <unistd.h>

#include <filesystem>
#include <string>

namespace boldcast::test {

std::string sourceDir() { return BOLDCAST_SOURCE_DIR; }
std::string sharedDir() { return BOLDCAST_SHARED_DIR; }
std::string mricronDir() { return BOLDCAST_MRICRON_DIR; }

std::string scratchDir(const std::string& name) {
    namespace fs = std::filesystem;
    // Per process: CTest runs test cases as parallel processes, and two of them
    // may share a scratch name (a fixture set up by several test cases).
    fs::path dir = fs::temp_directory_path() / "boldcast-tests" / std::to_string(::getpid()) / name;
    fs::remove_all(dir);
    fs::create_directories(dir);
    return dir.string();
}

}  // namespace boldcast::test

#include "test_paths.h"

#include <filesystem>

namespace boldcast::test {

std::string sourceDir() { return BOLDCAST_SOURCE_DIR; }
std::string sharedDir() { return BOLDCAST_SHARED_DIR; }
std::string mricronDir() { return BOLDCAST_MRICRON_DIR; }

std::string scratchDir(const std::string& name) {
    namespace fs = std::filesystem;
    fs::path dir = fs::temp_directory_path() / "boldcast-tests" / name;
    fs::remove_all(dir);
    fs::create_directories(dir);
    return dir.string();
}

}  // namespace boldcast::test

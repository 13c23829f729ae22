#include "test_paths.h"

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

namespace boldcast::test {

namespace fs = std::filesystem;

std::string sourceDir() { return BOLDCAST_SOURCE_DIR; }
std::string mricronDir() { return BOLDCAST_MRICRON_DIR; }

std::string fixturesDir() {
    const char* env = std::getenv("BOLDCAST_FIXTURES");
    if (env && *env) return env;
    return (fs::path(sourceDir()).parent_path() / "shared" / "data").string();
}

namespace {
[[noreturn]] void skip(const std::string& reason) {
    std::printf("skipped: %s\n", reason.c_str());
    std::fflush(stdout);
    std::_Exit(kSkipReturnCode);
}
bool isSet(const char* name) {
    const char* v = std::getenv(name);
    return v && *v;
}
}  // namespace

std::string requireFixture(const std::string& relative) {
    const std::string path = (fs::path(fixturesDir()) / relative).string();
    std::error_code ec;
    if (fs::exists(path, ec)) return path;
    skip("the fixture " + path + " is not here (set BOLDCAST_FIXTURES to the folder that holds " + relative + ")");
}

void requireDisplay() {
    if (!isSet("DISPLAY") && !isSet("WAYLAND_DISPLAY"))
        skip("no display for a GL context (no DISPLAY; install xvfb so that CTest runs this under xvfb-run)");
}

std::string scratchDir(const std::string& name) {
    // Per process: CTest runs test cases as parallel processes, and two of them
    // may share a scratch name (a fixture set up by several test cases).
    fs::path dir = fs::temp_directory_path() / "boldcast-tests" / std::to_string(::getpid()) / name;
    fs::remove_all(dir);
    fs::create_directories(dir);
    return dir.string();
}

}  // namespace boldcast::test

// Tests for boldcast::AtomicFile: unique temporaries, commit and rollback, the
// temporary's suffix, handing the temporary to a writer by name, writeWhole, and
// the errors it raises.
#include "boldcast/atomic_file.h"
#include "boldcast/error.h"
#include "test_paths.h"

#include <catch2/catch.hpp>

#include <sys/stat.h>

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using boldcast::AtomicFile;
using boldcast::IoError;
using Catch::Contains;

namespace {

std::vector<std::string> namesIn(const std::string& dir) {
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
}

std::string contents(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
}

// The one file in `dir` whose name is not `except`: the temporary of an open AtomicFile.
std::string onlyOtherFile(const std::string& dir, const std::string& except) {
    std::vector<std::string> names = namesIn(dir);
    names.erase(std::remove(names.begin(), names.end(), except), names.end());
    REQUIRE(names.size() == 1);
    return names[0];
}

bool startsWith(const std::string& s, const std::string& prefix) { return s.compare(0, prefix.size(), prefix) == 0; }

}  // namespace

TEST_CASE("atomic file: nothing appears under the final name before commit", "[atomic_file]") {
    const std::string dir = boldcast::test::scratchDir("atomic-commit");
    const std::string path = dir + "/out.bin";
    AtomicFile f(path);
    CHECK(f.path() == path);
    f.write("abc");
    f.writeZeros(2);
    CHECK(f.position() == 5);
    CHECK_FALSE(fs::exists(path));
    const std::string tmp = onlyOtherFile(dir, "out.bin");
    CHECK(startsWith(tmp, "out.bin.tmp-"));
    CHECK(tmp.size() == std::string("out.bin.tmp-XXXXXX").size());
    f.commit();
    CHECK(namesIn(dir) == std::vector<std::string>{"out.bin"});
    CHECK(contents(path) == std::string("abc\0\0", 5));
    REQUIRE_THROWS_WITH(f.commit(), Contains(path) && Contains("committed twice"));
    REQUIRE_THROWS_WITH(f.write("x"), Contains(path) && Contains("after the file was handed over or committed"));
}

TEST_CASE("atomic file: two writers of one path get different temporaries and the last commit wins", "[atomic_file]") {
    const std::string dir = boldcast::test::scratchDir("atomic-two");
    const std::string path = dir + "/shared.json";
    AtomicFile first(path);
    AtomicFile second(path);
    first.write("first");
    second.write("second");
    const std::vector<std::string> temporaries = namesIn(dir);
    REQUIRE(temporaries.size() == 2);
    CHECK(temporaries[0] != temporaries[1]);
    for (const auto& t : temporaries) CHECK(startsWith(t, "shared.json.tmp-"));

    first.commit();
    CHECK(contents(path) == "first");
    second.commit();
    CHECK(contents(path) == "second");
    CHECK(namesIn(dir) == std::vector<std::string>{"shared.json"});
}

TEST_CASE("atomic file: destroyed uncommitted it leaves no file and no temporary", "[atomic_file]") {
    const std::string dir = boldcast::test::scratchDir("atomic-rollback");
    const std::string path = dir + "/never.bcv";
    {
        AtomicFile f(path);
        f.write("partial");
        CHECK(namesIn(dir).size() == 1);
    }
    CHECK(namesIn(dir).empty());

    // An existing file under the final name survives a writer that never commits.
    AtomicFile::writeWhole(path, "old");
    try {
        AtomicFile f(path);
        f.write("new");
        throw IoError(path, "simulated failure before commit");
    } catch (const IoError&) {
    }
    CHECK(namesIn(dir) == std::vector<std::string>{"never.bcv"});
    CHECK(contents(path) == "old");
}

TEST_CASE("atomic file: the suffix ends the temporary's name", "[atomic_file]") {
    const std::string dir = boldcast::test::scratchDir("atomic-suffix");
    const std::string path = dir + "/frame.png";
    AtomicFile f(path, ".png");
    const std::string tmp = onlyOtherFile(dir, "frame.png");
    CHECK(startsWith(tmp, "frame.png.tmp-"));
    CHECK(tmp.size() == std::string("frame.png.tmp-XXXXXX.png").size());
    CHECK(tmp.substr(tmp.size() - 4) == ".png");
    // mkstemps replaced the template (its random letters may include an X, not all six).
    CHECK(tmp.substr(std::string("frame.png.tmp-").size(), 6) != "XXXXXX");
    CHECK(f.handOver() == dir + "/" + tmp);
}

TEST_CASE("atomic file: a library writes the handed-over temporary by name, commit renames it", "[atomic_file]") {
    const std::string dir = boldcast::test::scratchDir("atomic-handover");
    const std::string path = dir + "/grids.vdb";
    AtomicFile f(path, ".vdb");
    const std::string tmp = f.handOver();
    CHECK(fs::path(tmp).parent_path() == fs::path(dir));
    CHECK(fs::exists(tmp));
    CHECK(f.handOver() == tmp);  // asking again changes nothing
    REQUIRE_THROWS_WITH(f.write("x"), Contains("handed over"));
    {
        std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
        out << "written by name";
    }
    CHECK_FALSE(fs::exists(path));
    f.commit();
    CHECK(namesIn(dir) == std::vector<std::string>{"grids.vdb"});
    CHECK(contents(path) == "written by name");

    // Handed over but never committed: the library's output goes away too.
    {
        AtomicFile g(dir + "/dropped.vdb");
        std::ofstream(g.handOver()) << "dropped";
    }
    CHECK(namesIn(dir) == std::vector<std::string>{"grids.vdb"});
}

TEST_CASE("atomic file: patch rewrites earlier bytes and writing goes on at the end", "[atomic_file]") {
    const std::string dir = boldcast::test::scratchDir("atomic-patch");
    const std::string path = dir + "/patched.bin";
    AtomicFile f(path);
    f.write("HEADxxxx");
    f.align(16);
    CHECK(f.position() == 16);
    f.patch(4, "1234", 4);
    f.write("tail");
    CHECK(f.position() == 20);
    f.commit();
    CHECK(contents(path) == std::string("HEAD1234") + std::string(8, '\0') + "tail");
    REQUIRE_THROWS_WITH(f.patch(0, "x", 1), Contains(path) && Contains("committed"));
}

TEST_CASE("atomic file: writeWhole replaces the whole content", "[atomic_file]") {
    const std::string dir = boldcast::test::scratchDir("atomic-whole");
    const std::string path = dir + "/meta.json";
    AtomicFile::writeWhole(path, "{\"a\":1}\n");
    CHECK(contents(path) == "{\"a\":1}\n");
    AtomicFile::writeWhole(path, "{}");
    CHECK(contents(path) == "{}");
    const std::string binary("\0\xff\n\r", 4);
    AtomicFile::writeWhole(path, binary);
    CHECK(contents(path) == binary);
    CHECK(namesIn(dir) == std::vector<std::string>{"meta.json"});
}

TEST_CASE("atomic file: the committed file has the permissions of the umask", "[atomic_file]") {
    const std::string dir = boldcast::test::scratchDir("atomic-mode");
    const std::string path = dir + "/mode.txt";
    AtomicFile::writeWhole(path, "x");
    const mode_t mask = ::umask(0);
    ::umask(mask);
    struct stat st {};
    REQUIRE(::stat(path.c_str(), &st) == 0);
    CHECK((st.st_mode & 0777) == (0666 & ~mask));  // not mkstemp's 0600
}

TEST_CASE("atomic file: a folder that does not exist is an IoError naming the path", "[atomic_file]") {
    const std::string dir = boldcast::test::scratchDir("atomic-nofolder");
    const std::string path = dir + "/missing/sub/out.bcv";
    REQUIRE_THROWS_AS(AtomicFile(path), IoError);
    REQUIRE_THROWS_WITH(AtomicFile(path), Contains(path) && Contains("cannot create a file here") &&
                                              Contains("No such file or directory"));
    REQUIRE_THROWS_WITH(AtomicFile::writeWhole(path, "x"), Contains(path));
    REQUIRE_THROWS_WITH(AtomicFile(path, ".png"), Contains(path));
    CHECK(namesIn(dir).empty());
}

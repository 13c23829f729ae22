// Every output file of boldcast is written through AtomicFile: under a unique
// temporary name beside its destination (FINAL.tmp-XXXXXX, made by mkstemp, so
// two writers of one folder never share one), renamed into place by commit().
// Destroyed uncommitted (an exception, an interrupted writer) it removes the
// temporary, so no partial output file is ever left under the final name.
#pragma once

#include <cstdint>
#include <cstdio>
#include <string>

namespace boldcast {

class AtomicFile {
public:
    // `suffix` ends the temporary's name, for libraries that choose the format by the
    // file's extension (OpenImageIO: ".png").
    explicit AtomicFile(std::string finalPath, const std::string& suffix = "");
    ~AtomicFile();
    AtomicFile(const AtomicFile&) = delete;
    AtomicFile& operator=(const AtomicFile&) = delete;

    void write(const void* data, size_t n);
    void write(const std::string& text) { write(text.data(), text.size()); }
    void writeZeros(uint64_t n);
    // Pads with zeros up to the next multiple of `alignment`.
    void align(uint64_t alignment);
    // Overwrites bytes at an earlier offset (headers patched at the end), then returns to the end.
    void patch(uint64_t offset, const void* data, size_t n);
    uint64_t position() const { return pos_; }
    const std::string& path() const { return final_; }

    // For a library that writes by file name (OpenVDB, OpenImageIO): closes this
    // object's own stream and returns the temporary's name for the library to write;
    // commit() renames what it wrote. No write() after this.
    const std::string& handOver();

    // Flushes, closes and renames into place.
    void commit();

    // `bytes` as the whole content of `path`, written and renamed into place.
    static void writeWhole(const std::string& path, const std::string& bytes);

private:
    std::string final_, tmp_;
    FILE* f_ = nullptr;
    uint64_t pos_ = 0;
    bool committed_ = false;
};

// A folder written whole the same way: under a unique temporary name beside its
// destination (.NAME.tmp-XXXXXX, made by mkdtemp, with the permissions the folder
// made directly would have), renamed into place by commit(), which replaces an
// earlier folder of that name; destroyed uncommitted, it is removed with what it holds.
class AtomicFolder {
public:
    explicit AtomicFolder(const std::string& finalPath);
    ~AtomicFolder();
    AtomicFolder(const AtomicFolder&) = delete;
    AtomicFolder& operator=(const AtomicFolder&) = delete;

    const std::string& path() const { return tmp_; }  // where to write the folder's files
    void commit();

private:
    std::string final_, tmp_;
    bool committed_ = false;
};

}  // namespace boldcast

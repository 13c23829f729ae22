// A file written under a temporary name beside its destination and renamed
// into place by commit(); destroyed uncommitted, it is removed. So a failed
// or interrupted writer never leaves a partial output file.
#pragma once

#include <cstdint>
#include <cstdio>
#include <string>

namespace boldcast {

class AtomicFile {
public:
    explicit AtomicFile(std::string finalPath);
    ~AtomicFile();
    AtomicFile(const AtomicFile&) = delete;
    AtomicFile& operator=(const AtomicFile&) = delete;

    void write(const void* data, size_t n);
    void writeZeros(uint64_t n);
    // Pads with zeros up to the next multiple of `alignment`.
    void align(uint64_t alignment);
    // Overwrites bytes at an earlier offset (headers patched at the end), then returns to the end.
    void patch(uint64_t offset, const void* data, size_t n);
    uint64_t position() const { return pos_; }
    const std::string& path() const { return final_; }
    // Flushes, closes and renames into place.
    void commit();

private:
    std::string final_, tmp_;
    FILE* f_ = nullptr;
    uint64_t pos_ = 0;
    bool committed_ = false;
};

}  // namespace boldcast

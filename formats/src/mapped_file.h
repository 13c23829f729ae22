// A read-only view of a whole file: memory-mapped, so that uncompressed voxels
// are never copied and pages are touched only when used.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

namespace boldcast {

class MappedFile {
public:
    // Throws IoError naming the path (missing, a directory, unreadable, map failure).
    static std::shared_ptr<const MappedFile> open(const std::string& path);
    ~MappedFile();
    MappedFile(const MappedFile&) = delete;
    MappedFile& operator=(const MappedFile&) = delete;

    const uint8_t* data() const { return data_; }
    size_t size() const { return size_; }
    const std::string& path() const { return path_; }

private:
    MappedFile() = default;
    const uint8_t* data_ = nullptr;
    size_t size_ = 0;
    std::string path_;
};

bool fileExists(const std::string& path);

}  // namespace boldcast

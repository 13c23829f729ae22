// T volumes of N floats, written slab by slab and read back one volume at a
// time: in memory when small, else in an unlinked temporary file (pwrite /
// pread), so the process's memory stays bounded at any run length.
#pragma once

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>
#include <vector>

#include "boldcast/error.h"
#include "boldcast/large_buffer.h"
#include "boldcast/nifti.h"

namespace boldcast {

class ScratchVolumes {
public:
    ScratchVolumes(uint64_t voxels, uint64_t volumes, const std::string& directory, uint64_t memoryLimitBytes)
        : voxels_(voxels) {
        const uint64_t bytes = voxels * volumes * sizeof(float);
        if (bytes <= memoryLimitBytes) {
            resizeLarge(memory_, static_cast<size_t>(voxels * volumes));  // every element is written before it is read
            return;
        }
        std::string tmpl = directory + "/.boldcast-scratch-XXXXXX";
        fd_ = mkstemp(tmpl.data());
        if (fd_ < 0) throw IoError(directory, std::string("cannot create a scratch file: ") + std::strerror(errno));
        ::unlink(tmpl.c_str());  // removed by the kernel when closed, whatever happens
        if (::ftruncate(fd_, static_cast<off_t>(bytes)) != 0) {
            const int e = errno;
            ::close(fd_);
            throw IoError(directory, "cannot size a " + toString(bytes) + "-byte scratch file: " + std::strerror(e));
        }
    }
    ~ScratchVolumes() {
        if (fd_ >= 0) ::close(fd_);
    }
    ScratchVolumes(const ScratchVolumes&) = delete;
    ScratchVolumes& operator=(const ScratchVolumes&) = delete;

    bool onDisk() const { return fd_ >= 0; }

    void write(uint64_t volume, uint64_t firstVoxel, const float* data, uint64_t count) {
        const uint64_t at = volume * voxels_ + firstVoxel;
        if (fd_ < 0) {
            std::memcpy(memory_.data() + at, data, count * sizeof(float));
            return;
        }
        io(true, const_cast<float*>(data), count * sizeof(float), at * sizeof(float));
    }

    // Voxels [firstVoxel, firstVoxel + count) of one volume.
    void readRange(uint64_t volume, uint64_t firstVoxel, float* out, uint64_t count) {
        const uint64_t at = volume * voxels_ + firstVoxel;
        if (fd_ < 0) {
            std::memcpy(out, memory_.data() + at, count * sizeof(float));
            return;
        }
        io(false, out, count * sizeof(float), at * sizeof(float));
    }

    void read(uint64_t volume, float* out) {
        const uint64_t at = volume * voxels_;
        if (fd_ < 0) {
            std::memcpy(out, memory_.data() + at, voxels_ * sizeof(float));
            return;
        }
        io(false, out, voxels_ * sizeof(float), at * sizeof(float));
    }

private:
    void io(bool writing, float* data, uint64_t bytes, uint64_t offset) {
        auto* p = reinterpret_cast<char*>(data);
        while (bytes) {
            const ssize_t n = writing ? ::pwrite(fd_, p, bytes, static_cast<off_t>(offset))
                                      : ::pread(fd_, p, bytes, static_cast<off_t>(offset));
            if (n < 0 && errno == EINTR) continue;
            if (n <= 0) throw IoError("scratch file", std::string(writing ? "write" : "read") + " failed: " + std::strerror(errno));
            p += n;
            bytes -= static_cast<uint64_t>(n);
            offset += static_cast<uint64_t>(n);
        }
    }

    uint64_t voxels_;
    FloatBuffer memory_;
    int fd_ = -1;
};

}  // namespace boldcast

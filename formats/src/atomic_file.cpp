#include "atomic_file.h"

#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <vector>

#include "boldcast/error.h"

namespace boldcast {

namespace {
std::string errnoText() { return std::strerror(errno); }
}  // namespace

AtomicFile::AtomicFile(std::string finalPath) : final_(std::move(finalPath)) {
    tmp_ = final_ + ".tmp-XXXXXX";
    const int fd = mkstemp(tmp_.data());
    if (fd < 0) throw IoError(final_, "cannot create a file here: " + errnoText());
    // mkstemp makes the file 0600; give it the usual permissions of a data file.
    const mode_t mask = ::umask(0);
    ::umask(mask);
    ::fchmod(fd, 0666 & ~mask);
    f_ = fdopen(fd, "w+b");
    if (!f_) {
        ::close(fd);
        ::unlink(tmp_.c_str());
        throw IoError(final_, "cannot open for writing: " + errnoText());
    }
}

AtomicFile::~AtomicFile() {
    if (f_) std::fclose(f_);
    if (!committed_) ::unlink(tmp_.c_str());
}

void AtomicFile::write(const void* data, size_t n) {
    if (n && std::fwrite(data, 1, n, f_) != n) throw IoError(final_, "write failed: " + errnoText());
    pos_ += n;
}

void AtomicFile::writeZeros(uint64_t n) {
    static const std::vector<uint8_t> zeros(65536, 0);
    while (n) {
        const size_t k = static_cast<size_t>(std::min<uint64_t>(n, zeros.size()));
        write(zeros.data(), k);
        n -= k;
    }
}

void AtomicFile::align(uint64_t alignment) {
    const uint64_t r = pos_ % alignment;
    if (r) writeZeros(alignment - r);
}

void AtomicFile::patch(uint64_t offset, const void* data, size_t n) {
    if (std::fseek(f_, static_cast<long>(offset), SEEK_SET) != 0 || std::fwrite(data, 1, n, f_) != n ||
        std::fseek(f_, 0, SEEK_END) != 0)
        throw IoError(final_, "write failed: " + errnoText());
}

void AtomicFile::commit() {
    if (std::fflush(f_) != 0 || std::ferror(f_)) throw IoError(final_, "write failed: " + errnoText());
    const int rc = std::fclose(f_);
    f_ = nullptr;
    if (rc != 0) throw IoError(final_, "write failed: " + errnoText());
    if (std::rename(tmp_.c_str(), final_.c_str()) != 0) throw IoError(final_, "cannot rename into place: " + errnoText());
    committed_ = true;
}

}  // namespace boldcast

#include "boldcast/atomic_file.h"

#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <system_error>
#include <vector>

#include "boldcast/error.h"

namespace boldcast {

namespace {
std::string errnoText() { return std::strerror(errno); }

// umask() can only be read by setting it, and a file another thread creates while it
// is 0 gets the wrong permissions: read it once per process.
mode_t processUmask() {
    static const mode_t mask = [] {
        const mode_t m = ::umask(0);
        ::umask(m);
        return m;
    }();
    return mask;
}
}  // namespace

AtomicFile::AtomicFile(std::string finalPath, const std::string& suffix) : final_(std::move(finalPath)) {
    tmp_ = final_ + ".tmp-XXXXXX" + suffix;
    const int fd = mkstemps(tmp_.data(), static_cast<int>(suffix.size()));
    if (fd < 0) throw IoError(final_, "cannot create a file here: " + errnoText());
    // mkstemp makes the file 0600; give it the usual permissions of a data file.
    ::fchmod(fd, 0666 & ~processUmask());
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
    if (!f_) throw IoError(final_, "write after the file was handed over or committed");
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
    if (!f_) throw IoError(final_, "write after the file was handed over or committed");
    if (std::fseek(f_, static_cast<long>(offset), SEEK_SET) != 0 || std::fwrite(data, 1, n, f_) != n ||
        std::fseek(f_, 0, SEEK_END) != 0)
        throw IoError(final_, "write failed: " + errnoText());
}

const std::string& AtomicFile::handOver() {
    if (f_) {
        const int rc = std::fclose(f_);
        f_ = nullptr;
        if (rc != 0) throw IoError(final_, "write failed: " + errnoText());
    }
    return tmp_;
}

void AtomicFile::commit() {
    if (committed_) throw IoError(final_, "committed twice");
    if (f_ && (std::fflush(f_) != 0 || std::ferror(f_))) throw IoError(final_, "write failed: " + errnoText());
    handOver();  // closes the stream
    if (std::rename(tmp_.c_str(), final_.c_str()) != 0) throw IoError(final_, "cannot rename into place: " + errnoText());
    committed_ = true;
}

void AtomicFile::writeWhole(const std::string& path, const std::string& bytes) {
    AtomicFile f(path);
    f.write(bytes);
    f.commit();
}

AtomicFolder::AtomicFolder(const std::string& finalPath) : final_(finalPath) {
    namespace fs = std::filesystem;
    const fs::path target(final_);
    const fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
    tmp_ = (dir / ("." + target.filename().string() + ".tmp-XXXXXX")).string();
    if (!::mkdtemp(tmp_.data())) throw IoError(final_, "cannot create a temporary folder beside it: " + errnoText());
    // mkdtemp makes the folder 0700; give it the permissions of one made directly.
    ::chmod(tmp_.c_str(), 0777 & ~processUmask());
}

AtomicFolder::~AtomicFolder() {
    if (committed_) return;
    std::error_code ec;
    std::filesystem::remove_all(tmp_, ec);
}

void AtomicFolder::commit() {
    std::filesystem::remove_all(final_);  // a rerun replaces the previous folder
    std::filesystem::rename(tmp_, final_);
    committed_ = true;
}

}  // namespace boldcast

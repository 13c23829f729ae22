#include "gzip.h"

#include <sys/mman.h>
#include <zlib.h>

#include <algorithm>
#include <climits>
#include <cstring>

#include "boldcast/error.h"

namespace boldcast {

bool isGzip(const uint8_t* data, size_t size) { return size >= 2 && data[0] == 0x1f && data[1] == 0x8b; }

struct GzipReader::State {
    z_stream z{};
    bool initialised = false;
};

GzipReader::GzipReader(const uint8_t* data, size_t size, std::string name, bool releaseConsumed)
    : state_(std::make_unique<State>()), data_(data), size_(size), name_(std::move(name)), release_(releaseConsumed) {
    // 15 + 16: gzip wrapper only (a bare zlib stream is not a .gz file).
    if (inflateInit2(&state_->z, 15 + 16) != Z_OK) throw Error(name_ + ": gzip: cannot initialise zlib");
    state_->initialised = true;
    state_->z.next_in = const_cast<Bytef*>(data_);
    state_->z.avail_in = 0;
}

GzipReader::~GzipReader() {
    if (state_->initialised) inflateEnd(&state_->z);
}

uint64_t GzipReader::maxDecodedSize() const { return static_cast<uint64_t>(size_) * 1032u + 65536u; }

size_t GzipReader::read(uint8_t* out, size_t n) {
    z_stream& z = state_->z;
    size_t done = 0;
    while (done < n && !finished_) {
        const size_t consumed = static_cast<size_t>(z.next_in - data_);
        if (z.avail_in == 0) {
            // Feed input in chunks that fit zlib's 32-bit counters.
            const size_t left = size_ - consumed;
            z.avail_in = static_cast<uInt>(std::min<size_t>(left, 1u << 30));
        }
        const size_t want = std::min<size_t>(n - done, 1u << 30);
        z.next_out = out + done;
        z.avail_out = static_cast<uInt>(want);
        const int rc = inflate(&z, Z_NO_FLUSH);
        if (release_) {
            // Drop the compressed pages already inflated (clean file pages: re-read from disk if ever needed).
            const size_t page = 4096, chunk = size_t(64) << 20;
            const size_t used = static_cast<size_t>(z.next_in - data_);
            const auto base = reinterpret_cast<uintptr_t>(data_);
            const size_t alignedUsed = ((base + used) & ~(page - 1)) - base;
            if (alignedUsed > released_ + chunk && base % page == 0) {
                ::madvise(const_cast<uint8_t*>(data_) + released_, alignedUsed - released_, MADV_DONTNEED);
                released_ = alignedUsed;
            }
        }
        const size_t got = want - z.avail_out;
        done += got;
        produced_ += got;
        if (rc == Z_STREAM_END) {
            // Another member may follow; anything else after the end is ignored, as gzip(1) does.
            const size_t at = static_cast<size_t>(z.next_in - data_);
            if (isGzip(data_ + at, size_ - at)) {
                inflateReset(&z);
            } else {
                finished_ = true;
            }
            continue;
        }
        if (rc == Z_BUF_ERROR && got == 0) {
            const size_t at = static_cast<size_t>(z.next_in - data_);
            if (at >= size_)
                throw FormatError(name_, "gzip", "", "compressed stream is truncated after " + toString(produced_) +
                                                         " decoded bytes");
            continue;
        }
        if (rc != Z_OK) {
            const char* msg = z.msg ? z.msg : "invalid data";
            throw FormatError(name_, "gzip", "", std::string("corrupt compressed data (") + msg + ") after " +
                                                     toString(produced_) + " decoded bytes");
        }
    }
    return done;
}

size_t GzipReader::skip(size_t n) {
    uint8_t buf[16384];
    size_t done = 0;
    while (done < n) {
        const size_t want = std::min(sizeof buf, n - done);
        const size_t got = read(buf, want);
        done += got;
        if (got < want) break;
    }
    return done;
}

void GzipReader::finish() {
    uint8_t buf[16384];
    while (!finished_) read(buf, sizeof buf);
}

void gzipAppend(std::vector<uint8_t>& out, const uint8_t* data, size_t size, int level, const std::string& name) {
    z_stream z{};
    if (deflateInit2(&z, std::clamp(level, 1, 9), Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY) != Z_OK)
        throw Error(name + ": gzip: cannot initialise zlib");
    size_t in = 0;
    int rc = Z_OK;
    do {
        const size_t chunk = std::min<size_t>(size - in, 1u << 30);
        z.next_in = const_cast<Bytef*>(data + in);
        z.avail_in = static_cast<uInt>(chunk);
        in += chunk;
        const int flush = in == size ? Z_FINISH : Z_NO_FLUSH;
        do {
            const size_t old = out.size();
            const size_t room = std::max<size_t>(deflateBound(&z, z.avail_in), 1u << 16);
            out.resize(old + room);
            z.next_out = out.data() + old;
            z.avail_out = static_cast<uInt>(room);
            rc = deflate(&z, flush);
            out.resize(old + room - z.avail_out);
        } while (z.avail_out == 0 || (flush == Z_FINISH && rc != Z_STREAM_END));
    } while (in < size);
    deflateEnd(&z);
}

}  // namespace boldcast

// gzip decoding straight into the caller's buffer, across concatenated members
// (as `cat a.gz b.gz` or pigz/bgzip produce), and gzip encoding of a buffer.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace boldcast {

bool isGzip(const uint8_t* data, size_t size);

// Inflates a whole in-memory gzip stream on demand. Errors (corrupt data,
// truncated stream) throw FormatError with field "gzip" naming `name`.
class GzipReader {
public:
    // releaseConsumed: `data` is a read-only file mapping whose pages may be dropped
    // once inflated, so a large .nii.gz does not count twice in resident memory.
    GzipReader(const uint8_t* data, size_t size, std::string name, bool releaseConsumed = false);
    ~GzipReader();
    GzipReader(const GzipReader&) = delete;
    GzipReader& operator=(const GzipReader&) = delete;

    // Fills up to n bytes; returns fewer only at the end of the last member.
    size_t read(uint8_t* out, size_t n);
    // Discards n bytes; returns how many were discarded.
    size_t skip(size_t n);
    uint64_t position() const { return produced_; }
    // Decodes (and discards) the rest of the stream so that its CRC and length
    // trailers are checked; throws on truncation or corruption.
    void finish();
    // The most bytes the stream could decode to (deflate expands at most ~1032:1),
    // so that a size from an untrusted header is checked before allocating.
    uint64_t maxDecodedSize() const;

private:
    struct State;
    std::unique_ptr<State> state_;
    const uint8_t* data_;
    size_t size_;
    std::string name_;
    uint64_t produced_ = 0;
    bool finished_ = false;
    bool release_ = false;
    size_t released_ = 0;
};

// gzip-encodes `size` bytes at the given level (1..9) into out (appended).
void gzipAppend(std::vector<uint8_t>& out, const uint8_t* data, size_t size, int level, const std::string& name);

}  // namespace boldcast

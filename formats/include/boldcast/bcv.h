// Writing and reading .bcv packed files (layout: boldcast/bcv_layout.h, spec: docs/bcv.md).
//
// The writer streams: the structural volume and its octree first, then one
// time step at a time (a 1200-step run is never in memory at once), then the
// union bounds, the metadata and the section table. The reader maps the file
// (or, in the web player, reads byte ranges as they arrive: BcvBytes), validates
// the header, the table and the metadata at open, and verifies each other
// section's checksum the first time it is used.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "boldcast/bcv_layout.h"
#include "boldcast/bricks.h"
#include "boldcast/error.h"
#include "boldcast/json.h"
#include "boldcast/volume.h"

namespace boldcast {

// A span of a file's bytes.
struct ByteRange {
    uint64_t offset = 0, size = 0;
    bool operator==(const ByteRange& o) const { return offset == o.offset && size == o.size; }
};

// The bytes a range source does not hold yet: the caller fetches them, hands them
// over (BcvRanges::supply) and asks again. Not a fault of the file.
class BytesMissing : public Error {
public:
    BytesMissing(const std::string& name, ByteRange range)
        : Error(name + ": bytes " + std::to_string(range.offset) + ".." + std::to_string(range.offset + range.size) +
                " are not loaded yet"),
          range_(range) {}
    ByteRange range() const { return range_; }

private:
    ByteRange range_;
};

// Where a .bcv's bytes come from: a memory-mapped file, or byte ranges fetched as
// they are needed (BcvRanges). The reader asks for whole sections (and the header
// and the table), never for a span across two of them.
class BcvBytes {
public:
    virtual ~BcvBytes() = default;
    virtual uint64_t size() const = 0;
    // The bytes [offset, offset + size), valid until release() of a range holding
    // them or the source's end. Throws BytesMissing when they are not here.
    virtual const uint8_t* bytes(uint64_t offset, uint64_t size) const = 0;
    virtual bool has(uint64_t offset, uint64_t size) const = 0;
    // Frees the held ranges that lie inside [offset, offset + size) (a mapped file: no-op).
    virtual void release(uint64_t offset, uint64_t size) = 0;
    // The file's sections, once BcvFile::open has read the table (a mapped file ignores them).
    virtual void setSections(const std::vector<bcv::SectionEntry>&) {}
};

// A .bcv arriving in pieces: ranges are copied in as they arrive and kept until
// released. Once the section table is known (setSections, which BcvFile::open
// calls), a supplied range is stored section by section, so that one request
// spanning several sections can later be released one section at a time.
class BcvRanges : public BcvBytes {
public:
    // `size`: the whole file's, from the server (Content-Range) or the File object.
    explicit BcvRanges(uint64_t size) : size_(size) {}
    uint64_t size() const override { return size_; }
    const uint8_t* bytes(uint64_t offset, uint64_t size) const override;
    bool has(uint64_t offset, uint64_t size) const override;
    void release(uint64_t offset, uint64_t size) override;
    // Copies [offset, offset + size); throws Error when it lies outside the file.
    void supply(uint64_t offset, const uint8_t* data, uint64_t size);
    void setSections(const std::vector<bcv::SectionEntry>& sections) override;
    uint64_t heldBytes() const { return held_; }

private:
    const std::vector<uint8_t>* find(uint64_t offset, uint64_t size, uint64_t& start) const;
    void store(uint64_t offset, const uint8_t* data, uint64_t size);
    uint64_t size_ = 0, held_ = 0;
    std::vector<ByteRange> sections_;  // by offset
    std::vector<std::pair<uint64_t, std::vector<uint8_t>>> chunks_;  // by offset
};

enum class BcvStructuralType { UInt8, UInt16 };
enum class BcvActivityType { Int8, Int16 };

const char* bcvCodecName(bcv::Codec c);  // "none", "lz4", "zstd"
bcv::Codec bcvCodecFromName(const std::string& name);

struct BcvWriteOptions {
    bcv::Codec codec = bcv::Codec::Zstd;  // for the activity volumes
    int compressionLevel = 0;             // 0: the codec's default (zstd 3, lz4 HC 9)
    int brickSize = 16;
    BcvActivityType activityType = BcvActivityType::Int16;
};

// One time step quantized, bounded and compressed, ready to append. Encoding
// is the expensive part and is safe to run on many steps in parallel; the
// writer appends in order.
class BcvEncodedStep {
public:
    BcvEncodedStep();
    ~BcvEncodedStep();
    BcvEncodedStep(BcvEncodedStep&&) noexcept;
    BcvEncodedStep& operator=(BcvEncodedStep&&) noexcept;

private:
    friend class BcvWriter;
    struct Data;
    std::unique_ptr<Data> data_;
};

class BcvWriter {
public:
    BcvWriter(std::string path, BcvWriteOptions options = {});
    ~BcvWriter();  // an unfinished file is removed
    BcvWriter(const BcvWriter&) = delete;
    BcvWriter& operator=(const BcvWriter&) = delete;

    // The structural volume, quantized to uint8 when every value is an integer
    // in 0..255, else to uint16 over [min, max]. Optional; call first.
    void setStructural(const FloatVolume& volume);
    // The functional grid and run length. Bricks lie over the structural grid
    // when there is one, else over this grid.
    void beginActivity(const Grid& functional, int64_t timesteps, double trSeconds);
    // One time step's activity on the functional grid (voxelCount floats), in
    // order t = 0, 1, ... Each step is quantized with its own scale
    // (max |value| / 127 or 32767), so q = round(value / scale).
    void addStep(const float* activity, double timeSeconds);
    // The two halves of addStep: encodeStep is const and thread-safe.
    BcvEncodedStep encodeStep(const float* activity) const;
    void addEncodedStep(BcvEncodedStep step, double timeSeconds);
    // Writes the union bounds, the metadata and the table, and renames the
    // file into place. `extra` is an object whose members join the metadata
    // (an "activity" object is merged into the writer's own).
    void finish(const Json& extra);

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

class BcvFile {
public:
    // Maps and validates. Throws FormatError naming the file and the section or field.
    static std::shared_ptr<const BcvFile> open(const std::string& path);
    // The same over any byte source, `name` standing for the path in messages. A
    // range source that lacks the header, the table or the metadata throws
    // BytesMissing naming the range: supply it and open again.
    static std::shared_ptr<const BcvFile> open(std::shared_ptr<BcvBytes> bytes, const std::string& name);
    ~BcvFile();

    const std::string& path() const { return path_; }
    uint16_t major() const { return major_; }
    uint16_t minor() const { return minor_; }
    uint64_t fileSize() const { return size_; }
    const Json& metadata() const { return meta_; }
    const std::vector<bcv::SectionEntry>& sections() const { return sections_; }

    bool hasStructural() const { return hasStructural_; }
    const Grid& structuralGrid() const { return structGrid_; }
    BcvStructuralType structuralType() const { return structType_; }
    double structuralScale() const { return structScale_; }    // original = offset + scale * q
    double structuralOffset() const { return structOffset_; }
    const uint8_t* structuralVoxels() const;  // zero-copy view, checksum verified on first use
    const MinMaxOctree& structuralOctree() const;

    const Grid& functionalGrid() const { return funcGrid_; }
    int64_t timesteps() const { return timesteps_; }
    double trSeconds() const { return tr_; }
    BcvActivityType activityType() const { return actType_; }
    bcv::Codec activityCodec() const { return codec_; }
    const Grid& brickSpace() const { return hasStructural_ ? structGrid_ : funcGrid_; }
    const BrickGrid& bricks() const { return bricks_; }

    const bcv::StepInfo& stepInfo(int64_t t) const;
    const bcv::ActivityBound* stepBounds(int64_t t) const;  // bricks().count() entries
    const bcv::ActivityBound* unionBounds() const;
    // Step t's quantized voxels (int8 or int16): a zero-copy view when stored
    // raw, else decoded into `scratch`. Touches only step t's pages.
    const uint8_t* stepVolume(int64_t t, std::vector<uint8_t>& scratch) const;
    // Dequantized step t (value = scale * q).
    FloatVolume stepActivity(int64_t t) const;
    FloatVolume structuralVolume() const;  // dequantized

    // Verifies every section checksum and that bytes outside sections are zero.
    void verifyChecksums() const;

    // For a byte source that loads on demand. What the first frame needs besides
    // a time step (the structural volume, its octree, the activity union), and a
    // time step's sections (its info and its volume).
    std::vector<ByteRange> staticRanges() const;
    std::vector<ByteRange> stepRanges(int64_t t) const;
    bool stepLoaded(int64_t t) const;
    // Drops step t's bytes from the source; they are verified again when they return.
    // Views of that step (stepVolume, stepBounds) must no longer be in use.
    void releaseStep(int64_t t) const;

private:
    BcvFile() = default;
    const uint8_t* verified(size_t section) const;
    size_t findSection(bcv::SectionKind kind, uint32_t index) const;  // throws when absent

    const uint8_t* at(uint64_t offset, uint64_t size) const { return bytes_->bytes(offset, size); }

    std::string path_;
    std::shared_ptr<BcvBytes> bytes_;
    uint64_t size_ = 0;
    uint16_t major_ = 0, minor_ = 0;
    std::vector<bcv::SectionEntry> sections_;
    std::unique_ptr<std::atomic<bool>[]> verified_;
    Json meta_;
    bool hasStructural_ = false;
    Grid structGrid_, funcGrid_;
    BcvStructuralType structType_ = BcvStructuralType::UInt8;
    double structScale_ = 1.0, structOffset_ = 0.0;
    int64_t timesteps_ = 0;
    double tr_ = 0.0;
    BcvActivityType actType_ = BcvActivityType::Int16;
    bcv::Codec codec_ = bcv::Codec::None;
    BrickGrid bricks_;
    std::vector<size_t> infoSection_, volumeSection_;
    size_t structSection_ = 0, octreeSection_ = 0, unionSection_ = 0;
    mutable std::once_flag octreeOnce_;
    mutable MinMaxOctree octree_;
};

// The invariants `boldcast verify` checks beyond checksums: brick ranges bound
// the voxels they claim, octree levels bound their children, per-step and union
// activity bounds hold. Throws FormatError naming the first violation.
void verifyBcvInvariants(const BcvFile& file);

// `boldcast info FILE.bcv --json`.
Json bcvInfoJson(const BcvFile& file);

}  // namespace boldcast

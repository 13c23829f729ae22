// Writing and reading .bcv packed files (layout: boldcast/bcv_layout.h, spec: docs/bcv.md).
//
// The writer streams: the structural volume and its octree first, then one
// time step at a time (a 1200-step run is never in memory at once), then the
// union bounds, the metadata and the section table. The reader maps the file,
// validates the header, the table and the metadata at open, and verifies each
// other section's checksum the first time it is used.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "boldcast/bcv_layout.h"
#include "boldcast/bricks.h"
#include "boldcast/json.h"
#include "boldcast/volume.h"

namespace boldcast {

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

private:
    BcvFile() = default;
    const uint8_t* verified(size_t section) const;
    size_t findSection(bcv::SectionKind kind, uint32_t index) const;  // throws when absent

    std::string path_;
    std::shared_ptr<const void> map_;
    const uint8_t* data_ = nullptr;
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

// The .bcv packed file: byte layout, version 1.0. All integers and floats are
// little-endian; every offset is from the start of the file. The full prose
// spec, with the metadata keys, is docs/bcv.md; this header is the contract the
// reader, the writer and the offsets test share.
//
//  File
//  ┌──────────────────────────────────────────────────────────────────────────┐
//  │ 0      FileHeader (64 bytes)                                             │
//  │ 64     zero padding to the first section                                 │
//  │ ...    sections, each starting on a 64-byte boundary; bulk voxel data    │
//  │        (STRUCTURAL, ACTIVITY_VOLUME) on a 4096-byte boundary so a page-  │
//  │        aligned mmap view can be handed to glTexImage3D as it is          │
//  │ T      section table: section_count × SectionEntry (64 bytes each),      │
//  │        T a multiple of 64; the table is written last (streaming writer)  │
//  │ T+64n  end of file (file_size)                                           │
//  └──────────────────────────────────────────────────────────────────────────┘
//  Bytes between sections are zero (verify checks this, so that no byte of a
//  valid file is outside a checksum or a check).
//
//  FileHeader                              SectionEntry
//  off size field                          off size field
//    0   8  magic "\x89BCV\r\n\x1a\n"        0   4  kind (SectionKind)
//    8   2  major version (1)                4   4  index (time step, else 0)
//   10   2  minor version (0)                8   8  offset
//   12   4  header_size (64)                16   8  size (stored bytes)
//   16   8  file_size                       24   8  raw_size (decoded bytes)
//   24   8  table_offset                    32   4  codec (Codec)
//   32   4  section_count                   36   4  crc32 of the stored bytes
//   36   4  section_entry_size (64)         40  24  reserved (0)
//   40   4  table_crc32 (of the table)
//   44   4  flags (0)
//   48  12  reserved (0)
//   60   4  header_crc32 (of bytes 0..59)
//
//  Sections (kinds):
//   1 METADATA         JSON (UTF-8): grids, affines, TR, units, quantization,
//                      provenance, display defaults. Exactly one.
//   2 STRUCTURAL       nx·ny·nz voxels, i fastest, uint8 or uint16 (metadata
//                      structural.dtype); original = offset + scale·q. 4 KiB aligned.
//   3 STRUCT_OCTREE    OctreeHeader (16 + 32·levels bytes, padded to 64), then
//                      per level L a nx_L·ny_L·nz_L array of MinMax16 (i fastest)
//                      at the level's data_offset (from the section start).
//                      Level 0 is the bricks: min/max of the quantized voxels
//                      over the brick plus a 1-voxel apron (clamped to the
//                      volume), so it bounds every trilinear sample inside the
//                      brick; level L+1 brick (x,y,z) bounds level L bricks
//                      (2x..2x+1, 2y..2y+1, 2z..2z+1).
//   4 ACTIVITY_INFO    one per time step (index = t): StepInfo (64 bytes), then
//                      brick_count × ActivityBound (i fastest over the brick grid).
//   5 ACTIVITY_VOLUME  one per time step (index = t): the functional grid's
//                      nx·ny·nz voxels, int8 or int16 (metadata activity.dtype),
//                      value = StepInfo.scale · q; stored raw or compressed
//                      (codec), raw_size always the decoded byte count. 4 KiB aligned.
//   6 ACTIVITY_UNION   brick_count × ActivityBound: the union over all steps.
//  A reader skips kinds it does not know when the file's minor version is newer.
#pragma once

#include <cstddef>
#include <cstdint>

namespace boldcast::bcv {

constexpr uint8_t kMagic[8] = {0x89, 'B', 'C', 'V', '\r', '\n', 0x1a, '\n'};
constexpr uint16_t kMajor = 1;
constexpr uint16_t kMinor = 0;
constexpr uint64_t kSectionAlign = 64;
constexpr uint64_t kBulkAlign = 4096;
constexpr int kMaxOctreeLevels = 16;
// Largest grid the format accepts: each axis ≤ 2048 voxels (the 3D texture size
// every GL 3.3 driver we target, llvmpipe included, supports) and at most 2^31
// voxels (so 32-bit voxel indices in the renderers cannot overflow).
constexpr int64_t kMaxAxis = 2048;
constexpr uint64_t kMaxVoxels = uint64_t(1) << 31;
constexpr int64_t kMaxTimesteps = 100000;

enum class SectionKind : uint32_t {
    Metadata = 1,
    Structural = 2,
    StructOctree = 3,
    ActivityInfo = 4,
    ActivityVolume = 5,
    ActivityUnion = 6,
};

enum class Codec : uint32_t { None = 0, Lz4 = 1, Zstd = 2 };

struct FileHeader {
    uint8_t magic[8];
    uint16_t major;
    uint16_t minor;
    uint32_t headerSize;
    uint64_t fileSize;
    uint64_t tableOffset;
    uint32_t sectionCount;
    uint32_t sectionEntrySize;
    uint32_t tableCrc32;
    uint32_t flags;
    uint8_t reserved[12];
    uint32_t headerCrc32;
};

struct SectionEntry {
    uint32_t kind;
    uint32_t index;
    uint64_t offset;
    uint64_t size;
    uint64_t rawSize;
    uint32_t codec;
    uint32_t crc32;
    uint8_t reserved[24];
};

struct OctreeLevel {
    uint32_t dims[3];  // bricks along i, j, k at this level
    uint32_t reserved;
    uint64_t dataOffset;  // from the start of the section
    uint64_t count;       // dims[0]·dims[1]·dims[2]
};

struct OctreeHeader {
    uint32_t brickSize;  // voxels per brick edge at level 0
    uint32_t levelCount;
    uint32_t reserved[2];
    // followed by levelCount OctreeLevel entries
};

struct MinMax16 {
    uint16_t min;
    uint16_t max;
};

struct StepInfo {
    uint32_t timeIndex;
    uint32_t brickCount;
    double timeSeconds;
    float scale;     // value = scale · q
    float maxValue;  // largest positive value in the step (0 if none)
    float minValue;  // most negative value in the step (0 if none)
    uint32_t nonzero;
    uint8_t reserved[32];
};

// Activity bounds of one brick: what any trilinear sample inside the brick can
// see. Always posMax ≥ 0 ≥ negMin (activity is 0 outside the functional grid).
struct ActivityBound {
    float posMax;
    float negMin;
};

static_assert(sizeof(FileHeader) == 64, "FileHeader is 64 bytes");
static_assert(offsetof(FileHeader, major) == 8 && offsetof(FileHeader, minor) == 10 &&
                  offsetof(FileHeader, headerSize) == 12 && offsetof(FileHeader, fileSize) == 16 &&
                  offsetof(FileHeader, tableOffset) == 24 && offsetof(FileHeader, sectionCount) == 32 &&
                  offsetof(FileHeader, sectionEntrySize) == 36 && offsetof(FileHeader, tableCrc32) == 40 &&
                  offsetof(FileHeader, flags) == 44 && offsetof(FileHeader, reserved) == 48 &&
                  offsetof(FileHeader, headerCrc32) == 60,
              "FileHeader offsets as drawn above");
static_assert(sizeof(SectionEntry) == 64, "SectionEntry is 64 bytes");
static_assert(offsetof(SectionEntry, index) == 4 && offsetof(SectionEntry, offset) == 8 &&
                  offsetof(SectionEntry, size) == 16 && offsetof(SectionEntry, rawSize) == 24 &&
                  offsetof(SectionEntry, codec) == 32 && offsetof(SectionEntry, crc32) == 36 &&
                  offsetof(SectionEntry, reserved) == 40,
              "SectionEntry offsets as drawn above");
static_assert(sizeof(OctreeHeader) == 16 && sizeof(OctreeLevel) == 32, "octree header sizes");
static_assert(offsetof(OctreeLevel, dataOffset) == 16 && offsetof(OctreeLevel, count) == 24, "OctreeLevel offsets");
static_assert(sizeof(MinMax16) == 4 && sizeof(ActivityBound) == 8, "bound sizes");
static_assert(sizeof(StepInfo) == 64, "StepInfo is 64 bytes");
static_assert(offsetof(StepInfo, timeSeconds) == 8 && offsetof(StepInfo, scale) == 16 &&
                  offsetof(StepInfo, maxValue) == 20 && offsetof(StepInfo, minValue) == 24 &&
                  offsetof(StepInfo, nonzero) == 28 && offsetof(StepInfo, reserved) == 32,
              "StepInfo offsets");

}  // namespace boldcast::bcv

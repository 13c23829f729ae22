// OpenVDB (.vdb) output for Blender, Houdini and other VDB tools, and the
// reader that densifies our own files back to the exact original grids.
//
// File layout (one .vdb file):
//   file metadata  boldcast_provenance (string: the provenance JSON, compact dump)
//                  boldcast_version    (string: the boldcast version that wrote it)
//   FloatGrid "structural"                    (optional)
//   FloatGrid "activity_0000", "activity_0001", ... named by time index
//             (4 digits, more when needed), in ascending time order.
// In a sequence directory (VdbSequenceWriter) each file holds one grid named
// "activity" (so viewers see one animated grid) or, in structural.vdb, "structural".
//
// Every grid: background 0, grid class fog volume (GRID_FOG_VOLUME), a linear
// transform equal to the volume's index->world affine (voxel centres at integer
// index coordinates, as in NIfTI, so no half-voxel shift; shears and flips
// kept), and metadata
//   dims                     Vec3i: the dense grid extent (the sparse bbox loses it)
//   boldcast_index_to_world  Mat4d: the same affine bit for bit, in OpenVDB's
//                            row-vector layout (the transpose of our Mat4; OpenVDB's map
//                            simplification may round a diagonal affine's last bits);
//                            the reader uses it only while it agrees with the transform
//   time_index (int64), time_seconds (double)   on activity grids only.
//
// Which voxels are active (stored); all others read back as 0 (the background):
//   structural: value > activeAbove. Values <= activeAbove come back as 0.
//   activity:   value != 0.
//   NaN is never active (reads back as 0); +-Inf is stored as is; an active
//   -0.0 (structural with activeAbove < 0) is stored as +0.0. Every other active
//   value comes back bit for bit. The trees are pruned to their minimal form.
//
// Output goes to a temporary name in the destination folder, renamed into place
// when complete, so a failure leaves no partial file. Identical inputs give
// byte-identical files: OpenVDB stamps each file header with a random UUID, which
// the writer replaces with one derived from the file's content.
//
// Errors are boldcast::Error / FormatError / IoError naming the file (and the grid);
// OpenVDB's own exceptions are wrapped the same way.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "boldcast/json.h"
#include "boldcast/volume.h"

namespace boldcast {

struct VdbActivityStep {
    int64_t timeIndex = 0;
    double timeSeconds = 0.0;
    FloatVolume volume;
};

struct VdbContent {
    bool hasStructural = false;
    FloatVolume structural;                 // empty unless hasStructural
    std::vector<VdbActivityStep> activity;  // ascending time index
    Json provenance;                        // null when the file carries none
};

// Collects grids (kept sparse in memory) and writes them as one .vdb file.
class VdbWriter {
public:
    VdbWriter(std::string path, Json provenance);
    ~VdbWriter();
    VdbWriter(VdbWriter&&) noexcept;
    VdbWriter& operator=(VdbWriter&&) noexcept;
    VdbWriter(const VdbWriter&) = delete;
    VdbWriter& operator=(const VdbWriter&) = delete;

    // At most once. Voxels with value > activeAbove become active; activeAbove must not be NaN.
    void setStructural(const FloatVolume& volume, float activeAbove);
    // Time indexes must be >= 0 and strictly increasing. Voxels != 0 (and not NaN) become active.
    void addActivityStep(int64_t timeIndex, double timeSeconds, const FloatVolume& volume);
    // Writes the file (temporary name + rename). The writer may write again afterwards.
    void write() const;

    const std::string& path() const;

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

// Streams a sequence into a directory (created when missing), one file per call,
// written as it comes (nothing is kept in memory):
//   DIR/structural.vdb          grid "structural"
//   DIR/activity_0001.vdb ...   grid "activity", frame number = time index + 1
// Every file carries the provenance and version metadata.
class VdbSequenceWriter {
public:
    VdbSequenceWriter(std::string directory, Json provenance);

    // At most once; returns the path written.
    std::string writeStructural(const FloatVolume& volume, float activeAbove);
    // Time indexes must be >= 0 and strictly increasing; returns the path written.
    std::string writeStep(int64_t timeIndex, double timeSeconds, const FloatVolume& volume);

    const std::string& directory() const { return directory_; }

private:
    std::string directory_;
    Json provenance_;
    bool wroteStructural_ = false;
    int64_t lastTimeIndex_ = -1;
};

// "activity_0007" for time index 7 (4 digits, more when needed).
std::string vdbActivityGridName(int64_t timeIndex);
// "activity_0008.vdb" for time index 7 (the frame number is timeIndex + 1).
std::string vdbSequenceFileName(int64_t timeIndex);

// Reads a file written by VdbWriter or VdbSequenceWriter (a sequence file gives one
// activity step) back into dense volumes on the exact original grids. Grids whose
// names are not ours are ignored; a file with none of ours is an error, as are our
// grids with another value type, missing dims or time metadata, non-linear
// transforms, or active voxels outside dims.
VdbContent readVdb(const std::string& path);

// A summary of any .vdb file for `boldcast info FILE.vdb --json`: file version and
// metadata (provenance parsed back to JSON when it parses), and per grid its name,
// value type, class, active voxel count, index->world transform (4x4, row-major,
// column vectors as in our Mat4, or null when not linear), active index bbox
// ({"min","max"} inclusive, null when empty) and all its metadata.
Json vdbInfoJson(const std::string& path);

}  // namespace boldcast

// NIfTI-1, NIfTI-2 and Analyze 7.5 reading and writing.
//
// Reading is strict (every header field that decides how bytes are interpreted
// is validated, with errors naming file, field and value) and fast: an
// uncompressed single file is memory-mapped and its voxels are never copied; a
// gzip file is inflated in large blocks straight into the final voxel buffer,
// concatenated gzip members included. Orientation follows nibabel's
// get_best_affine: sform if sform_code > 0, else qform if qform_code > 0, else
// the pixdim fallback (x flipped, origin at the volume centre).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "boldcast/affine.h"

namespace boldcast {

enum class NiftiFormat { Nifti1, Nifti2, Analyze75 };
enum class ByteOrder { Little, Big };

// Datatypes by their NIfTI codes. Complex types are read (two components per
// voxel, real then imaginary); scalar conversion of a complex voxel gives its
// magnitude. float128, complex256 and binary (code 1) are rejected.
enum class DataType : int16_t {
    UInt8 = 2,
    Int16 = 4,
    Int32 = 8,
    Float32 = 16,
    Complex64 = 32,
    Float64 = 64,
    RGB24 = 128,
    Int8 = 256,
    UInt16 = 512,
    UInt32 = 768,
    Int64 = 1024,
    UInt64 = 1280,
    Complex128 = 1792,
    RGBA32 = 2304,
};

const char* dataTypeName(DataType t);  // "uint8", "int16", ..., "rgb24", "complex64"
// Parses a name as printed by dataTypeName. Throws boldcast::Error on an unknown name.
DataType dataTypeFromName(const std::string& name);
int bytesPerVoxel(DataType t);         // 1 for uint8, 3 for rgb24, 16 for complex128
int componentsPerVoxel(DataType t);    // 1, or 2 (complex), 3 (rgb24), 4 (rgba32)
int bytesPerComponent(DataType t);     // the unit that byte swapping works on
bool isComplex(DataType t);
bool isColour(DataType t);             // rgb24 and rgba32: never scaled, never swapped

const char* formatName(NiftiFormat f);  // "nifti1", "nifti2", "analyze75"
// xyzt_units decoded: "unknown", "m", "mm", "um" / "s", "ms", "us", "hz", "ppm", "rad/s".
const char* spaceUnitName(int xyztUnits);
const char* timeUnitName(int xyztUnits);

// An allocator that leaves elements uninitialised when a vector grows: voxel
// buffers are written in full right after, so zero-filling hundreds of
// megabytes first would only cost time.
template <class T>
struct UninitializedAllocator : std::allocator<T> {
    template <class U>
    struct rebind {
        using other = UninitializedAllocator<U>;
    };
    UninitializedAllocator() = default;
    template <class U>
    UninitializedAllocator(const UninitializedAllocator<U>&) noexcept {}
    template <class U>
    void construct(U* p) noexcept {
        ::new (static_cast<void*>(p)) U;
    }
    template <class U, class... Args>
    void construct(U* p, Args&&... args) {
        ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
    }
};
using FloatBuffer = std::vector<float, UninitializedAllocator<float>>;

struct NiftiExtension {
    int32_t code = 0;
    int32_t size = 0;           // esize as stored: 8 header bytes + content
    std::vector<uint8_t> data;  // esize - 8 content bytes
};

struct NiftiHeader {
    NiftiFormat format = NiftiFormat::Nifti1;
    ByteOrder byteOrder = ByteOrder::Little;

    int ndim = 0;                    // dim[0], 1..7
    std::array<int64_t, 7> dims{};   // dim[1..7]; entries past ndim are 1
    std::array<double, 8> pixdim{};  // pixdim[0..7] as stored (pixdim[0] is qfac)
    DataType datatype = DataType::UInt8;
    int bitpix = 8;

    int64_t voxOffset = 0;  // effective offset of the voxels in the data file
    double sclSlope = 0.0;  // as stored; see hasScaling()
    double sclInter = 0.0;
    double calMin = 0.0, calMax = 0.0;

    int intentCode = 0;
    std::array<double, 3> intentP{};
    std::string intentName;
    std::string description;  // descrip
    std::string auxFile;

    int xyztUnits = 0;
    double toffset = 0.0;
    double sliceDuration = 0.0;
    int sliceCode = 0;
    int64_t sliceStart = 0, sliceEnd = 0;
    int dimInfo = 0;

    int qformCode = 0, sformCode = 0;
    double quaternB = 0, quaternC = 0, quaternD = 0;
    double qoffsetX = 0, qoffsetY = 0, qoffsetZ = 0;
    std::array<std::array<double, 4>, 3> srow{};  // srow_x, srow_y, srow_z

    std::vector<NiftiExtension> extensions;
    std::vector<std::string> warnings;  // non-fatal oddities met while reading

    // Slope applies only when finite and non-zero, and never to colour data.
    bool hasScaling() const;
    double slope() const { return hasScaling() ? sclSlope : 1.0; }
    double inter() const { return hasScaling() ? sclInter : 0.0; }

    uint64_t voxelsPerVolume() const;  // dims[0]*dims[1]*dims[2]
    uint64_t voxelCount() const;       // product of dim[1..ndim]
    uint64_t dataBytes() const;        // voxelCount() * bytesPerVoxel
    int64_t timepoints() const;        // dim[4] (1 when ndim < 4)

    Mat4 qformAffine() const;      // from the quaternion, qfac from pixdim[0] (0 -> 1)
    Mat4 sformAffine() const;      // srow rows
    Mat4 pixdimAffine() const;     // nibabel's base affine
    Mat4 bestAffine() const;       // as nibabel's get_best_affine
    const char* affineSource() const;  // "sform" | "qform" | "pixdim"

    // TR in seconds from pixdim[4] and the time unit; -1 when not 4D or not a time unit.
    double trSeconds() const;
};

// The image: a header plus its voxels. Voxels are either a view into a
// memory-mapped file (kept alive by this object) or an owned buffer; either
// way they are in the file's byte order until toNativeByteOrder() is called.
class NiftiImage {
public:
    NiftiImage() = default;
    NiftiImage(NiftiHeader header, std::vector<uint8_t> nativeVoxels);  // owned, native order

    NiftiHeader header;
    std::string headerPath;  // the file the header came from
    std::string dataPath;    // the file the voxels came from (same for .nii)

    const uint8_t* bytes() const { return data_; }  // voxel bytes as stored
    size_t byteCount() const { return size_; }
    bool isMapped() const { return mapped_; }
    // True when the stored byte order differs from this machine's and the
    // datatype has multi-byte components.
    bool needsSwap() const;
    // Makes bytes() native order (copies a mapped view first if it must swap).
    void toNativeByteOrder();

    uint64_t voxelCount() const { return header.voxelCount(); }
    // One stored component (component 0 for scalars), byte-swapped, unscaled.
    double rawValue(uint64_t voxel, int component = 0) const;
    // The scaled scalar value: slope*raw+inter; complex -> magnitude of the
    // scaled components. Colour voxels have no scalar value: throws boldcast::Error.
    double value(uint64_t voxel) const;
    // Scaled values of voxels [first, first+count) into out, for scalar types.
    void valuesToFloat(float* out, uint64_t first, uint64_t count) const;
    void valuesToDouble(double* out, uint64_t first, uint64_t count) const;
    FloatBuffer toFloat32() const;
    // Makes the voxels an owned buffer in native order (copying a mapped view once), so that
    // storeValues can write them.
    void makeWritable();
    // Stores scaled values into voxels [first, first + count) of a scalar image: the inverse of
    // valuesToFloat, raw = (v - inter) / slope, rounded to nearest for integer types and held to
    // the type's range. Needs makeWritable() first; calls on disjoint ranges may run at once.
    // Returns how many values lay outside the type's range (a non-finite value counts too and
    // stores 0 for an integer type).
    uint64_t storeValues(const float* in, uint64_t first, uint64_t count);

    // Internal: used by the reader.
    void setMapped(std::shared_ptr<const void> owner, const uint8_t* data, size_t size);
    void setOwned(std::vector<uint8_t> data, bool native);

private:
    std::shared_ptr<const void> owner_;
    std::vector<uint8_t> owned_;
    const uint8_t* data_ = nullptr;
    size_t size_ = 0;
    bool mapped_ = false;
    bool native_ = false;  // bytes() already in this machine's order
};

struct NiftiReadOptions {
    bool headerOnly = false;  // parse and validate the header, extensions included; no voxels
};

// Reads .nii, .nii.gz, .hdr/.img pairs (either name given, each optionally
// gzipped; compression is detected from content, not the name) and Analyze 7.5.
NiftiImage readNifti(const std::string& path, const NiftiReadOptions& options = {});
NiftiHeader readNiftiHeader(const std::string& path);

// Parses an in-memory single-file image (plain or gzip). `name` is used in errors.
// The fuzz target and tests use it; the bytes must outlive nothing (they are copied).
NiftiImage readNiftiFromMemory(const uint8_t* bytes, size_t size, const std::string& name);

struct NiftiWriteOptions {
    NiftiFormat format = NiftiFormat::Nifti1;  // Nifti1 or Nifti2
    ByteOrder byteOrder = ByteOrder::Little;
    int gzipLevel = 6;  // used when the name ends in .gz
};

// Writes `image` (voxels in native order, header fields describing them) to
// path: .nii, .nii.gz, .hdr/.img or .hdr.gz/.img.gz by name. The header's
// affines are written as stored in it; use setAffine() to set both forms.
// Output goes to temporary names renamed into place when complete.
void writeNifti(const std::string& path, const NiftiImage& image, const NiftiWriteOptions& options = {});

// Writes a NIfTI file one volume at a time (a 3.7 GB float32 4D result never
// has to be in memory). The header (dims included) is fixed up front; after
// exactly dims[3]·dims[4]·... volumes, commit() renames the file into place.
// Destroyed before commit(), it leaves nothing behind.
class NiftiStreamWriter {
public:
    NiftiStreamWriter(const std::string& path, const NiftiHeader& header, const NiftiWriteOptions& options = {});
    ~NiftiStreamWriter();
    NiftiStreamWriter(const NiftiStreamWriter&) = delete;
    NiftiStreamWriter& operator=(const NiftiStreamWriter&) = delete;
    // One 3D volume of native-order voxels (voxelsPerVolume · bytesPerVoxel bytes).
    void writeVolume(const void* nativeVoxels);
    void commit();

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

// Sets sform (code) and qform (code) from an affine. The qform keeps the
// rotation part nearest to the affine's (shears cannot be represented there).
void setAffine(NiftiHeader& header, const Mat4& affine, int sformCode = 2, int qformCode = 2);

// A fresh header for a volume of the given dims and datatype (pixdim 1, identity affine).
NiftiHeader makeHeader(const std::vector<int64_t>& dims, DataType type);

// Orientation of each voxel axis, as nibabel's io_orientation: for axis i,
// worldAxis[i] in {0:R/L, 1:A/P, 2:S/I} and flip[i] true when the axis runs
// toward L, P or I.
struct AxisOrientation {
    std::array<int, 3> worldAxis{};
    std::array<bool, 3> flip{};
    std::string code() const;  // e.g. "RAS", "LPI"
};
AxisOrientation axisOrientation(const Mat4& affine);

// Permutes and flips the first three voxel axes so that i -> Right,
// j -> Anterior, k -> Superior, updating the affine (both forms). Other axes
// (time, ...) keep their order. The result owns native-order voxels.
NiftiImage reorientToRAS(const NiftiImage& image);

}  // namespace boldcast

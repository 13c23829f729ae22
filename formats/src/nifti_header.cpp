// Datatype tables and the header's derived quantities (affines, units, sizes).
#include <cmath>
#include <cstring>

#include "boldcast/error.h"
#include "boldcast/nifti.h"

namespace boldcast {

namespace {

struct TypeInfo {
    DataType type;
    const char* name;
    int bytes;
    int components;
};

constexpr TypeInfo kTypes[] = {
    {DataType::UInt8, "uint8", 1, 1},         {DataType::Int8, "int8", 1, 1},
    {DataType::Int16, "int16", 2, 1},         {DataType::UInt16, "uint16", 2, 1},
    {DataType::Int32, "int32", 4, 1},         {DataType::UInt32, "uint32", 4, 1},
    {DataType::Int64, "int64", 8, 1},         {DataType::UInt64, "uint64", 8, 1},
    {DataType::Float32, "float32", 4, 1},     {DataType::Float64, "float64", 8, 1},
    {DataType::RGB24, "rgb24", 3, 3},         {DataType::RGBA32, "rgba32", 4, 4},
    {DataType::Complex64, "complex64", 8, 2}, {DataType::Complex128, "complex128", 16, 2},
};

const TypeInfo& info(DataType t) {
    for (const auto& i : kTypes)
        if (i.type == t) return i;
    throw Error("unknown datatype code " + toString(static_cast<int>(t)));
}

}  // namespace

const char* dataTypeName(DataType t) { return info(t).name; }
int bytesPerVoxel(DataType t) { return info(t).bytes; }
int componentsPerVoxel(DataType t) { return info(t).components; }
int bytesPerComponent(DataType t) { return info(t).bytes / info(t).components; }
bool isComplex(DataType t) { return t == DataType::Complex64 || t == DataType::Complex128; }
bool isColour(DataType t) { return t == DataType::RGB24 || t == DataType::RGBA32; }

DataType dataTypeFromName(const std::string& name) {
    for (const auto& i : kTypes)
        if (name == i.name) return i.type;
    throw Error("unknown datatype name '" + name + "'");
}

const char* formatName(NiftiFormat f) {
    switch (f) {
        case NiftiFormat::Nifti1: return "nifti1";
        case NiftiFormat::Nifti2: return "nifti2";
        case NiftiFormat::Analyze75: return "analyze75";
    }
    return "unknown";
}

const char* spaceUnitName(int xyztUnits) {
    switch (xyztUnits & 0x07) {
        case 1: return "m";
        case 2: return "mm";
        case 3: return "um";
        default: return "unknown";
    }
}

const char* timeUnitName(int xyztUnits) {
    switch (xyztUnits & 0x38) {
        case 8: return "s";
        case 16: return "ms";
        case 24: return "us";
        case 32: return "hz";
        case 40: return "ppm";
        case 48: return "rad/s";
        default: return "unknown";
    }
}

bool NiftiHeader::hasScaling() const {
    return format != NiftiFormat::Analyze75 && !isColour(datatype) && std::isfinite(sclSlope) && sclSlope != 0.0 &&
           std::isfinite(sclInter);
}

uint64_t NiftiHeader::voxelsPerVolume() const {
    return static_cast<uint64_t>(dims[0]) * static_cast<uint64_t>(dims[1]) * static_cast<uint64_t>(dims[2]);
}

uint64_t NiftiHeader::voxelCount() const {
    uint64_t n = 1;
    for (int i = 0; i < ndim; ++i) n *= static_cast<uint64_t>(dims[i]);
    return n;
}

uint64_t NiftiHeader::dataBytes() const { return voxelCount() * static_cast<uint64_t>(bytesPerVoxel(datatype)); }

int64_t NiftiHeader::timepoints() const { return ndim >= 4 ? dims[3] : 1; }

Mat4 NiftiHeader::sformAffine() const {
    Mat4 m = identity4();
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 4; ++j) m[i][j] = srow[i][j];
    return m;
}

Mat4 NiftiHeader::qformAffine() const {
    // As nifti1_io's quatern_to_mat44: a from b,c,d (a = 0 when b²+c²+d² > 1,
    // then b,c,d renormalised); qfac from pixdim[0], anything but -1 meaning 1.
    double b = quaternB, c = quaternC, d = quaternD;
    double a = 1.0 - (b * b + c * c + d * d);
    if (a < 1.e-7) {
        a = 1.0 / std::sqrt(b * b + c * c + d * d);
        b *= a;
        c *= a;
        d *= a;
        a = 0.0;
    } else {
        a = std::sqrt(a);
    }
    const double xd = pixdim[1] > 0 ? pixdim[1] : 1.0;
    const double yd = pixdim[2] > 0 ? pixdim[2] : 1.0;
    double zd = pixdim[3] > 0 ? pixdim[3] : 1.0;
    if (pixdim[0] < 0) zd = -zd;
    Mat4 m = identity4();
    m[0][0] = (a * a + b * b - c * c - d * d) * xd;
    m[0][1] = 2 * (b * c - a * d) * yd;
    m[0][2] = 2 * (b * d + a * c) * zd;
    m[1][0] = 2 * (b * c + a * d) * xd;
    m[1][1] = (a * a + c * c - b * b - d * d) * yd;
    m[1][2] = 2 * (c * d - a * b) * zd;
    m[2][0] = 2 * (b * d - a * c) * xd;
    m[2][1] = 2 * (c * d + a * b) * yd;
    m[2][2] = (a * a + d * d - c * c - b * b) * zd;
    m[0][3] = qoffsetX;
    m[1][3] = qoffsetY;
    m[2][3] = qoffsetZ;
    return m;
}

Mat4 NiftiHeader::pixdimAffine() const {
    // nibabel's shape_zoom_affine: x flipped (radiological storage assumed),
    // origin at the centre voxel.
    Mat4 m = identity4();
    for (int i = 0; i < 3; ++i) {
        const double n = i < ndim ? static_cast<double>(dims[i]) : 1.0;
        double zoom = i < ndim ? pixdim[i + 1] : 1.0;
        if (i == 0) zoom = -zoom;
        m[i][i] = zoom;
        m[i][3] = -((n - 1.0) / 2.0) * zoom;
    }
    return m;
}

const char* NiftiHeader::affineSource() const {
    if (format != NiftiFormat::Analyze75) {
        if (sformCode > 0) return "sform";
        if (qformCode > 0) return "qform";
    }
    return "pixdim";
}

Mat4 NiftiHeader::bestAffine() const {
    const char* s = affineSource();
    if (std::strcmp(s, "sform") == 0) return sformAffine();
    if (std::strcmp(s, "qform") == 0) return qformAffine();
    return pixdimAffine();
}

double NiftiHeader::trSeconds() const {
    if (ndim < 4) return -1.0;
    const double v = pixdim[4];
    switch (xyztUnits & 0x38) {
        case 8: return v;
        case 16: return v * 1e-3;
        case 24: return v * 1e-6;
        case 0: return v;  // unknown unit: seconds by convention (as nibabel/FSL assume)
        default: return -1.0;
    }
}

NiftiHeader makeHeader(const std::vector<int64_t>& dims, DataType type) {
    if (dims.empty() || dims.size() > 7) throw Error("makeHeader: need 1..7 dims, got " + toString(dims.size()));
    NiftiHeader h;
    h.ndim = static_cast<int>(dims.size());
    h.dims.fill(1);
    for (size_t i = 0; i < dims.size(); ++i) {
        if (dims[i] <= 0) throw Error("makeHeader: dim[" + toString(i + 1) + "] = " + toString(dims[i]) + " must be > 0");
        h.dims[i] = dims[i];
    }
    h.pixdim.fill(1.0);
    h.datatype = type;
    h.bitpix = bytesPerVoxel(type) * 8;
    h.sclSlope = 1.0;
    h.sclInter = 0.0;
    h.xyztUnits = 2 | (h.ndim >= 4 ? 8 : 0);  // mm, and seconds when there is a time axis
    h.sformCode = 0;
    h.qformCode = 0;
    h.srow = {{{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}}};
    return h;
}

}  // namespace boldcast

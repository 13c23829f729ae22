// writeNifti -> readNifti round trips on generated fixtures: every datatype x
// both byte orders x NIfTI-1/NIfTI-2 x (.nii, .nii.gz, .hdr/.img, .hdr.gz/.img.gz),
// with extreme values compared exactly (bitwise for floats), header fields,
// affines, scaling, byte order conversion, the bytes actually on disk and
// multi-member gzip input.
#include <catch2/catch.hpp>

#include <zlib.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "boldcast/affine.h"
#include "boldcast/error.h"
#include "boldcast/nifti.h"
#include "test_paths.h"

namespace {

using namespace boldcast;
namespace fs = std::filesystem;

// ---------------------------------------------------------------- helpers

bool hostIsBig() {
    const uint16_t one = 1;
    uint8_t first = 0;
    std::memcpy(&first, &one, 1);
    return first == 0;
}

std::vector<uint8_t> readFileBytes(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    REQUIRE(in.good());
    return std::vector<uint8_t>((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void writeFileBytes(const std::string& path, const std::vector<uint8_t>& bytes) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    REQUIRE(out.good());
}

// The decompressed content of a file (plain files pass through: gzread is transparent).
std::vector<uint8_t> gunzipFile(const std::string& path) {
    gzFile f = gzopen(path.c_str(), "rb");
    REQUIRE(f != nullptr);
    std::vector<uint8_t> out;
    uint8_t buf[65536];
    for (;;) {
        const int n = gzread(f, buf, sizeof buf);
        REQUIRE(n >= 0);
        if (n == 0) break;
        out.insert(out.end(), buf, buf + n);
    }
    gzclose(f);
    return out;
}

// One complete gzip member (deflate with a gzip wrapper: windowBits 15 + 16).
std::vector<uint8_t> gzipMember(const uint8_t* data, size_t size) {
    z_stream zs{};
    REQUIRE(deflateInit2(&zs, 6, Z_DEFLATED, 31, 8, Z_DEFAULT_STRATEGY) == Z_OK);
    std::vector<uint8_t> out(deflateBound(&zs, static_cast<uLong>(size)) + 64);
    zs.next_in = const_cast<Bytef*>(data);
    zs.avail_in = static_cast<uInt>(size);
    zs.next_out = out.data();
    zs.avail_out = static_cast<uInt>(out.size());
    REQUIRE(deflate(&zs, Z_FINISH) == Z_STREAM_END);
    out.resize(zs.total_out);
    deflateEnd(&zs);
    return out;
}

double f32(double x) { return static_cast<double>(static_cast<float>(x)); }

template <class T>
T fromBits(uint64_t bits) {
    T v;
    if constexpr (sizeof(T) == 4) {
        const uint32_t b = static_cast<uint32_t>(bits);
        std::memcpy(&v, &b, 4);
    } else {
        std::memcpy(&v, &bits, 8);
    }
    return v;
}

struct Container {
    const char* name;
    const char* ext;  // the name passed to writeNifti/readNifti
    const char* dataExt;
    bool gzip;
    bool pair;
};

const Container kNii{"nii", ".nii", ".nii", false, false};
const Container kNiiGz{"nii.gz", ".nii.gz", ".nii.gz", true, false};
const Container kPair{"hdr/img", ".hdr", ".img", false, true};
const Container kPairGz{"hdr.gz/img.gz", ".hdr.gz", ".img.gz", true, true};

const std::vector<DataType> kAllTypes = {
    DataType::UInt8,   DataType::Int8,    DataType::Int16, DataType::UInt16,    DataType::Int32,
    DataType::UInt32,  DataType::Int64,   DataType::UInt64, DataType::Float32,  DataType::Float64,
    DataType::RGB24,   DataType::RGBA32,  DataType::Complex64, DataType::Complex128,
};

const char* orderName(ByteOrder o) { return o == ByteOrder::Big ? "big-endian" : "little-endian"; }

std::string comboLabel(DataType t, ByteOrder o, NiftiFormat f, const Container& c) {
    return std::string(dataTypeName(t)) + " " + orderName(o) + " " + formatName(f) + " " + c.name;
}

std::string safeName(std::string s) {
    for (char& ch : s)
        if (!(std::isalnum(static_cast<unsigned char>(ch)) || ch == '-' || ch == '_')) ch = '_';
    return s;
}

// ------------------------------------------------------- extreme-value voxels

template <class T>
std::vector<T> extremesOf() {
    using L = std::numeric_limits<T>;
    if constexpr (std::is_same_v<T, float>) {
        return {0.0f,
                -0.0f,
                1.5f,
                -1.0f,
                L::max(),
                L::lowest(),
                L::min(),
                L::denorm_min(),
                -L::denorm_min(),
                L::infinity(),
                -L::infinity(),
                fromBits<float>(0x7fc00001u),  // quiet NaN with a payload
                fromBits<float>(0xffc12345u),  // negative quiet NaN
                fromBits<float>(0x7f800001u),  // signalling NaN: only memcpy preserves it
                fromBits<float>(0x12345678u),  // four distinct bytes: catches wrong swaps
                3.14159265f};
    } else if constexpr (std::is_same_v<T, double>) {
        return {0.0,
                -0.0,
                1.5,
                -1.0,
                L::max(),
                L::lowest(),
                L::min(),
                L::denorm_min(),
                -L::denorm_min(),
                L::infinity(),
                -L::infinity(),
                fromBits<double>(0x7ff8000000000001ull),
                fromBits<double>(0xfff8123456789abcull),
                fromBits<double>(0x7ff0000000000001ull),
                fromBits<double>(0x0123456789abcdefull),
                3.141592653589793};
    } else if constexpr (std::is_signed_v<T>) {
        return {L::min(), L::max(), T(0), T(-1), T(1), static_cast<T>(0x0123456789abcdefull), T(L::min() + 1)};
    } else {
        return {T(0), L::max(), T(1), static_cast<T>(0x0123456789abcdefull), static_cast<T>(L::max() / 2 + 1),
                T(L::max() - 1)};
    }
}

// Components: the extremes, interleaved with index-derived values so that any
// reordering of voxels changes the bytes.
template <class T>
std::vector<uint8_t> fillComponents(uint64_t count) {
    const std::vector<T> ext = extremesOf<T>();
    std::vector<uint8_t> out(count * sizeof(T));
    for (uint64_t i = 0; i < count; ++i) {
        T v;
        if (i % 3 == 2) {
            if constexpr (std::is_floating_point_v<T>) {
                v = static_cast<T>(static_cast<double>(i) * 0.37 - 11.0);
            } else {
                v = static_cast<T>(i * 0x9E3779B97F4A7C15ull >> 7);
            }
        } else {
            v = ext[(i + i / ext.size()) % ext.size()];
        }
        std::memcpy(out.data() + i * sizeof(T), &v, sizeof(T));
    }
    return out;
}

std::vector<uint8_t> makeVoxels(DataType t, uint64_t voxels) {
    const uint64_t n = voxels * static_cast<uint64_t>(componentsPerVoxel(t));
    switch (t) {
        case DataType::UInt8:
        case DataType::RGB24:
        case DataType::RGBA32: return fillComponents<uint8_t>(n);
        case DataType::Int8: return fillComponents<int8_t>(n);
        case DataType::Int16: return fillComponents<int16_t>(n);
        case DataType::UInt16: return fillComponents<uint16_t>(n);
        case DataType::Int32: return fillComponents<int32_t>(n);
        case DataType::UInt32: return fillComponents<uint32_t>(n);
        case DataType::Int64: return fillComponents<int64_t>(n);
        case DataType::UInt64: return fillComponents<uint64_t>(n);
        case DataType::Float32:
        case DataType::Complex64: return fillComponents<float>(n);
        case DataType::Float64:
        case DataType::Complex128: return fillComponents<double>(n);
    }
    FAIL("unhandled datatype");
    return {};
}

template <class T>
double loadAs(const uint8_t* p) {
    T v;
    std::memcpy(&v, p, sizeof(T));
    return static_cast<double>(v);
}

// Component `index` (voxel * components + component) of a native-order buffer.
double nativeComponent(DataType t, const std::vector<uint8_t>& native, uint64_t index) {
    const uint8_t* p = native.data() + index * static_cast<uint64_t>(bytesPerComponent(t));
    switch (t) {
        case DataType::UInt8:
        case DataType::RGB24:
        case DataType::RGBA32: return loadAs<uint8_t>(p);
        case DataType::Int8: return loadAs<int8_t>(p);
        case DataType::Int16: return loadAs<int16_t>(p);
        case DataType::UInt16: return loadAs<uint16_t>(p);
        case DataType::Int32: return loadAs<int32_t>(p);
        case DataType::UInt32: return loadAs<uint32_t>(p);
        case DataType::Int64: return loadAs<int64_t>(p);
        case DataType::UInt64: return loadAs<uint64_t>(p);
        case DataType::Float32:
        case DataType::Complex64: return loadAs<float>(p);
        case DataType::Float64:
        case DataType::Complex128: return loadAs<double>(p);
    }
    return 0.0;
}

// The native buffer in the given byte order (each component reversed when it differs).
std::vector<uint8_t> inOrder(const std::vector<uint8_t>& native, DataType t, ByteOrder order) {
    std::vector<uint8_t> out = native;
    const size_t unit = static_cast<size_t>(bytesPerComponent(t));
    if ((order == ByteOrder::Big) != hostIsBig() && unit > 1 && !isColour(t)) {
        for (size_t i = 0; i + unit <= out.size(); i += unit) std::reverse(out.begin() + i, out.begin() + i + unit);
    }
    return out;
}

bool sameDouble(double a, double b) {
    if (std::isnan(a) || std::isnan(b)) return std::isnan(a) && std::isnan(b);
    return a == b;
}

// Scaled values compared with a relative tolerance (the reader may fuse the multiply-add).
bool closeScaled(double actual, double expected) {
    if (std::isnan(expected) || std::isnan(actual)) return std::isnan(expected) && std::isnan(actual);
    if (std::isinf(expected) || std::isinf(actual)) return actual == expected;
    return std::fabs(actual - expected) <= 1e-12 * std::max(1.0, std::fabs(expected));
}

// A float conversion of a scaled value: the reader may do the arithmetic in float.
bool closeFloat(float f, double d) {
    const float rounded = static_cast<float>(d);
    if (std::isnan(d)) return std::isnan(f);
    if (std::isinf(rounded)) return f == rounded;
    return std::fabs(static_cast<double>(f) - d) <= 1e-6 * std::max(1.0, std::fabs(d));
}

// An oblique, flipped (det < 0) and sheared affine whose entries are not float-exact.
Mat4 shearedAffine() {
    return {{{-1.9, 0.3, 0.1, 90.1},
             {0.2, 2.4, 0.35, -126.3},
             {-0.15, 0.4, 2.9, -72.7},
             {0.0, 0.0, 0.0, 1.0}}};
}

// A pure rotation (about an oblique axis) times zooms, with x flipped: representable as a qform.
Mat4 rotatedAffine(bool flip) {
    const double ax = 0.3, ay = -0.2, az = 0.5;  // rotation angles, radians
    const double cx = std::cos(ax), sx = std::sin(ax), cy = std::cos(ay), sy = std::sin(ay);
    const double cz = std::cos(az), sz = std::sin(az);
    const Mat4 rx = {{{1, 0, 0, 0}, {0, cx, -sx, 0}, {0, sx, cx, 0}, {0, 0, 0, 1}}};
    const Mat4 ry = {{{cy, 0, sy, 0}, {0, 1, 0, 0}, {-sy, 0, cy, 0}, {0, 0, 0, 1}}};
    const Mat4 rz = {{{cz, -sz, 0, 0}, {sz, cz, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1}}};
    const Mat4 zoom = {{{flip ? -2.0 : 2.0, 0, 0, 0}, {0, 2.5, 0, 0}, {0, 0, 3.25, 0}, {0, 0, 0, 1}}};
    Mat4 m = multiply(rz, multiply(ry, multiply(rx, zoom)));
    m[0][3] = 80.25;
    m[1][3] = -110.5;
    m[2][3] = -60.75;
    return m;
}

std::string pathFor(const std::string& dir, const Container& c) { return dir + "/img" + c.ext; }
std::string dataPathFor(const std::string& dir, const Container& c) { return dir + "/img" + c.dataExt; }

// --------------------------------------------------- the cross-product check

void roundtripOne(DataType type, ByteOrder order, NiftiFormat format, const Container& c) {
    const std::string label = comboLabel(type, order, format, c);
    INFO("combination: " << label);
    const bool nifti1 = format == NiftiFormat::Nifti1;
    auto stored = [nifti1](double x) { return nifti1 ? f32(x) : x; };

    const std::vector<int64_t> dims = {7, 5, 3};  // odd sizes: no accidental alignment
    NiftiHeader h = makeHeader(dims, type);
    h.pixdim = {1.0, 1.1, 2.2, 3.3, 1.0, 1.0, 1.0, 1.0};
    h.sclSlope = 2.5;
    h.sclInter = -10.0;
    h.description = "roundtrip " + label;
    const Mat4 affine = shearedAffine();
    setAffine(h, affine, 4, 1);
    // setAffine stores the affine itself as the sform.
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 4; ++j) REQUIRE(h.srow[i][j] == affine[i][j]);
    REQUIRE(h.sformCode == 4);
    REQUIRE(h.qformCode == 1);

    const uint64_t voxels = 7 * 5 * 3;
    const std::vector<uint8_t> native = makeVoxels(type, voxels);
    const NiftiImage image(h, native);
    REQUIRE(image.byteCount() == native.size());

    const std::string dir = boldcast::test::scratchDir("nifti-roundtrip-" + safeName(label));
    const std::string path = pathFor(dir, c);
    NiftiWriteOptions wo;
    wo.format = format;
    wo.byteOrder = order;
    writeNifti(path, image, wo);
    REQUIRE(fs::exists(path));
    if (c.pair) REQUIRE(fs::exists(dataPathFor(dir, c)));
    // Nothing left behind but the image itself (temporary names renamed into place).
    const auto files = std::distance(fs::directory_iterator(dir), fs::directory_iterator());
    CHECK(files == (c.pair ? 2 : 1));

    const NiftiImage r = readNifti(path);
    const NiftiHeader& rh = r.header;

    // ---- header
    CHECK(rh.format == format);
    CHECK(rh.byteOrder == order);
    CHECK(rh.ndim == 3);
    CHECK(rh.dims[0] == 7);
    CHECK(rh.dims[1] == 5);
    CHECK(rh.dims[2] == 3);
    for (int i = 3; i < 7; ++i) CHECK(rh.dims[i] == 1);
    CHECK(rh.datatype == type);
    CHECK(rh.bitpix == bytesPerVoxel(type) * 8);
    CHECK(rh.voxelCount() == voxels);
    CHECK(rh.dataBytes() == native.size());
    for (int i = 0; i < 8; ++i) {
        INFO("pixdim[" << i << "]");
        CHECK(rh.pixdim[i] == stored(h.pixdim[i]));
    }
    CHECK(rh.sclSlope == 2.5);
    CHECK(rh.sclInter == -10.0);
    CHECK(rh.description == h.description);
    CHECK(rh.sformCode == 4);
    CHECK(rh.qformCode == 1);
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 4; ++j) {
            INFO("srow[" << i << "][" << j << "]");
            CHECK(rh.srow[i][j] == stored(affine[i][j]));
        }
    CHECK(rh.quaternB == stored(h.quaternB));
    CHECK(rh.quaternC == stored(h.quaternC));
    CHECK(rh.quaternD == stored(h.quaternD));
    CHECK(rh.qoffsetX == stored(h.qoffsetX));
    CHECK(rh.qoffsetY == stored(h.qoffsetY));
    CHECK(rh.qoffsetZ == stored(h.qoffsetZ));
    CHECK(std::string(rh.affineSource()) == "sform");
    CHECK(maxAbsDifference(rh.bestAffine(), rh.sformAffine()) == 0.0);
    CHECK(axisOrientation(rh.bestAffine()).code() == "LAS");
    CHECK(axisOrientation(rh.qformAffine()).code() == "LAS");
    CHECK(rh.voxOffset == (c.pair ? 0 : (nifti1 ? 352 : 544)));
    CHECK(rh.extensions.empty());

    // ---- where the voxels came from
    if (!c.pair) CHECK(r.isMapped() == !c.gzip);
    if (c.gzip) CHECK_FALSE(r.isMapped());
    CHECK(r.headerPath == path);
    CHECK(r.dataPath == (c.pair ? dataPathFor(dir, c) : path));

    // ---- raw bytes exactly as stored, and the swap decision
    const std::vector<uint8_t> fileOrder = inOrder(native, type, order);
    REQUIRE(r.byteCount() == native.size());
    REQUIRE(r.bytes() != nullptr);
    CHECK(std::memcmp(r.bytes(), fileOrder.data(), fileOrder.size()) == 0);
    const bool swapExpected = (order == ByteOrder::Big) != hostIsBig() && bytesPerComponent(type) > 1 && !isColour(type);
    CHECK(r.needsSwap() == swapExpected);

    // ---- raw values (byte-swapped, unscaled)
    const int comps = componentsPerVoxel(type);
    int rawMismatches = 0;
    for (uint64_t v = 0; v < voxels; ++v)
        for (int k = 0; k < comps; ++k) {
            const double expected = nativeComponent(type, native, v * static_cast<uint64_t>(comps) + static_cast<uint64_t>(k));
            const double actual = r.rawValue(v, k);
            if (!sameDouble(actual, expected) && rawMismatches++ < 5) {
                INFO("voxel " << v << " component " << k);
                CHECK(actual == expected);
            }
        }
    CHECK(rawMismatches == 0);

    // ---- scaled values
    if (isColour(type)) {
        CHECK_FALSE(rh.hasScaling());  // colour is never scaled, whatever scl_slope says
        CHECK(rh.slope() == 1.0);
        CHECK(rh.inter() == 0.0);
        CHECK_THROWS_AS(r.value(0), boldcast::Error);
    } else {
        CHECK(rh.hasScaling());
        CHECK(rh.slope() == 2.5);
        CHECK(rh.inter() == -10.0);
        std::vector<double> asDouble(voxels);
        std::vector<float> asFloat(voxels);
        r.valuesToDouble(asDouble.data(), 0, voxels);
        r.valuesToFloat(asFloat.data(), 0, voxels);
        const auto all = r.toFloat32();
        REQUIRE(all.size() == voxels);
        int valueMismatches = 0;
        for (uint64_t v = 0; v < voxels; ++v) {
            double expected;
            if (isComplex(type)) {
                // As nibabel (numpy: complex * slope + inter): the real intercept shifts
                // only the real part; the value is the magnitude of the result.
                const double re = 2.5 * nativeComponent(type, native, 2 * v) - 10.0;
                const double im = 2.5 * nativeComponent(type, native, 2 * v + 1);
                if (std::isnan(re) || std::isnan(im)) continue;  // hypot(inf, nan) vs sqrt: either is defensible
                expected = std::hypot(re, im);
            } else {
                expected = 2.5 * nativeComponent(type, native, v) - 10.0;
            }
            const double actual = r.value(v);
            const bool ok = closeScaled(actual, expected) && closeScaled(asDouble[v], actual) &&
                            closeFloat(asFloat[v], actual) &&
                            sameDouble(static_cast<double>(all[v]), static_cast<double>(asFloat[v]));
            if (!ok && valueMismatches++ < 5) {
                INFO("voxel " << v << ": value " << actual << " valuesToDouble " << asDouble[v] << " valuesToFloat "
                              << asFloat[v] << " toFloat32 " << all[v] << " expected " << expected);
                CHECK(ok);
            }
        }
        CHECK(valueMismatches == 0);
    }

    // ---- native order
    NiftiImage n = readNifti(path);
    n.toNativeByteOrder();
    CHECK_FALSE(n.needsSwap());
    REQUIRE(n.byteCount() == native.size());
    CHECK(std::memcmp(n.bytes(), native.data(), native.size()) == 0);
    if (swapExpected) CHECK_FALSE(n.isMapped());
    // Another image of the same (possibly mapped) file still shows the stored order.
    CHECK(std::memcmp(r.bytes(), fileOrder.data(), fileOrder.size()) == 0);

    // ---- pairs open by either name
    if (c.pair) {
        const NiftiImage viaImg = readNifti(dataPathFor(dir, c));
        CHECK(viaImg.header.datatype == type);
        CHECK(viaImg.header.byteOrder == order);
        CHECK(viaImg.headerPath == path);
        CHECK(viaImg.dataPath == dataPathFor(dir, c));
        REQUIRE(viaImg.byteCount() == fileOrder.size());
        CHECK(std::memcmp(viaImg.bytes(), fileOrder.data(), fileOrder.size()) == 0);
    }
}

void roundtripAllTypes(NiftiFormat format, const Container& c) {
    const DataType type = GENERATE(from_range(kAllTypes));
    const ByteOrder order = GENERATE(ByteOrder::Little, ByteOrder::Big);
    roundtripOne(type, order, format, c);
}

}  // namespace

// ------------------------------------------------------------------ the cases

TEST_CASE("nifti roundtrip: every datatype, both byte orders, nifti1 .nii", "[nifti][roundtrip]") {
    roundtripAllTypes(NiftiFormat::Nifti1, kNii);
}
TEST_CASE("nifti roundtrip: every datatype, both byte orders, nifti1 .nii.gz", "[nifti][roundtrip]") {
    roundtripAllTypes(NiftiFormat::Nifti1, kNiiGz);
}
TEST_CASE("nifti roundtrip: every datatype, both byte orders, nifti1 .hdr/.img pair", "[nifti][roundtrip]") {
    roundtripAllTypes(NiftiFormat::Nifti1, kPair);
}
TEST_CASE("nifti roundtrip: every datatype, both byte orders, nifti1 .hdr.gz/.img.gz pair", "[nifti][roundtrip]") {
    roundtripAllTypes(NiftiFormat::Nifti1, kPairGz);
}
TEST_CASE("nifti roundtrip: every datatype, both byte orders, nifti2 .nii", "[nifti][roundtrip]") {
    roundtripAllTypes(NiftiFormat::Nifti2, kNii);
}
TEST_CASE("nifti roundtrip: every datatype, both byte orders, nifti2 .nii.gz", "[nifti][roundtrip]") {
    roundtripAllTypes(NiftiFormat::Nifti2, kNiiGz);
}
TEST_CASE("nifti roundtrip: every datatype, both byte orders, nifti2 .hdr/.img pair", "[nifti][roundtrip]") {
    roundtripAllTypes(NiftiFormat::Nifti2, kPair);
}
TEST_CASE("nifti roundtrip: every datatype, both byte orders, nifti2 .hdr.gz/.img.gz pair", "[nifti][roundtrip]") {
    roundtripAllTypes(NiftiFormat::Nifti2, kPairGz);
}

TEST_CASE("nifti roundtrip: 1D, 2D, 4D, 5D and 7D dims", "[nifti][roundtrip]") {
    const std::vector<std::vector<int64_t>> shapes = {
        {7}, {7, 5}, {4, 3, 2, 5}, {3, 2, 2, 2, 3}, {2, 1, 3, 1, 2, 1, 3}, {1, 1, 1, 9}};
    const auto shape = GENERATE_REF(from_range(shapes));
    const NiftiFormat format = GENERATE(NiftiFormat::Nifti1, NiftiFormat::Nifti2);
    const Container c = GENERATE(kNii, kNiiGz);
    std::ostringstream label;
    for (size_t i = 0; i < shape.size(); ++i) label << (i ? "x" : "") << shape[i];
    label << " " << formatName(format) << " " << c.name;
    INFO("shape " << label.str());

    NiftiHeader h = makeHeader(shape, DataType::Int16);
    for (size_t i = 0; i < shape.size(); ++i) h.pixdim[i + 1] = 0.5 + static_cast<double>(i);
    uint64_t voxels = 1;
    for (int64_t d : shape) voxels *= static_cast<uint64_t>(d);
    const std::vector<uint8_t> native = makeVoxels(DataType::Int16, voxels);
    const std::string path = boldcast::test::scratchDir("nifti-dims-" + safeName(label.str())) + "/img" + c.ext;
    NiftiWriteOptions wo;
    wo.format = format;
    writeNifti(path, NiftiImage(h, native), wo);

    const NiftiImage r = readNifti(path);
    CHECK(r.header.ndim == static_cast<int>(shape.size()));
    for (size_t i = 0; i < 7; ++i) {
        INFO("dims[" << i << "]");
        CHECK(r.header.dims[i] == (i < shape.size() ? shape[i] : 1));
        if (i < shape.size()) CHECK(r.header.pixdim[i + 1] == 0.5 + static_cast<double>(i));
    }
    CHECK(r.header.voxelCount() == voxels);
    CHECK(r.header.dataBytes() == voxels * 2);
    CHECK(r.header.timepoints() == (shape.size() >= 4 ? shape[3] : 1));
    CHECK(r.header.voxelsPerVolume() ==
          static_cast<uint64_t>(shape[0]) * static_cast<uint64_t>(shape.size() > 1 ? shape[1] : 1) *
              static_cast<uint64_t>(shape.size() > 2 ? shape[2] : 1));
    REQUIRE(r.byteCount() == native.size());
    CHECK(std::memcmp(r.bytes(), native.data(), native.size()) == 0);
}

TEST_CASE("nifti roundtrip: TR from pixdim[4] and the time unit", "[nifti][roundtrip]") {
    const NiftiFormat format = GENERATE(NiftiFormat::Nifti1, NiftiFormat::Nifti2);
    INFO(formatName(format));
    struct Case {
        int units;
        double pixdim4;
        double tr;
    };
    const Case cases[] = {{2 | 8, 2.0, 2.0}, {2 | 16, 1500.0, 1.5}, {2 | 24, 800000.0, 0.8}};
    for (const Case& k : cases) {
        INFO("xyzt_units " << k.units << " pixdim[4] " << k.pixdim4);
        NiftiHeader h = makeHeader({3, 3, 3, 4}, DataType::UInt8);
        h.xyztUnits = k.units;
        h.pixdim[4] = k.pixdim4;
        const std::string path = boldcast::test::scratchDir("nifti-tr-" + std::to_string(k.units) + formatName(format)) + "/tr.nii";
        NiftiWriteOptions wo;
        wo.format = format;
        writeNifti(path, NiftiImage(h, std::vector<uint8_t>(3 * 3 * 3 * 4, 7)), wo);
        const NiftiHeader r = readNiftiHeader(path);
        CHECK(r.xyztUnits == k.units);
        CHECK(r.pixdim[4] == k.pixdim4);
        CHECK(r.trSeconds() == Approx(k.tr).epsilon(1e-12));
        CHECK(std::string(spaceUnitName(r.xyztUnits)) == "mm");
    }
    // A 3D image has no TR.
    NiftiHeader h3 = makeHeader({3, 3, 3}, DataType::UInt8);
    CHECK(h3.trSeconds() == -1.0);
}

TEST_CASE("nifti roundtrip: descriptive header fields", "[nifti][roundtrip]") {
    const NiftiFormat format = GENERATE(NiftiFormat::Nifti1, NiftiFormat::Nifti2);
    const ByteOrder order = GENERATE(ByteOrder::Little, ByteOrder::Big);
    INFO(formatName(format) << " " << orderName(order));
    const bool nifti1 = format == NiftiFormat::Nifti1;
    auto stored = [nifti1](double x) { return nifti1 ? f32(x) : x; };

    NiftiHeader h = makeHeader({5, 4, 3, 2}, DataType::Float32);
    h.intentCode = 3;  // NIFTI_INTENT_TTEST
    h.intentP = {12.0, 0.1, -3.5};
    h.intentName = "t-stat";
    h.description = "descriptive fields";
    h.auxFile = "aux.txt";
    h.xyztUnits = 2 | 8;
    h.toffset = 1.25;
    h.sliceDuration = 0.07;
    h.sliceCode = 3;
    h.sliceStart = 1;
    h.sliceEnd = 2;
    h.dimInfo = 1 | (2 << 2) | (3 << 4);
    h.calMin = -1.5;
    h.calMax = 99.9;
    h.pixdim[4] = 2.2;
    const std::string path = boldcast::test::scratchDir(std::string("nifti-fields-") + formatName(format) + orderName(order)) + "/f.nii";
    NiftiWriteOptions wo;
    wo.format = format;
    wo.byteOrder = order;
    writeNifti(path, NiftiImage(h, makeVoxels(DataType::Float32, 5 * 4 * 3 * 2)), wo);

    const NiftiHeader r = readNiftiHeader(path);
    CHECK(r.intentCode == 3);
    CHECK(r.intentP[0] == stored(12.0));
    CHECK(r.intentP[1] == stored(0.1));
    CHECK(r.intentP[2] == stored(-3.5));
    CHECK(r.intentName == "t-stat");
    CHECK(r.description == "descriptive fields");
    CHECK(r.auxFile == "aux.txt");
    CHECK(r.xyztUnits == (2 | 8));
    CHECK(r.toffset == stored(1.25));
    CHECK(r.sliceDuration == stored(0.07));
    CHECK(r.sliceCode == 3);
    CHECK(r.sliceStart == 1);
    CHECK(r.sliceEnd == 2);
    CHECK(r.dimInfo == h.dimInfo);
    CHECK(r.calMin == stored(-1.5));
    CHECK(r.calMax == stored(99.9));
    CHECK(r.pixdim[4] == stored(2.2));
    CHECK(r.trSeconds() == Approx(stored(2.2)));
    CHECK(r.byteOrder == order);
    CHECK(r.format == format);

    // headerOnly reads validate and parse the header but bring no voxels.
    NiftiReadOptions ro;
    ro.headerOnly = true;
    const NiftiImage headerOnly = readNifti(path, ro);
    CHECK(headerOnly.header.description == "descriptive fields");
    CHECK(headerOnly.header.dims == r.dims);
    CHECK(headerOnly.byteCount() == 0);
}

TEST_CASE("nifti roundtrip: scaling (slope 2.5 inter -10, slope 0, slope NaN, colour)", "[nifti][roundtrip]") {
    const NiftiFormat format = GENERATE(NiftiFormat::Nifti1, NiftiFormat::Nifti2);
    const ByteOrder order = GENERATE(ByteOrder::Little, ByteOrder::Big);
    const Container c = GENERATE(kNii, kNiiGz);
    const std::string combo = std::string(formatName(format)) + " " + orderName(order) + " " + c.name;
    INFO(combo);
    NiftiWriteOptions wo;
    wo.format = format;
    wo.byteOrder = order;

    struct Slope {
        const char* name;
        double slope, inter;
        bool scaled;
    };
    const Slope slopes[] = {{"2.5,-10", 2.5, -10.0, true},
                            {"0,-10", 0.0, -10.0, false},
                            {"nan,-10", std::numeric_limits<double>::quiet_NaN(), -10.0, false},
                            {"1,0", 1.0, 0.0, true},
                            {"-0.5,7", -0.5, 7.0, true}};
    for (const Slope& s : slopes) {
        for (DataType t : {DataType::Int16, DataType::Float32, DataType::UInt8, DataType::RGB24}) {
            INFO("scl_slope,scl_inter = " << s.name << " datatype " << dataTypeName(t));
            NiftiHeader h = makeHeader({4, 3, 2}, t);
            h.sclSlope = s.slope;
            h.sclInter = s.inter;
            // Finite, moderate values so that the arithmetic is exact to the last bit.
            std::vector<uint8_t> native(24 * static_cast<size_t>(bytesPerVoxel(t)));
            for (size_t i = 0; i < 24; ++i) {
                if (t == DataType::Int16) {
                    const int16_t v = static_cast<int16_t>(static_cast<int>(i) * 1000 - 12000);
                    std::memcpy(native.data() + 2 * i, &v, 2);
                } else if (t == DataType::Float32) {
                    const float v = static_cast<float>(i) * 0.25f - 3.0f;
                    std::memcpy(native.data() + 4 * i, &v, 4);
                } else if (t == DataType::UInt8) {
                    native[i] = static_cast<uint8_t>(i * 11);
                } else {
                    for (int k = 0; k < 3; ++k) native[3 * i + static_cast<size_t>(k)] = static_cast<uint8_t>(i * 10 + static_cast<size_t>(k));
                }
            }
            const std::string path =
                boldcast::test::scratchDir("nifti-scaling-" + safeName(combo + s.name + dataTypeName(t))) + "/s" + c.ext;
            writeNifti(path, NiftiImage(h, native), wo);
            const NiftiImage r = readNifti(path);
            if (std::isnan(s.slope)) {
                CHECK(std::isnan(r.header.sclSlope));
            } else {
                CHECK(r.header.sclSlope == s.slope);
            }
            CHECK(r.header.sclInter == s.inter);
            if (isColour(t)) {
                CHECK_FALSE(r.header.hasScaling());
                CHECK_THROWS_AS(r.value(0), boldcast::Error);
                for (uint64_t v = 0; v < 24; ++v)
                    for (int k = 0; k < 3; ++k) CHECK(r.rawValue(v, k) == static_cast<double>(v * 10 + static_cast<uint64_t>(k)));
                continue;
            }
            CHECK(r.header.hasScaling() == s.scaled);
            const double slope = s.scaled ? s.slope : 1.0;
            const double inter = s.scaled ? s.inter : 0.0;
            const auto all = r.toFloat32();
            REQUIRE(all.size() == 24);
            for (uint64_t v = 0; v < 24; ++v) {
                const double raw = nativeComponent(t, native, v);
                INFO("voxel " << v << " raw " << raw);
                CHECK(r.rawValue(v) == raw);
                CHECK(r.value(v) == slope * raw + inter);
                CHECK(all[v] == static_cast<float>(slope * raw + inter));
            }
            // A sub-range starting past the first voxel.
            double part[5];
            r.valuesToDouble(part, 17, 5);
            for (uint64_t v = 0; v < 5; ++v) CHECK(part[v] == slope * nativeComponent(t, native, 17 + v) + inter);
        }
    }
}

TEST_CASE("nifti roundtrip: affines (sform exact, qform from rotation, precedence)", "[nifti][roundtrip][affine]") {
    const NiftiFormat format = GENERATE(NiftiFormat::Nifti1, NiftiFormat::Nifti2);
    const ByteOrder order = GENERATE(ByteOrder::Little, ByteOrder::Big);
    const std::string combo = std::string(formatName(format)) + " " + orderName(order);
    INFO(combo);
    const bool nifti1 = format == NiftiFormat::Nifti1;
    NiftiWriteOptions wo;
    wo.format = format;
    wo.byteOrder = order;
    const std::string dir = boldcast::test::scratchDir("nifti-affine-" + safeName(combo));
    const std::vector<uint8_t> voxels(7 * 5 * 3, 1);
    // Tolerance of an affine rebuilt from a float32 quaternion (NIfTI-1) or a double one (NIfTI-2).
    const double qtol = nifti1 ? 2e-5 : 1e-9;

    SECTION("rotation+zoom, flipped and not: the qform reproduces the affine") {
        for (bool flip : {true, false}) {
            INFO("flip " << flip);
            const Mat4 a = rotatedAffine(flip);
            NiftiHeader h = makeHeader({7, 5, 3}, DataType::UInt8);
            setAffine(h, a, 2, 2);
            CHECK(maxAbsDifference(h.qformAffine(), a) < 1e-9);  // exact up to rounding before writing
            const std::string path = dir + (flip ? "/flip.nii" : "/noflip.nii");
            writeNifti(path, NiftiImage(h, voxels), wo);
            const NiftiHeader r = readNiftiHeader(path);
            CHECK(r.pixdim[0] == (flip ? -1.0 : 1.0));
            CHECK(r.pixdim[1] == Approx(2.0).epsilon(1e-6));
            CHECK(r.pixdim[2] == Approx(2.5).epsilon(1e-6));
            CHECK(r.pixdim[3] == Approx(3.25).epsilon(1e-6));
            CHECK(maxAbsDifference(r.qformAffine(), a) < qtol * 4);
            CHECK(maxAbsDifference(r.sformAffine(), a) < (nifti1 ? 1e-5 : 0.0) + 1e-15);
            CHECK(axisOrientation(r.qformAffine()).code() == axisOrientation(a).code());
        }
    }

    SECTION("sheared: sform exact, qform keeps translation and orientation") {
        const Mat4 a = shearedAffine();
        NiftiHeader h = makeHeader({7, 5, 3}, DataType::UInt8);
        setAffine(h, a, 3, 1);
        writeNifti(dir + "/shear.nii", NiftiImage(h, voxels), wo);
        const NiftiHeader r = readNiftiHeader(dir + "/shear.nii");
        for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 4; ++j) CHECK(r.srow[i][j] == (nifti1 ? f32(a[i][j]) : a[i][j]));
        CHECK(r.sformCode == 3);
        CHECK(r.qformCode == 1);
        CHECK(r.qoffsetX == Approx(a[0][3]).epsilon(1e-6));
        CHECK(r.qoffsetY == Approx(a[1][3]).epsilon(1e-6));
        CHECK(r.qoffsetZ == Approx(a[2][3]).epsilon(1e-6));
        CHECK(r.pixdim[0] == -1.0);  // det < 0
        CHECK(axisOrientation(r.qformAffine()).code() == "LAS");
        CHECK(axisOrientation(r.sformAffine()).code() == "LAS");
        CHECK(std::string(r.affineSource()) == "sform");
    }

    SECTION("sform_code 0, qform_code 1: the qform is best") {
        const Mat4 a = rotatedAffine(true);
        NiftiHeader h = makeHeader({7, 5, 3}, DataType::UInt8);
        setAffine(h, a, 0, 1);
        writeNifti(dir + "/qonly.nii", NiftiImage(h, voxels), wo);
        const NiftiHeader r = readNiftiHeader(dir + "/qonly.nii");
        CHECK(r.sformCode == 0);
        CHECK(r.qformCode == 1);
        CHECK(std::string(r.affineSource()) == "qform");
        CHECK(maxAbsDifference(r.bestAffine(), r.qformAffine()) == 0.0);
        CHECK(maxAbsDifference(r.bestAffine(), a) < qtol * 4);
    }

    SECTION("both codes 0: nibabel's pixdim affine (x flipped, centred)") {
        NiftiHeader h = makeHeader({7, 5, 3}, DataType::UInt8);
        h.pixdim = {1.0, 1.5, 2.0, 3.0, 1, 1, 1, 1};
        setAffine(h, rotatedAffine(false), 0, 0);
        h.pixdim[1] = 1.5;  // in case setAffine derived zooms from the affine
        h.pixdim[2] = 2.0;
        h.pixdim[3] = 3.0;
        writeNifti(dir + "/none.nii", NiftiImage(h, voxels), wo);
        const NiftiHeader r = readNiftiHeader(dir + "/none.nii");
        CHECK(r.sformCode == 0);
        CHECK(r.qformCode == 0);
        CHECK(std::string(r.affineSource()) == "pixdim");
        const Mat4 expected = {{{-1.5, 0, 0, 3 * 1.5}, {0, 2.0, 0, -2 * 2.0}, {0, 0, 3.0, -1 * 3.0}, {0, 0, 0, 1}}};
        CHECK(maxAbsDifference(r.bestAffine(), expected) < 1e-12);
        CHECK(axisOrientation(r.bestAffine()).code() == "LAS");
    }
}

TEST_CASE("nifti roundtrip: extensions", "[nifti][roundtrip]") {
    const NiftiFormat format = GENERATE(NiftiFormat::Nifti1, NiftiFormat::Nifti2);
    const ByteOrder order = GENERATE(ByteOrder::Little, ByteOrder::Big);
    const Container c = GENERATE(kNii, kNiiGz, kPair);
    const std::string combo = std::string(formatName(format)) + " " + orderName(order) + " " + c.name;
    INFO(combo);
    NiftiHeader h = makeHeader({3, 4, 5}, DataType::Int16);
    NiftiExtension e1;
    e1.code = 6;  // NIFTI_ECODE_COMMENT
    const std::string text = "a comment of 24 bytes..";  // + NUL = 24 content bytes, esize 32
    e1.data.assign(text.begin(), text.end());
    e1.data.push_back(0);
    e1.size = 32;
    NiftiExtension e2;
    e2.code = 4;  // NIFTI_ECODE_AFNI
    e2.data.assign(40, 0xab);
    e2.size = 48;
    h.extensions = {e1, e2};
    const std::vector<uint8_t> native = makeVoxels(DataType::Int16, 60);
    const std::string path = boldcast::test::scratchDir("nifti-ext-" + safeName(combo)) + "/e" + c.ext;
    NiftiWriteOptions wo;
    wo.format = format;
    wo.byteOrder = order;
    writeNifti(path, NiftiImage(h, native), wo);
    NiftiImage r = readNifti(path);
    REQUIRE(r.header.extensions.size() == 2);
    CHECK(r.header.extensions[0].code == 6);
    CHECK(r.header.extensions[0].size == 32);
    CHECK(r.header.extensions[0].data == e1.data);
    CHECK(r.header.extensions[1].code == 4);
    CHECK(r.header.extensions[1].size == 48);
    CHECK(r.header.extensions[1].data == e2.data);
    if (!c.pair) CHECK(r.header.voxOffset == (format == NiftiFormat::Nifti1 ? 352 : 544) + 32 + 48);
    r.toNativeByteOrder();
    REQUIRE(r.byteCount() == native.size());
    CHECK(std::memcmp(r.bytes(), native.data(), native.size()) == 0);
}

TEST_CASE("nifti write: bytes on disk are in the requested byte order", "[nifti][write]") {
    const NiftiFormat format = GENERATE(NiftiFormat::Nifti1, NiftiFormat::Nifti2);
    const ByteOrder order = GENERATE(ByteOrder::Little, ByteOrder::Big);
    const std::string combo = std::string(formatName(format)) + " " + orderName(order);
    INFO(combo);
    const bool big = order == ByteOrder::Big;
    const bool nifti1 = format == NiftiFormat::Nifti1;

    NiftiHeader h = makeHeader({7, 5, 3}, DataType::Int16);
    std::vector<uint8_t> native(7 * 5 * 3 * 2);
    for (size_t i = 0; i < 105; ++i) {
        const int16_t v = static_cast<int16_t>(0x1234 + static_cast<int>(i));
        std::memcpy(native.data() + 2 * i, &v, 2);
    }
    const std::string dir = boldcast::test::scratchDir("nifti-disk-" + safeName(combo));
    NiftiWriteOptions wo;
    wo.format = format;
    wo.byteOrder = order;
    writeNifti(dir + "/a.nii", NiftiImage(h, native), wo);
    writeNifti(dir + "/a.nii.gz", NiftiImage(h, native), wo);
    writeNifti(dir + "/a.hdr", NiftiImage(h, native), wo);

    auto u16 = [big](const std::vector<uint8_t>& b, size_t o) {
        return big ? uint32_t(b[o] << 8 | b[o + 1]) : uint32_t(b[o + 1] << 8 | b[o]);
    };
    auto u32 = [big](const std::vector<uint8_t>& b, size_t o) {
        uint32_t v = 0;
        for (int k = 0; k < 4; ++k) v |= uint32_t(b[o + static_cast<size_t>(big ? 3 - k : k)]) << (8 * k);
        return v;
    };
    auto u64 = [big](const std::vector<uint8_t>& b, size_t o) {
        uint64_t v = 0;
        for (int k = 0; k < 8; ++k) v |= uint64_t(b[o + static_cast<size_t>(big ? 7 - k : k)]) << (8 * k);
        return v;
    };

    const std::vector<uint8_t> file = readFileBytes(dir + "/a.nii");
    const size_t header = nifti1 ? 352 : 544;
    REQUIRE(file.size() == header + native.size());
    // sizeof_hdr at offset 0, in the file's byte order.
    const std::vector<uint8_t> sizeofBytes(file.begin(), file.begin() + 4);
    if (nifti1) {
        CHECK(sizeofBytes == (big ? std::vector<uint8_t>{0x00, 0x00, 0x01, 0x5C} : std::vector<uint8_t>{0x5C, 0x01, 0x00, 0x00}));
        CHECK(std::memcmp(file.data() + 344, "n+1\0", 4) == 0);
        CHECK(u16(file, 40) == 3);     // dim[0]
        CHECK(u16(file, 42) == 7);     // dim[1]
        CHECK(u16(file, 70) == 4);     // datatype int16
        CHECK(u16(file, 72) == 16);    // bitpix
        float vox;
        const uint32_t voxBits = u32(file, 108);
        std::memcpy(&vox, &voxBits, 4);
        CHECK(vox == 352.0f);  // vox_offset: 348 header bytes + 4 extender bytes
        // The extender: no extensions.
        CHECK(file[348] == 0);
        CHECK(file[349] == 0);
        CHECK(file[350] == 0);
        CHECK(file[351] == 0);
    } else {
        CHECK(sizeofBytes == (big ? std::vector<uint8_t>{0x00, 0x00, 0x02, 0x1C} : std::vector<uint8_t>{0x1C, 0x02, 0x00, 0x00}));
        CHECK(std::memcmp(file.data() + 4, "n+2\0\r\n\032\n", 8) == 0);
        CHECK(u16(file, 12) == 4);    // datatype
        CHECK(u16(file, 14) == 16);   // bitpix
        CHECK(u64(file, 16) == 3);    // dim[0]
        CHECK(u64(file, 24) == 7);    // dim[1]
        CHECK(u64(file, 168) == 544); // vox_offset
        for (size_t k = 540; k < 544; ++k) CHECK(file[k] == 0);
    }
    // The first voxel, 0x1234, in file order.
    CHECK(file[header] == (big ? 0x12 : 0x34));
    CHECK(file[header + 1] == (big ? 0x34 : 0x12));
    CHECK(u16(file, file.size() - 2) == uint32_t(0x1234 + 104));

    // The gzip file holds the same bytes, compressed.
    const std::vector<uint8_t> gzRaw = readFileBytes(dir + "/a.nii.gz");
    REQUIRE(gzRaw.size() > 2);
    CHECK(gzRaw[0] == 0x1f);
    CHECK(gzRaw[1] == 0x8b);
    CHECK(gunzipFile(dir + "/a.nii.gz") == file);

    // The pair: header with the pair magic and vox_offset 0, image of only voxels.
    const std::vector<uint8_t> hdr = readFileBytes(dir + "/a.hdr");
    const std::vector<uint8_t> img = readFileBytes(dir + "/a.img");
    REQUIRE(hdr.size() >= (nifti1 ? 348u : 540u));
    CHECK(img.size() == native.size());
    if (nifti1) {
        CHECK(std::memcmp(hdr.data() + 344, "ni1\0", 4) == 0);
        CHECK(u32(hdr, 108) == 0);  // vox_offset 0.0f
    } else {
        CHECK(std::memcmp(hdr.data() + 4, "ni2\0\r\n\032\n", 8) == 0);
        CHECK(u64(hdr, 168) == 0);
    }
    CHECK(std::vector<uint8_t>(file.begin() + static_cast<std::ptrdiff_t>(header), file.end()) == img);
}

TEST_CASE("nifti read: concatenated gzip members", "[nifti][gzip]") {
    NiftiHeader h = makeHeader({33, 17, 9}, DataType::Int16);
    setAffine(h, shearedAffine());
    const std::vector<uint8_t> native = makeVoxels(DataType::Int16, 33 * 17 * 9);
    const std::string dir = boldcast::test::scratchDir("nifti-gzip-members");
    writeNifti(dir + "/plain.nii", NiftiImage(h, native));
    const std::vector<uint8_t> file = readFileBytes(dir + "/plain.nii");
    REQUIRE(file.size() == 352 + native.size());

    struct Split {
        const char* name;
        std::vector<size_t> cuts;
    };
    const std::vector<Split> splits = {
        {"odd offset inside the voxels", {352 + 1001}},
        {"inside the header", {101}},
        {"three members, one empty", {352 + 3, 352 + 3, 352 + 5001}},
        {"at the header/voxel boundary", {352}},
    };
    for (const Split& s : splits) {
        INFO("split " << s.name);
        std::vector<uint8_t> gz;
        size_t start = 0;
        std::vector<size_t> cuts = s.cuts;
        cuts.push_back(file.size());
        for (size_t cut : cuts) {
            const std::vector<uint8_t> member = gzipMember(file.data() + start, cut - start);
            gz.insert(gz.end(), member.begin(), member.end());
            start = cut;
        }
        const std::string path = dir + "/" + safeName(s.name) + ".nii.gz";
        writeFileBytes(path, gz);
        REQUIRE(gunzipFile(path) == file);  // zlib itself agrees the members decode to the file

        const NiftiImage r = readNifti(path);
        CHECK_FALSE(r.isMapped());
        CHECK(r.header.dims[0] == 33);
        REQUIRE(r.byteCount() == native.size());
        CHECK(std::memcmp(r.bytes(), native.data(), native.size()) == 0);

        const NiftiImage m = readNiftiFromMemory(gz.data(), gz.size(), "members.nii.gz");
        REQUIRE(m.byteCount() == native.size());
        CHECK(std::memcmp(m.bytes(), native.data(), native.size()) == 0);
    }
}

TEST_CASE("nifti read: from memory, plain and gzip", "[nifti]") {
    const ByteOrder order = GENERATE(ByteOrder::Little, ByteOrder::Big);
    const NiftiFormat format = GENERATE(NiftiFormat::Nifti1, NiftiFormat::Nifti2);
    INFO(formatName(format) << " " << orderName(order));
    NiftiHeader h = makeHeader({6, 5, 4}, DataType::Float64);
    const std::vector<uint8_t> native = makeVoxels(DataType::Float64, 120);
    const std::string dir = boldcast::test::scratchDir(std::string("nifti-memory-") + formatName(format) + orderName(order));
    NiftiWriteOptions wo;
    wo.format = format;
    wo.byteOrder = order;
    writeNifti(dir + "/m.nii", NiftiImage(h, native), wo);
    writeNifti(dir + "/m.nii.gz", NiftiImage(h, native), wo);
    for (const char* name : {"/m.nii", "/m.nii.gz"}) {
        INFO(name);
        const std::vector<uint8_t> bytes = readFileBytes(dir + name);
        NiftiImage r = readNiftiFromMemory(bytes.data(), bytes.size(), name);
        CHECK(r.header.format == format);
        CHECK(r.header.byteOrder == order);
        CHECK(r.header.datatype == DataType::Float64);
        r.toNativeByteOrder();
        REQUIRE(r.byteCount() == native.size());
        CHECK(std::memcmp(r.bytes(), native.data(), native.size()) == 0);
    }
}

TEST_CASE("nifti roundtrip: NiftiImage constructed from native voxels", "[nifti]") {
    NiftiHeader h = makeHeader({2, 2, 2}, DataType::Int32);
    std::vector<uint8_t> native(32);
    for (size_t i = 0; i < 8; ++i) {
        const int32_t v = static_cast<int32_t>(i) * -1000003;
        std::memcpy(native.data() + 4 * i, &v, 4);
    }
    NiftiImage img(h, native);
    CHECK_FALSE(img.isMapped());
    CHECK_FALSE(img.needsSwap());
    CHECK(img.voxelCount() == 8);
    for (uint64_t v = 0; v < 8; ++v) CHECK(img.rawValue(v) == static_cast<double>(static_cast<int32_t>(v) * -1000003));
    img.toNativeByteOrder();  // already native: a no-op
    CHECK(std::memcmp(img.bytes(), native.data(), 32) == 0);
}

TEST_CASE("nifti datatype tables", "[nifti]") {
    struct Row {
        DataType t;
        const char* name;
        int bytes, comps, unit;
    };
    const Row rows[] = {
        {DataType::UInt8, "uint8", 1, 1, 1},          {DataType::Int8, "int8", 1, 1, 1},
        {DataType::Int16, "int16", 2, 1, 2},          {DataType::UInt16, "uint16", 2, 1, 2},
        {DataType::Int32, "int32", 4, 1, 4},          {DataType::UInt32, "uint32", 4, 1, 4},
        {DataType::Int64, "int64", 8, 1, 8},          {DataType::UInt64, "uint64", 8, 1, 8},
        {DataType::Float32, "float32", 4, 1, 4},      {DataType::Float64, "float64", 8, 1, 8},
        {DataType::RGB24, "rgb24", 3, 3, 1},          {DataType::RGBA32, "rgba32", 4, 4, 1},
        {DataType::Complex64, "complex64", 8, 2, 4},  {DataType::Complex128, "complex128", 16, 2, 8},
    };
    for (const Row& r : rows) {
        INFO(r.name);
        CHECK(std::string(dataTypeName(r.t)) == r.name);
        CHECK(dataTypeFromName(r.name) == r.t);
        CHECK(bytesPerVoxel(r.t) == r.bytes);
        CHECK(componentsPerVoxel(r.t) == r.comps);
        CHECK(bytesPerComponent(r.t) == r.unit);
        CHECK(isComplex(r.t) == (r.comps == 2));
        CHECK(isColour(r.t) == (r.comps >= 3));
    }
    CHECK_THROWS_AS(dataTypeFromName("float128"), boldcast::Error);
    CHECK(std::string(formatName(NiftiFormat::Nifti1)) == "nifti1");
    CHECK(std::string(formatName(NiftiFormat::Nifti2)) == "nifti2");
    CHECK(std::string(formatName(NiftiFormat::Analyze75)) == "analyze75");
}

TEST_CASE("nifti read: a .hdr/.img pair with no magic is Analyze 7.5", "[nifti][analyze]") {
    // Analyze 7.5 shares the 348-byte layout; it has no magic, no scaling and no orientation.
    const std::string dir = boldcast::test::scratchDir("nifti-analyze");
    NiftiHeader h = makeHeader({7, 5, 3}, DataType::Int16);
    h.pixdim = {1.0, 2.0, 3.0, 4.0, 1, 1, 1, 1};
    h.sclSlope = 2.0;
    setAffine(h, rotatedAffine(false), 2, 2);
    h.pixdim[1] = 2.0;
    h.pixdim[2] = 3.0;
    h.pixdim[3] = 4.0;
    const std::vector<uint8_t> native = makeVoxels(DataType::Int16, 105);
    for (ByteOrder order : {ByteOrder::Little, ByteOrder::Big}) {
        INFO(orderName(order));
        NiftiWriteOptions wo;
        wo.byteOrder = order;
        const std::string stem = dir + "/a-" + (order == ByteOrder::Big ? "be" : "le");
        writeNifti(stem + ".hdr", NiftiImage(h, native), wo);
        std::vector<uint8_t> hdr = readFileBytes(stem + ".hdr");
        REQUIRE(hdr.size() >= 348);
        std::memset(hdr.data() + 344, 0, 4);  // magic "ni1" -> nothing
        writeFileBytes(stem + ".hdr", hdr);
        NiftiImage r = readNifti(stem + ".hdr");
        CHECK(r.header.format == NiftiFormat::Analyze75);
        CHECK(r.header.byteOrder == order);
        CHECK(r.header.dims[0] == 7);
        CHECK_FALSE(r.header.hasScaling());  // scl_slope is not an Analyze field
        CHECK(std::string(r.header.affineSource()) == "pixdim");
        const Mat4 expected = {{{-2.0, 0, 0, 6.0}, {0, 3.0, 0, -6.0}, {0, 0, 4.0, -4.0}, {0, 0, 0, 1}}};
        CHECK(maxAbsDifference(r.header.bestAffine(), expected) < 1e-12);
        CHECK(r.dataPath == stem + ".img");
        r.toNativeByteOrder();
        REQUIRE(r.byteCount() == native.size());
        CHECK(std::memcmp(r.bytes(), native.data(), native.size()) == 0);
        CHECK(r.value(3) == r.rawValue(3));
    }
}

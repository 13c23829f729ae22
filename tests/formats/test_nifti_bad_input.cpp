// Bad input: every malformed file gives a boldcast::Error naming the file and
// the offending field/value ("FILE: FIELD = VALUE: reason", see error.h), never
// a crash, another exception type, or an allocation sized by a lying header.
//
// Bad files are made by writing a good one with writeNifti (in this machine's
// byte order, so that patches are plain memcpy) and patching header bytes at
// the offsets of nifti1.h / nifti2.h:
//   NIfTI-1 (348 bytes): sizeof_hdr 0 (int32), dim 40 (8 x int16), datatype 70 (int16),
//                        bitpix 72 (int16), vox_offset 108 (float32), magic 344 (4 bytes),
//                        extender 348 (4 bytes), first extension esize 352, ecode 356.
//   NIfTI-2 (540 bytes): sizeof_hdr 0 (int32), magic 4 (8 bytes), datatype 12 (int16),
//                        bitpix 14 (int16), dim 16 (8 x int64), vox_offset 168 (int64),
//                        extender 540.
#include <catch2/catch.hpp>

#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "boldcast/error.h"
#include "boldcast/nifti.h"
#include "test_paths.h"

namespace {

using namespace boldcast;
namespace fs = std::filesystem;
using Catch::Contains;

bool hostIsBig() {
    const uint16_t one = 1;
    uint8_t first = 0;
    std::memcpy(&first, &one, 1);
    return first == 0;
}

ByteOrder hostOrder() { return hostIsBig() ? ByteOrder::Big : ByteOrder::Little; }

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

std::vector<uint8_t> gzipBytes(const std::vector<uint8_t>& in) {
    z_stream zs{};
    REQUIRE(deflateInit2(&zs, 6, Z_DEFLATED, 31, 8, Z_DEFAULT_STRATEGY) == Z_OK);
    std::vector<uint8_t> out(deflateBound(&zs, static_cast<uLong>(in.size())) + 64);
    zs.next_in = const_cast<Bytef*>(in.data());
    zs.avail_in = static_cast<uInt>(in.size());
    zs.next_out = out.data();
    zs.avail_out = static_cast<uInt>(out.size());
    REQUIRE(deflate(&zs, Z_FINISH) == Z_STREAM_END);
    out.resize(zs.total_out);
    deflateEnd(&zs);
    return out;
}

template <class T>
void put(std::vector<uint8_t>& b, size_t offset, T v) {
    REQUIRE(offset + sizeof(T) <= b.size());
    std::memcpy(b.data() + offset, &v, sizeof(T));
}

// NIfTI-1 offsets
constexpr size_t kN1SizeofHdr = 0, kN1Dim = 40, kN1Datatype = 70, kN1Bitpix = 72, kN1VoxOffset = 108, kN1Magic = 344;
// NIfTI-2 offsets
constexpr size_t kN2Magic = 4, kN2Datatype = 12, kN2Bitpix = 14, kN2Dim = 16, kN2VoxOffset = 168;

// A good int16 7x5x3 image in this machine's byte order; returns the file's bytes.
std::vector<uint8_t> goodFile(NiftiFormat format, const std::string& path, std::vector<int64_t> dims = {7, 5, 3}) {
    NiftiHeader h = makeHeader(dims, DataType::Int16);
    uint64_t n = 1;
    for (int64_t d : dims) n *= static_cast<uint64_t>(d);
    std::vector<uint8_t> voxels(n * 2);
    uint32_t state = 12345;
    for (auto& b : voxels) {
        state = state * 1664525u + 1013904223u;
        b = static_cast<uint8_t>(state >> 24);
    }
    NiftiWriteOptions wo;
    wo.format = format;
    wo.byteOrder = hostOrder();
    writeNifti(path, NiftiImage(h, voxels), wo);
    return readFileBytes(path);
}

std::string fileName(const std::string& path) { return fs::path(path).filename().string(); }

// Writes `bytes` as `name` (gzipping them when the name ends in .gz) in dir and returns the path.
std::string badFile(const std::string& dir, const std::string& name, const std::vector<uint8_t>& bytes) {
    const std::string path = dir + "/" + name;
    const bool gz = name.size() > 3 && name.substr(name.size() - 3) == ".gz";
    writeFileBytes(path, gz ? gzipBytes(bytes) : bytes);
    return path;
}

// The read must throw a boldcast::Error whose message names the file and contains `what`.
void requireRejected(const std::string& path, const std::string& what) {
    INFO("file " << path << ", expecting a message with '" << what << "'");
    std::string message;
    try {
        (void)readNifti(path);
        FAIL_CHECK("readNifti accepted " << path);
        return;
    } catch (const boldcast::Error& e) {
        message = e.what();
    }
    INFO("message: " << message);
    CHECK_THAT(message, Contains(fileName(path)));
    CHECK_THAT(message, Contains(what));
}

}  // namespace

TEST_CASE("nifti bad input: truncated files (.nii and .nii.gz, NIfTI-1 and NIfTI-2)", "[nifti][bad]") {
    const std::string dir = boldcast::test::scratchDir("nifti-bad-truncated");
    for (NiftiFormat format : {NiftiFormat::Nifti1, NiftiFormat::Nifti2}) {
        const bool n1 = format == NiftiFormat::Nifti1;
        const std::vector<uint8_t> good = goodFile(format, dir + "/good.nii");
        const size_t hdr = n1 ? 348 : 540;
        REQUIRE(good.size() == hdr + 4 + 210);
        struct Cut {
            size_t length;
            const char* field;  // what the message must name
        };
        const std::vector<Cut> cuts = {
            {0, "sizeof_hdr"},       {3, "sizeof_hdr"},          {100, "sizeof_hdr"},
            {hdr - 1, "sizeof_hdr"},  // one byte short of the header
            {hdr + 3, "vox_offset"},  // header complete, extender cut: no room for the voxels at vox_offset
            {hdr + 4 + 105, "dim"},   // half the voxels
            {good.size() - 1, "dim"}, // one byte short
        };
        for (const Cut& c : cuts) {
            for (const char* ext : {".nii", ".nii.gz"}) {
                INFO(formatName(format) << " truncated to " << c.length << " bytes, " << ext);
                const std::vector<uint8_t> bytes(good.begin(), good.begin() + static_cast<std::ptrdiff_t>(c.length));
                const std::string path =
                    badFile(dir, std::string(formatName(format)) + "-cut" + std::to_string(c.length) + ext, bytes);
                requireRejected(path, c.field);
                // The header-only read is as strict about the header.
                if (c.length < hdr) CHECK_THROWS_AS(readNiftiHeader(path), boldcast::Error);
            }
        }
        // Header-only reads of a plain file also check that the promised voxels are there.
        const std::vector<uint8_t> shortData(good.begin(), good.end() - 1);
        const std::string p = badFile(dir, std::string(formatName(format)) + "-short-header-only.nii", shortData);
        CHECK_THROWS_WITH(readNiftiHeader(p), Contains(fileName(p)) && Contains("dim"));
    }
}

TEST_CASE("nifti bad input: wrong magic", "[nifti][bad]") {
    const std::string dir = boldcast::test::scratchDir("nifti-bad-magic");
    {
        const std::vector<uint8_t> good = goodFile(NiftiFormat::Nifti1, dir + "/good1.nii");
        for (const char* magic : {"n+9", "abc", "n+2", "N+1"}) {
            INFO("NIfTI-1 magic " << magic);
            std::vector<uint8_t> b = good;
            std::memcpy(b.data() + kN1Magic, magic, 4);
            requireRejected(badFile(dir, std::string("magic1-") + (magic[0] == 'N' ? "upper" : magic[0] == 'a' ? "abc" : magic + 2) + ".nii", b), "magic");
        }
        // All-zero magic: Analyze 7.5 has no single-file form.
        std::vector<uint8_t> b = good;
        std::memset(b.data() + kN1Magic, 0, 4);
        requireRejected(badFile(dir, "magic1-zero.nii", b), "magic");
        requireRejected(badFile(dir, "magic1-zero.nii.gz", b), "magic");
        // The pair magic in a single file: the voxels would be in an .img that is not there.
        b = good;
        std::memcpy(b.data() + kN1Magic, "ni1", 4);
        requireRejected(badFile(dir, "magic1-pair.nii", b), "magic");
    }
    {
        const std::vector<uint8_t> good = goodFile(NiftiFormat::Nifti2, dir + "/good2.nii");
        const char* bad[] = {"n+1\0\r\n\032\n", "n+2\0\n\r\032\n", "n+2\0\r\n\032\r", "xyz\0\0\0\0\0"};
        int k = 0;
        for (const char* magic : bad) {
            INFO("NIfTI-2 magic variant " << k);
            std::vector<uint8_t> b = good;
            std::memcpy(b.data() + kN2Magic, magic, 8);
            requireRejected(badFile(dir, "magic2-" + std::to_string(k++) + ".nii", b), "magic");
        }
    }
}

TEST_CASE("nifti bad input: sizeof_hdr not 348 or 540", "[nifti][bad]") {
    const std::string dir = boldcast::test::scratchDir("nifti-bad-sizeof");
    const std::vector<uint8_t> good = goodFile(NiftiFormat::Nifti1, dir + "/good.nii");
    for (int32_t v : {349, 0, -348, 347, 540 + 1, 1 << 24}) {
        INFO("sizeof_hdr " << v);
        std::vector<uint8_t> b = good;
        put<int32_t>(b, kN1SizeofHdr, v);
        const std::string path = badFile(dir, "sizeof" + std::to_string(v) + ".nii", b);
        requireRejected(path, "sizeof_hdr");
        requireRejected(path, "sizeof_hdr = " + std::to_string(v));
        requireRejected(badFile(dir, "sizeof" + std::to_string(v) + ".nii.gz", b), "sizeof_hdr");
    }
}

TEST_CASE("nifti bad input: dim[0] out of 1..7", "[nifti][bad]") {
    const std::string dir = boldcast::test::scratchDir("nifti-bad-dim0");
    const std::vector<uint8_t> g1 = goodFile(NiftiFormat::Nifti1, dir + "/good1.nii");
    const std::vector<uint8_t> g2 = goodFile(NiftiFormat::Nifti2, dir + "/good2.nii");
    for (int v : {0, 8, -1, 32767}) {
        INFO("dim[0] = " << v);
        std::vector<uint8_t> b = g1;
        put<int16_t>(b, kN1Dim, static_cast<int16_t>(v));
        requireRejected(badFile(dir, "n1-dim0-" + std::to_string(v) + ".nii", b), "dim[0] = " + std::to_string(v));
        requireRejected(badFile(dir, "n1-dim0-" + std::to_string(v) + ".nii.gz", b), "dim[0]");
        b = g2;
        put<int64_t>(b, kN2Dim, v);
        requireRejected(badFile(dir, "n2-dim0-" + std::to_string(v) + ".nii", b), "dim[0] = " + std::to_string(v));
    }
}

TEST_CASE("nifti bad input: zero and negative dims", "[nifti][bad]") {
    const std::string dir = boldcast::test::scratchDir("nifti-bad-dims");
    const std::vector<uint8_t> g1 = goodFile(NiftiFormat::Nifti1, dir + "/good1.nii");
    const std::vector<uint8_t> g2 = goodFile(NiftiFormat::Nifti2, dir + "/good2.nii");
    struct Case {
        int index;
        int value;
    };
    for (const Case& c : {Case{3, 0}, Case{1, 0}, Case{2, -5}, Case{1, -32768}}) {
        const std::string field = "dim[" + std::to_string(c.index) + "] = " + std::to_string(c.value);
        INFO(field);
        std::vector<uint8_t> b = g1;
        put<int16_t>(b, kN1Dim + 2 * static_cast<size_t>(c.index), static_cast<int16_t>(c.value));
        requireRejected(badFile(dir, "n1-" + std::to_string(c.index) + "_" + std::to_string(c.value) + ".nii", b), field);
        b = g2;
        put<int64_t>(b, kN2Dim + 8 * static_cast<size_t>(c.index), c.value);
        requireRejected(badFile(dir, "n2-" + std::to_string(c.index) + "_" + std::to_string(c.value) + ".nii.gz", b), field);
    }
    // A dim past dim[0] may be anything (with_extension.nii.gz stores 0s there): not an error.
    std::vector<uint8_t> b = g1;
    put<int16_t>(b, kN1Dim + 2 * 5, 0);
    put<int16_t>(b, kN1Dim + 2 * 7, -3);
    const std::string ok = badFile(dir, "n1-ignored-dims.nii", b);
    const NiftiImage img = readNifti(ok);
    CHECK(img.header.ndim == 3);
    CHECK(img.header.dims[4] == 1);
    CHECK(img.header.dims[6] == 1);
}

TEST_CASE("nifti bad input: dims whose product overflows 64 bits", "[nifti][bad]") {
    const std::string dir = boldcast::test::scratchDir("nifti-bad-overflow");
    {
        // NIfTI-1: seven dims of 32767 -> 2^105 voxels.
        std::vector<uint8_t> b = goodFile(NiftiFormat::Nifti1, dir + "/good1.nii");
        put<int16_t>(b, kN1Dim, 7);
        for (size_t i = 1; i <= 7; ++i) put<int16_t>(b, kN1Dim + 2 * i, 32767);
        requireRejected(badFile(dir, "n1-overflow.nii", b), "dim");
        requireRejected(badFile(dir, "n1-overflow.nii.gz", b), "dim");
    }
    const std::vector<uint8_t> g2 = goodFile(NiftiFormat::Nifti2, dir + "/good2.nii");
    struct Case {
        const char* name;
        std::vector<int64_t> dims;
    };
    const std::vector<Case> cases = {
        {"2^32 x 2^32 (wraps to 0)", {int64_t(1) << 32, int64_t(1) << 32, 1}},
        {"2^62 x 4 (wraps to 0)", {int64_t(1) << 62, 4, 1}},
        {"int64 max x 2", {std::numeric_limits<int64_t>::max(), 2, 1}},
        {"2^62 x 1 x 1 int16 bytes (2^63)", {int64_t(1) << 62, 1, 1}},
        {"2^21 x 2^21 x 2^21", {int64_t(1) << 21, int64_t(1) << 21, int64_t(1) << 21}},
    };
    int k = 0;
    for (const Case& c : cases) {
        INFO("NIfTI-2 dims " << c.name);
        std::vector<uint8_t> b = g2;
        put<int64_t>(b, kN2Dim, 3);
        for (size_t i = 0; i < 3; ++i) put<int64_t>(b, kN2Dim + 8 * (i + 1), c.dims[i]);
        requireRejected(badFile(dir, "n2-overflow-" + std::to_string(k) + ".nii", b), "dim");
        requireRejected(badFile(dir, "n2-overflow-" + std::to_string(k) + ".nii.gz", b), "dim");
        ++k;
    }
}

TEST_CASE("nifti bad input: dims larger than the file are rejected before allocating", "[nifti][bad]") {
    const std::string dir = boldcast::test::scratchDir("nifti-bad-toolarge");
    {
        // NIfTI-1: 32767^3 int16 voxels = 70 TB promised by a 562-byte file.
        std::vector<uint8_t> b = goodFile(NiftiFormat::Nifti1, dir + "/good1.nii");
        for (size_t i = 1; i <= 3; ++i) put<int16_t>(b, kN1Dim + 2 * i, 32767);
        requireRejected(badFile(dir, "n1-huge.nii", b), "dim");
        requireRejected(badFile(dir, "n1-huge.nii.gz", b), "dim");
        CHECK_THROWS_AS(readNiftiHeader(dir + "/n1-huge.nii"), boldcast::Error);
    }
    {
        // NIfTI-2: 2^20 x 2^20 x 2^20 int16 = 2^61 bytes (fits int64, not the file).
        std::vector<uint8_t> b = goodFile(NiftiFormat::Nifti2, dir + "/good2.nii");
        for (size_t i = 1; i <= 3; ++i) put<int64_t>(b, kN2Dim + 8 * i, int64_t(1) << 20);
        requireRejected(badFile(dir, "n2-huge.nii", b), "dim");
        requireRejected(badFile(dir, "n2-huge.nii.gz", b), "dim");
        CHECK_THROWS_AS(readNiftiHeader(dir + "/n2-huge.nii"), boldcast::Error);
        // From memory too.
        CHECK_THROWS_WITH(readNiftiFromMemory(b.data(), b.size(), "huge-in-memory.nii"), Contains("huge-in-memory.nii"));
    }
    {
        // A gzip file whose header promises 1 GB of voxels that are not in the stream: the
        // reader may allocate what deflate could expand to, but must end with an Error.
        std::vector<uint8_t> b = goodFile(NiftiFormat::Nifti1, dir + "/good3.nii");
        put<int16_t>(b, kN1Dim + 2, 1024);
        put<int16_t>(b, kN1Dim + 4, 1024);
        put<int16_t>(b, kN1Dim + 6, 512);
        requireRejected(badFile(dir, "n1-1GB.nii.gz", b), "dim");
    }
}

TEST_CASE("nifti bad input: bitpix inconsistent with datatype", "[nifti][bad]") {
    const std::string dir = boldcast::test::scratchDir("nifti-bad-bitpix");
    const std::vector<uint8_t> g1 = goodFile(NiftiFormat::Nifti1, dir + "/good1.nii");
    const std::vector<uint8_t> g2 = goodFile(NiftiFormat::Nifti2, dir + "/good2.nii");
    for (int v : {8, 32, 0, -16, 15}) {
        INFO("bitpix " << v << " for int16");
        std::vector<uint8_t> b = g1;
        put<int16_t>(b, kN1Bitpix, static_cast<int16_t>(v));
        requireRejected(badFile(dir, "n1-bitpix" + std::to_string(v) + ".nii", b), "bitpix = " + std::to_string(v));
        b = g2;
        put<int16_t>(b, kN2Bitpix, static_cast<int16_t>(v));
        requireRejected(badFile(dir, "n2-bitpix" + std::to_string(v) + ".nii", b), "bitpix = " + std::to_string(v));
    }
}

TEST_CASE("nifti bad input: unknown or unsupported datatype", "[nifti][bad]") {
    const std::string dir = boldcast::test::scratchDir("nifti-bad-datatype");
    const std::vector<uint8_t> g1 = goodFile(NiftiFormat::Nifti1, dir + "/good1.nii");
    const std::vector<uint8_t> g2 = goodFile(NiftiFormat::Nifti2, dir + "/good2.nii");
    struct Case {
        int code;
        int bitpix;
    };
    // 3: no such code; 1536 float128; 2048 complex256; 1 binary; 0 unknown; 2305 near rgba32.
    for (const Case& c : {Case{3, 16}, Case{1536, 128}, Case{2048, 256}, Case{1, 1}, Case{0, 16}, Case{2305, 32},
                          Case{-4, 16}}) {
        const std::string field = "datatype = " + std::to_string(c.code);
        INFO(field);
        std::vector<uint8_t> b = g1;
        put<int16_t>(b, kN1Datatype, static_cast<int16_t>(c.code));
        put<int16_t>(b, kN1Bitpix, static_cast<int16_t>(c.bitpix));
        requireRejected(badFile(dir, "n1-dt" + std::to_string(c.code) + ".nii", b), field);
        b = g2;
        put<int16_t>(b, kN2Datatype, static_cast<int16_t>(c.code));
        put<int16_t>(b, kN2Bitpix, static_cast<int16_t>(c.bitpix));
        requireRejected(badFile(dir, "n2-dt" + std::to_string(c.code) + ".nii.gz", b), field);
    }
}

TEST_CASE("nifti bad input: vox_offset past the end, negative or not a whole number", "[nifti][bad]") {
    const std::string dir = boldcast::test::scratchDir("nifti-bad-voxoffset");
    const std::vector<uint8_t> g1 = goodFile(NiftiFormat::Nifti1, dir + "/good1.nii");
    const std::vector<uint8_t> g2 = goodFile(NiftiFormat::Nifti2, dir + "/good2.nii");
    int k = 0;
    for (float v : {1.0e6f, 563.0f, -352.0f, -1.0f, 352.5f, std::numeric_limits<float>::quiet_NaN(),
                    std::numeric_limits<float>::infinity(), 3.0e38f}) {
        INFO("NIfTI-1 vox_offset " << v);
        std::vector<uint8_t> b = g1;
        put<float>(b, kN1VoxOffset, v);
        const std::string name = "n1-vox-case" + std::to_string(k++);
        requireRejected(badFile(dir, name + ".nii", b), "vox_offset");
        requireRejected(badFile(dir, name + ".nii.gz", b), "vox_offset");
    }
    // 545 is inside the file but leaves one byte too few for the voxels: the message
    // may blame either field (the reader cannot tell which is wrong).
    {
        std::vector<uint8_t> b = g2;
        put<int64_t>(b, kN2VoxOffset, 545);
        for (const char* ext : {".nii", ".nii.gz"}) {
            const std::string path = badFile(dir, std::string("n2-vox545") + ext, b);
            CHECK_THROWS_WITH(readNifti(path), Contains("n2-vox545") && (Contains("vox_offset") || Contains("dim")));
        }
    }
    for (int64_t v : {int64_t(1) << 40, int64_t(-544), int64_t(-1), std::numeric_limits<int64_t>::min()}) {
        INFO("NIfTI-2 vox_offset " << v);
        std::vector<uint8_t> b = g2;
        put<int64_t>(b, kN2VoxOffset, v);
        const std::string name = "n2-vox" + std::to_string(v);
        requireRejected(badFile(dir, name + ".nii", b), "vox_offset");
        requireRejected(badFile(dir, name + ".nii.gz", b), "vox_offset");
    }
    // The exact value is named: "vox_offset = 1000000".
    std::vector<uint8_t> b = g1;
    put<float>(b, kN1VoxOffset, 1.0e6f);
    requireRejected(badFile(dir, "n1-vox-value.nii", b), "vox_offset = 1000000");
}

TEST_CASE("nifti bad input: corrupt and truncated gzip streams", "[nifti][bad][gzip]") {
    const std::string dir = boldcast::test::scratchDir("nifti-bad-gzip");
    // Random voxels: the deflate stream is as long as the data, so flips land in real codes.
    goodFile(NiftiFormat::Nifti1, dir + "/good.nii.gz", {32, 32, 16});
    const std::vector<uint8_t> gz = readFileBytes(dir + "/good.nii.gz");
    REQUIRE(gz.size() > 4000);
    REQUIRE(gz[0] == 0x1f);
    REQUIRE(gz[1] == 0x8b);
    REQUIRE_NOTHROW(readNifti(dir + "/good.nii.gz"));

    SECTION("a flipped byte inside the deflate stream") {
        // Near the start the flip may decode to a garbage header, which any field check may
        // catch first: only an Error naming the file is required there.
        {
            std::vector<uint8_t> b = gz;
            b[40] = static_cast<uint8_t>(b[40] ^ 0x5a);
            writeFileBytes(dir + "/flip40.nii.gz", b);
            requireRejected(dir + "/flip40.nii.gz", "");
        }
        // Inside the voxels' codes the header is intact: the gzip layer must notice
        // (bad codes, or at the latest the CRC32 check at the end of the member).
        for (size_t at : {gz.size() / 3, gz.size() / 2, gz.size() * 2 / 3, gz.size() - 20}) {
            INFO("byte " << at << " of " << gz.size() << " flipped");
            std::vector<uint8_t> b = gz;
            b[at] = static_cast<uint8_t>(b[at] ^ 0x5a);
            const std::string path = dir + "/flip" + std::to_string(at) + ".nii.gz";
            writeFileBytes(path, b);
            requireRejected(path, "gzip");
        }
    }
    SECTION("a flipped byte in the trailer (CRC32, ISIZE)") {
        for (size_t back : {size_t(8), size_t(5), size_t(4), size_t(1)}) {
            INFO("trailer byte at size-" << back << " flipped");
            std::vector<uint8_t> b = gz;
            b[b.size() - back] = static_cast<uint8_t>(b[b.size() - back] ^ 0x01);
            const std::string path = dir + "/trailer" + std::to_string(back) + ".nii.gz";
            writeFileBytes(path, b);
            requireRejected(path, "gzip");
        }
    }
    SECTION("a truncated gzip stream") {
        for (size_t keep : {size_t(2), size_t(10), size_t(200), gz.size() / 2, gz.size() - 9, gz.size() - 8,
                            gz.size() - 4, gz.size() - 1}) {
            INFO("gzip truncated to " << keep << " of " << gz.size() << " bytes");
            const std::vector<uint8_t> b(gz.begin(), gz.begin() + static_cast<std::ptrdiff_t>(keep));
            const std::string path = dir + "/gzcut" + std::to_string(keep) + ".nii.gz";
            writeFileBytes(path, b);
            requireRejected(path, "gzip");
        }
    }
    SECTION("a bad gzip header (compression method not deflate)") {
        std::vector<uint8_t> b = gz;
        b[2] = 7;
        const std::string path = dir + "/method.nii.gz";
        writeFileBytes(path, b);
        requireRejected(path, "gzip");
    }
}

TEST_CASE("nifti bad input: a .hdr without its .img and an .img without its .hdr", "[nifti][bad][pair]") {
    const std::string dir = boldcast::test::scratchDir("nifti-bad-pair");
    NiftiHeader h = makeHeader({4, 4, 4}, DataType::UInt8);
    for (const char* ext : {"", ".gz"}) {
        INFO("pair compression '" << ext << "'");
        const std::string stem = dir + "/p" + (ext[0] ? "gz" : "");
        writeNifti(stem + ".hdr" + ext, NiftiImage(h, std::vector<uint8_t>(64, 3)));
        REQUIRE(fs::exists(stem + ".img" + ext));
        REQUIRE_NOTHROW(readNifti(stem + ".hdr" + ext));
        const std::string img = stem + ".img" + ext;
        const std::string hdr = stem + ".hdr" + ext;
        fs::rename(img, img + ".away");
        CHECK_THROWS_AS(readNifti(hdr), boldcast::Error);
        CHECK_THROWS_WITH(readNifti(hdr), Contains(fileName(hdr)) && Contains(".img"));
        // A header-only read does not need the image.
        CHECK_NOTHROW(readNiftiHeader(hdr));
        fs::rename(img + ".away", img);
        fs::rename(hdr, hdr + ".away");
        CHECK_THROWS_AS(readNifti(img), boldcast::Error);
        CHECK_THROWS_WITH(readNifti(img), Contains(fileName(img)) && Contains(".hdr"));
        fs::rename(hdr + ".away", hdr);
        // An image file too short for the header's dims.
        const std::vector<uint8_t> full = readFileBytes(img);
        if (!ext[0]) {
            writeFileBytes(img, std::vector<uint8_t>(full.begin(), full.end() - 1));
            CHECK_THROWS_WITH(readNifti(hdr), Contains(fileName(img)) && Contains("dim"));
        }
    }
}

TEST_CASE("nifti bad input: a directory, a nonexistent path, an unreadable file", "[nifti][bad]") {
    const std::string dir = boldcast::test::scratchDir("nifti-bad-paths");
    fs::create_directories(dir + "/folder.nii");
    CHECK_THROWS_AS(readNifti(dir), boldcast::Error);
    CHECK_THROWS_WITH(readNifti(dir), Contains(dir));
    CHECK_THROWS_WITH(readNifti(dir + "/folder.nii"), Contains("folder.nii") && Contains("directory"));
    CHECK_THROWS_WITH(readNiftiHeader(dir + "/folder.nii"), Contains("folder.nii"));

    const std::string missing = dir + "/does-not-exist.nii.gz";
    CHECK_THROWS_AS(readNifti(missing), boldcast::Error);
    CHECK_THROWS_WITH(readNifti(missing), Contains("does-not-exist.nii.gz"));
    CHECK_THROWS_WITH(readNifti(dir + "/missing.hdr"), Contains("missing."));

    // An empty file name.
    CHECK_THROWS_AS(readNifti(""), boldcast::Error);

    // chmod 000 does not stop root (these tests usually run as root in the
    // build containers), so the unreadable-file check only runs for other users.
    if (::geteuid() != 0) {
        const std::string locked = dir + "/locked.nii";
        goodFile(NiftiFormat::Nifti1, locked);
        REQUIRE(::chmod(locked.c_str(), 0) == 0);
        CHECK_THROWS_AS(readNifti(locked), boldcast::Error);
        CHECK_THROWS_WITH(readNifti(locked), Contains("locked.nii"));
        ::chmod(locked.c_str(), 0644);
    } else {
        WARN("running as root: chmod 000 does not make a file unreadable, unreadable-file check skipped");
    }
}

TEST_CASE("nifti bad input: in-memory bytes name the given name", "[nifti][bad]") {
    const std::vector<uint8_t> junk = {0x05, 0x33, 0xd3, 0xaa, 0, 1, 2, 3, 4, 5, 6, 7};
    CHECK_THROWS_WITH(readNiftiFromMemory(junk.data(), junk.size(), "junk-bytes"),
                      Contains("junk-bytes") && Contains("sizeof_hdr"));
    CHECK_THROWS_WITH(readNiftiFromMemory(junk.data(), 0, "empty-bytes"), Contains("empty-bytes"));
    const std::vector<uint8_t> gzJunk = {0x1f, 0x8b, 8, 0, 0, 0, 0, 0, 0, 3, 0xff, 0xff, 0xff};
    CHECK_THROWS_WITH(readNiftiFromMemory(gzJunk.data(), gzJunk.size(), "gz-junk"), Contains("gz-junk") && Contains("gzip"));
}

TEST_CASE("nifti bad input: broken extensions never crash and never change the voxels", "[nifti][bad][extension]") {
    // A bad esize does not make the voxel position ambiguous (vox_offset says where they
    // are), so the reader may skip the extension chain with a warning instead of failing.
    const std::string dir = boldcast::test::scratchDir("nifti-bad-esize");
    NiftiHeader h = makeHeader({7, 5, 3}, DataType::Int16);
    NiftiExtension e;
    e.code = 6;
    e.data.assign(24, 'x');
    e.size = 32;
    h.extensions = {e};
    std::vector<uint8_t> voxels(210);
    for (size_t i = 0; i < voxels.size(); ++i) voxels[i] = static_cast<uint8_t>(i * 7);
    NiftiWriteOptions wo;
    wo.byteOrder = hostOrder();
    writeNifti(dir + "/ext.nii", NiftiImage(h, voxels), wo);
    const std::vector<uint8_t> good = readFileBytes(dir + "/ext.nii");
    REQUIRE(good.size() == 352 + 32 + 210);
    REQUIRE(good[348] == 1);

    for (int32_t esize : {8000, 0, 7, 8, 20, -16, std::numeric_limits<int32_t>::max()}) {
        INFO("esize " << esize);
        std::vector<uint8_t> b = good;
        put<int32_t>(b, 352, esize);
        const std::string path = badFile(dir, "esize" + std::to_string(esize) + ".nii", b);
        try {
            const NiftiImage img = readNifti(path);
            // Accepted: the voxels are still those at vox_offset, and the oddity is reported.
            CHECK(img.header.voxOffset == 384);
            REQUIRE(img.byteCount() == voxels.size());
            CHECK(std::memcmp(img.bytes(), voxels.data(), voxels.size()) == 0);
            CHECK(img.header.extensions.empty());
            REQUIRE_FALSE(img.header.warnings.empty());
            CHECK_THAT(img.header.warnings[0], Contains("esize"));
        } catch (const boldcast::Error& err) {
            CHECK_THAT(std::string(err.what()), Contains(fileName(path)) && Contains("esize"));
        }
    }
}

TEST_CASE("nifti bad input: every header byte set to 0x00, 0x7f or 0xff never crashes", "[nifti][bad][sweep]") {
    const std::string dir = boldcast::test::scratchDir("nifti-bad-sweep");
    for (NiftiFormat format : {NiftiFormat::Nifti1, NiftiFormat::Nifti2}) {
        const std::vector<uint8_t> good = goodFile(format, dir + "/good.nii");
        const size_t hdr = format == NiftiFormat::Nifti1 ? 352 : 544;
        int accepted = 0, rejected = 0;
        for (size_t at = 0; at < hdr; ++at) {
            for (uint8_t value : {uint8_t(0x00), uint8_t(0x7f), uint8_t(0xff)}) {
                std::vector<uint8_t> b = good;
                if (b[at] == value) continue;
                b[at] = value;
                const std::string name = std::string(formatName(format)) + "-byte" + std::to_string(at) + ".nii";
                try {
                    NiftiImage img = readNiftiFromMemory(b.data(), b.size(), name);
                    // Whatever was accepted must be self-consistent.
                    if (img.byteCount() != img.header.dataBytes()) {
                        INFO(name << " value " << int(value));
                        CHECK(img.byteCount() == img.header.dataBytes());
                    }
                    if (img.byteCount() > 0) (void)img.rawValue(img.voxelCount() - 1);
                    ++accepted;
                } catch (const boldcast::Error& err) {
                    const std::string m = err.what();
                    if (m.find(name) == std::string::npos) {
                        INFO("message: " << m);
                        CHECK_THAT(m, Contains(name));
                    }
                    ++rejected;
                }
            }
        }
        INFO(formatName(format) << ": " << accepted << " accepted, " << rejected << " rejected");
        CHECK(rejected > 0);
        CHECK(accepted > 0);
    }
}

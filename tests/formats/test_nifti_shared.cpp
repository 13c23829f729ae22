// Real NIfTI files written by other tools (FIXTURES/nifti, see tests/support/test_paths.h):
// the 48-orientation brain collection and the test files of a JavaScript reader.
#include <catch2/catch.hpp>

#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "boldcast/affine.h"
#include "boldcast/error.h"
#include "boldcast/nifti.h"
#include "md5.h"
#include "test_paths.h"

namespace {

using namespace boldcast;
namespace fs = std::filesystem;

// Skips the test (CTest: "Skipped", with the reason) when the fixtures are absent.
std::string niftiData() { return boldcast::test::requireFixture("nifti") + "/"; }

uint32_t crcOf(const NiftiImage& img) {
    // zlib's crc32 takes uInt lengths: feed it in chunks.
    uLong crc = crc32(0L, Z_NULL, 0);
    const uint8_t* p = img.bytes();
    size_t left = img.byteCount();
    while (left > 0) {
        const size_t n = std::min<size_t>(left, 1u << 30);
        crc = crc32(crc, p, static_cast<uInt>(n));
        p += n;
        left -= n;
    }
    return static_cast<uint32_t>(crc);
}

std::string md5Of(const NiftiImage& img) { return boldcast::test::md5Hex(img.bytes(), img.byteCount()); }

void checkAffine(const Mat4& actual, const Mat4& expected, double tol) {
    INFO("affine row 0: " << actual[0][0] << " " << actual[0][1] << " " << actual[0][2] << " " << actual[0][3]);
    INFO("affine row 1: " << actual[1][0] << " " << actual[1][1] << " " << actual[1][2] << " " << actual[1][3]);
    INFO("affine row 2: " << actual[2][0] << " " << actual[2][1] << " " << actual[2][2] << " " << actual[2][3]);
    CHECK(maxAbsDifference(actual, expected) <= tol);
}

}  // namespace

TEST_CASE("md5: RFC 1321 test vectors", "[md5]") {
    auto md5 = [](const std::string& s) {
        return boldcast::test::md5Hex(reinterpret_cast<const uint8_t*>(s.data()), s.size());
    };
    CHECK(md5("") == "d41d8cd98f00b204e9800998ecf8427e");
    CHECK(md5("a") == "0cc175b9c0f1b6a831c399e269772661");
    CHECK(md5("abc") == "900150983cd24fb0d6963f7d28e17f72");
    CHECK(md5("message digest") == "f96b697d7cb7938d525a2f31aaf161d0");
    CHECK(md5("abcdefghijklmnopqrstuvwxyz") == "c3fcd3d76192e4007dfb496cca67e13b");
    CHECK(md5("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789") ==
          "d174ab98d277d9f5a5611c2c9f419d9f");
    CHECK(md5("12345678901234567890123456789012345678901234567890123456789012345678901234567890") ==
          "57edf4a22be3c955ac49da2e2107b67a");
    CHECK(md5(std::string(1000000, 'a')) == "7707d6ae4e027c70eea2a935c2296f21");
    // Padding boundaries: 55, 56 and 64 bytes (values from Python's hashlib).
    CHECK(md5(std::string(55, 'x')) == "04364420e25c512fd958a70738aa8f72");
    CHECK(md5(std::string(56, 'x')) == "668a72d5ba17f08e62dabcafad6db14b");
    CHECK(md5(std::string(64, 'x')) == "c1bb4f81d892b2d57947682aeb252456");
}

// ------------------------------------------------------------- orientation/

// The file names are nibabel's aff2axcodes of the file's affine: the direction
// each voxel axis points *toward* ("LPS": i runs to Left, j to Posterior, k to
// Superior), which is what axisOrientation(...).code() reports too.
TEST_CASE("nifti shared: the 48 orientation files agree once reoriented to RAS+", "[nifti][shared][orientation]") {
    const std::string dir = niftiData() + "orientation/";
    REQUIRE(fs::is_directory(dir));
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(dir)) {
        const std::string n = e.path().filename().string();
        if (n.size() > 7 && n.substr(n.size() - 7) == ".nii.gz") names.push_back(n);
    }
    std::sort(names.begin(), names.end());
    REQUIRE(names.size() == 48);

    for (const std::string& name : names) {
        INFO("file " << name);
        const std::string stem = name.substr(0, name.size() - 7);
        const NiftiImage img = readNifti(dir + name);
        const NiftiHeader& h = img.header;
        CHECK(h.format == NiftiFormat::Nifti1);
        CHECK(h.datatype == DataType::UInt8);
        CHECK(h.ndim == 3);
        CHECK(h.sformCode > 0);
        CHECK(h.qformCode == 0);
        CHECK(h.voxOffset == 352);
        // scl_slope 0.3629564 (float32), scl_inter 0: scaled, but the README's md5 is of the raw bytes.
        CHECK(h.sclSlope == static_cast<double>(0.3629564046859741f));
        CHECK(h.sclInter == 0.0);
        CHECK(h.hasScaling());
        CHECK(std::string(h.affineSource()) == "sform");
        CHECK(axisOrientation(h.bestAffine()).code() == stem);
        CHECK_FALSE(img.isMapped());
        REQUIRE(img.byteCount() == 64u * 79u * 67u);

        const NiftiImage ras = reorientToRAS(img);
        CHECK(ras.header.ndim == 3);
        CHECK(ras.header.dims[0] == 64);
        CHECK(ras.header.dims[1] == 79);
        CHECK(ras.header.dims[2] == 67);
        CHECK(ras.header.datatype == DataType::UInt8);
        REQUIRE(ras.byteCount() == 64u * 79u * 67u);
        CHECK(md5Of(ras) == "36598aedf3fd504574c9adbf33d16784");
        const Mat4 a = ras.header.bestAffine();
        CHECK(axisOrientation(a).code() == "RAS");
        const Vec3 origin = transformPoint(a, {0.0, 0.0, 0.0});
        CHECK(origin[0] == Approx(-75.763).margin(1e-3));
        CHECK(origin[1] == Approx(-110.763).margin(1e-3));
        CHECK(origin[2] == Approx(-71.763).margin(1e-3));
        // Voxel sizes (nibabel: 2.3852322, 2.3897538, 2.3664863) on the diagonal.
        CHECK(a[0][0] == Approx(2.3852322).epsilon(1e-6));
        CHECK(a[1][1] == Approx(2.3897538).epsilon(1e-6));
        CHECK(a[2][2] == Approx(2.3664863).epsilon(1e-6));
        // Both forms updated: whichever form the reoriented header prefers says RAS.
        if (ras.header.sformCode > 0) CHECK(axisOrientation(ras.header.sformAffine()).code() == "RAS");
        if (ras.header.qformCode > 0) CHECK(axisOrientation(ras.header.qformAffine()).code() == "RAS");
    }
}

TEST_CASE("nifti shared: reorientToRAS of an RAS+ file is the identity", "[nifti][shared][orientation]") {
    const NiftiImage img = readNifti(niftiData() + "orientation/RAS.nii.gz");
    const NiftiImage ras = reorientToRAS(img);
    REQUIRE(ras.byteCount() == img.byteCount());
    CHECK(std::memcmp(ras.bytes(), img.bytes(), img.byteCount()) == 0);
    CHECK(maxAbsDifference(ras.header.bestAffine(), img.header.bestAffine()) < 1e-9);
}

// ------------------------------------------------------------------- njs/

TEST_CASE("nifti shared: avg152T1_LR_nifti.nii (big-endian uint8, sform only, pixdim[0] 0, slope 0)",
          "[nifti][shared][njs]") {
    for (const char* name : {"avg152T1_LR_nifti.nii", "avg152T1_LR_nifti.nii.gz"}) {
        INFO(name);
        const bool gz = std::string(name).size() > 4 && std::string(name).substr(std::string(name).size() - 3) == ".gz";
        const NiftiImage img = readNifti(niftiData() + "njs/" + name);
        const NiftiHeader& h = img.header;
        CHECK(h.format == NiftiFormat::Nifti1);
        CHECK(h.byteOrder == ByteOrder::Big);
        CHECK(h.datatype == DataType::UInt8);
        CHECK(h.ndim == 3);
        CHECK(h.dims[0] == 91);
        CHECK(h.dims[1] == 109);
        CHECK(h.dims[2] == 91);
        CHECK(h.qformCode == 0);
        CHECK(h.sformCode == 4);
        CHECK(h.pixdim[0] == 0.0);
        CHECK(h.pixdim[1] == 2.0);
        CHECK(h.sclSlope == 0.0);
        CHECK_FALSE(h.hasScaling());
        CHECK(h.voxOffset == 352);
        CHECK(std::string(h.affineSource()) == "sform");
        checkAffine(h.bestAffine(), {{{-2, 0, 0, 90}, {0, 2, 0, -126}, {0, 0, 2, -72}, {0, 0, 0, 1}}}, 0.0);
        CHECK(axisOrientation(h.bestAffine()).code() == "LAS");
        CHECK(img.isMapped() == !gz);
        CHECK_FALSE(img.needsSwap());  // single bytes: nothing to swap
        REQUIRE(img.byteCount() == 91u * 109u * 91u);
        CHECK(crcOf(img) == 1033497386u);
        // Unscaled (slope 0): value is the raw byte.
        CHECK(img.value(12345) == img.rawValue(12345));
    }
}

TEST_CASE("nifti shared: avg152T1_LR_nifti2.nii.gz (NIfTI-2, vox_offset 544)", "[nifti][shared][njs]") {
    const NiftiImage img = readNifti(niftiData() + "njs/avg152T1_LR_nifti2.nii.gz");
    const NiftiHeader& h = img.header;
    CHECK(h.format == NiftiFormat::Nifti2);
    CHECK(h.byteOrder == ByteOrder::Little);
    CHECK(h.datatype == DataType::Float32);
    CHECK(h.bitpix == 32);
    CHECK(h.voxOffset == 544);
    CHECK(h.dims[0] == 91);
    CHECK(h.dims[1] == 109);
    CHECK(h.dims[2] == 91);
    CHECK(h.sformCode == 4);
    CHECK(h.qformCode == 0);
    CHECK_FALSE(h.hasScaling());
    checkAffine(h.bestAffine(), {{{-2, 0, 0, 90}, {0, 2, 0, -126}, {0, 0, 2, -72}, {0, 0, 0, 1}}}, 0.0);
    CHECK_FALSE(img.isMapped());
    REQUIRE(img.byteCount() == 91u * 109u * 91u * 4u);
    CHECK(crcOf(img) == 471047545u);
    // The header alone, through readNiftiHeader, agrees.
    const NiftiHeader only = readNiftiHeader(niftiData() + "njs/avg152T1_LR_nifti2.nii.gz");
    CHECK(only.voxOffset == 544);
    CHECK(only.format == NiftiFormat::Nifti2);
}

TEST_CASE("nifti shared: big.nii.gz and little.nii.gz (float32, qform only) agree once native",
          "[nifti][shared][njs]") {
    NiftiImage big = readNifti(niftiData() + "njs/big.nii.gz");
    NiftiImage little = readNifti(niftiData() + "njs/little.nii.gz");
    CHECK(big.header.byteOrder == ByteOrder::Big);
    CHECK(little.header.byteOrder == ByteOrder::Little);
    for (const NiftiImage* img : {&big, &little}) {
        const NiftiHeader& h = img->header;
        CHECK(h.datatype == DataType::Float32);
        CHECK(h.dims[0] == 64);
        CHECK(h.dims[1] == 64);
        CHECK(h.dims[2] == 21);
        CHECK(h.qformCode == 1);
        CHECK(h.sformCode == 0);
        CHECK(h.pixdim[0] == -1.0);
        CHECK(std::string(h.affineSource()) == "qform");
        // nibabel: diag(-4, 4, 6), no offset.
        checkAffine(h.bestAffine(), {{{-4, 0, 0, 0}, {0, 4, 0, 0}, {0, 0, 6, 0}, {0, 0, 0, 1}}}, 1e-6);
    }
    CHECK(big.header.ndim == 3);
    CHECK(little.header.ndim == 4);
    CHECK(little.header.dims[3] == 1);
    CHECK(big.header.sclSlope == 0.0);
    CHECK(little.header.sclSlope == 1.0);
    CHECK(crcOf(big) == 3243691439u);
    CHECK(crcOf(little) == 4006845507u);
    // Same voxels: once both are native, the bytes are identical.
    CHECK(big.rawValue(64 * 64 * 10 + 64 * 32 + 32) == little.rawValue(64 * 64 * 10 + 64 * 32 + 32));
    big.toNativeByteOrder();
    little.toNativeByteOrder();
    REQUIRE(big.byteCount() == little.byteCount());
    CHECK(std::memcmp(big.bytes(), little.bytes(), big.byteCount()) == 0);
}

TEST_CASE("nifti shared: 5D_small.nii (dim[0] = 5, scaled uint8)", "[nifti][shared][njs]") {
    const NiftiImage img = readNifti(niftiData() + "njs/5D_small.nii");
    const NiftiHeader& h = img.header;
    CHECK(h.ndim == 5);
    CHECK(h.dims[0] == 1);
    CHECK(h.dims[1] == 2);
    CHECK(h.dims[2] == 3);
    CHECK(h.dims[3] == 1);
    CHECK(h.dims[4] == 3);
    CHECK(h.dims[5] == 1);
    CHECK(h.dims[6] == 1);
    CHECK(h.voxelCount() == 18);
    CHECK(h.timepoints() == 1);
    CHECK(h.datatype == DataType::UInt8);
    CHECK(h.qformCode == 2);
    CHECK(h.sformCode == 1);
    CHECK(img.isMapped());
    REQUIRE(img.byteCount() == 18);
    CHECK(crcOf(img) == 1168954819u);
    // Raw bytes and scaled values as nibabel gives them.
    const int raw[18] = {11, 61, 231, 229, 13, 249, 255, 230, 159, 96, 51, 0, 73, 128, 1, 100, 114, 137};
    const double slope = static_cast<double>(0.0027581409085541964f);
    const double inter = static_cast<double>(0.07691901922225952f);
    CHECK(h.hasScaling());
    CHECK(h.sclSlope == slope);
    CHECK(h.sclInter == inter);
    for (uint64_t v = 0; v < 18; ++v) {
        INFO("voxel " << v);
        CHECK(img.rawValue(v) == raw[v]);
        CHECK(img.value(v) == Approx(slope * raw[v] + inter).epsilon(1e-12));
    }
    CHECK(img.value(0) == Approx(0.10725856921635568).epsilon(1e-12));
    CHECK(img.value(17) == Approx(0.4547843236941844).epsilon(1e-12));
    CHECK(axisOrientation(h.bestAffine()).code() == "PSR");
}

TEST_CASE("nifti shared: 5D_zeros.nii.gz (5D, 33 MB)", "[nifti][shared][njs]") {
    const NiftiImage img = readNifti(niftiData() + "njs/5D_zeros.nii.gz");
    const NiftiHeader& h = img.header;
    CHECK(h.ndim == 5);
    CHECK(h.dims[0] == 256);
    CHECK(h.dims[1] == 256);
    CHECK(h.dims[2] == 170);
    CHECK(h.dims[3] == 1);
    CHECK(h.dims[4] == 3);
    CHECK(h.datatype == DataType::UInt8);
    REQUIRE(img.byteCount() == 33423360u);
    CHECK(crcOf(img) == 2980574675u);
}

TEST_CASE("nifti shared: air.hdr.gz/air.img.gz and air2 (gzipped pairs, NIfTI-1 and NIfTI-2)", "[nifti][shared][njs]") {
    struct Pair {
        const char* hdr;
        const char* img;
        NiftiFormat format;
    };
    for (const Pair& p : {Pair{"air.hdr.gz", "air.img.gz", NiftiFormat::Nifti1},
                          Pair{"air2.hdr.gz", "air2.img.gz", NiftiFormat::Nifti2}}) {
        for (const char* open : {p.hdr, p.img}) {
            INFO("pair " << p.hdr << " opened as " << open);
            const NiftiImage img = readNifti(niftiData() + "njs/" + open);
            const NiftiHeader& h = img.header;
            CHECK(h.format == p.format);
            CHECK(h.byteOrder == ByteOrder::Little);
            CHECK(h.datatype == DataType::Float32);
            CHECK(h.dims[0] == 79);
            CHECK(h.dims[1] == 67);
            CHECK(h.dims[2] == 64);
            CHECK(h.sformCode == 1);
            CHECK(h.qformCode == 0);
            CHECK(h.voxOffset == 0);
            CHECK(img.headerPath == niftiData() + "njs/" + p.hdr);
            CHECK(img.dataPath == niftiData() + "njs/" + p.img);
            CHECK_FALSE(img.isMapped());
            CHECK(axisOrientation(h.bestAffine()).code() == "AIR");
            REQUIRE(img.byteCount() == 79u * 67u * 64u * 4u);
            CHECK(crcOf(img) == 692149477u);
        }
    }
}

TEST_CASE("nifti shared: with_extension.nii.gz (big-endian, one extension, vox_offset 736)", "[nifti][shared][njs]") {
    const NiftiImage img = readNifti(niftiData() + "njs/with_extension.nii.gz");
    const NiftiHeader& h = img.header;
    CHECK(h.byteOrder == ByteOrder::Big);
    CHECK(h.datatype == DataType::UInt8);
    CHECK(h.voxOffset == 736);
    REQUIRE(h.extensions.size() == 1);
    CHECK(h.extensions[0].code == 0);
    CHECK(h.extensions[0].size == 384);
    CHECK(h.extensions[0].data.size() == 376);
    CHECK(h.ndim == 4);
    CHECK(h.dims[0] == 161);
    CHECK(h.dims[1] == 191);
    CHECK(h.dims[2] == 151);
    CHECK(h.dims[3] == 1);
    // Stored as 0 past dim[0]; the header reports 1.
    CHECK(h.dims[4] == 1);
    CHECK(h.dims[5] == 1);
    CHECK(h.dims[6] == 1);
    CHECK(h.qformCode == 3);
    CHECK(h.sformCode == 3);
    CHECK(axisOrientation(h.bestAffine()).code() == "LPI");
    REQUIRE(img.byteCount() == 161u * 191u * 151u);
    CHECK(crcOf(img) == 4256514273u);  // from nibabel's unscaled array (not in the README)
    // Extensions are parsed in a header-only read too.
    NiftiReadOptions ro;
    ro.headerOnly = true;
    const NiftiImage only = readNifti(niftiData() + "njs/with_extension.nii.gz", ro);
    REQUIRE(only.header.extensions.size() == 1);
    CHECK(only.header.extensions[0].size == 384);
}

TEST_CASE("nifti shared: not-nifti.nii is rejected with a clear error", "[nifti][shared][njs]") {
    const std::string path = niftiData() + "njs/not-nifti.nii";
    REQUIRE(fs::exists(path));
    CHECK_THROWS_AS(readNifti(path), boldcast::Error);
    CHECK_THROWS_WITH(readNifti(path), Catch::Contains("not-nifti.nii"));
    CHECK_THROWS_WITH(readNiftiHeader(path), Catch::Contains("not-nifti.nii"));
    // Its first four bytes are neither 348 nor 540 in either byte order.
    CHECK_THROWS_WITH(readNifti(path), Catch::Contains("sizeof_hdr"));
}

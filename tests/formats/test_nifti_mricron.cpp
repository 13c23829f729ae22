// Templates from Debian's mricron-data (/usr/share/mricron/templates). Every
// expected value below was obtained from nibabel 5 (the reference reader):
//
//   im = nibabel.load(f); raw = np.asanyarray(im.dataobj.get_unscaled())
//   shape, dtype, header sform_code/qform_code, im.affine (= get_best_affine),
//   hashlib.md5(raw.tobytes(order='F')), int(raw.astype(np.int64).sum()), raw.max(),
//   and vox_offset / pixdim[0] parsed from the raw header bytes.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <string>

#include "boldcast/affine.h"
#include "boldcast/nifti.h"
#include "md5.h"
#include "test_paths.h"

namespace {

using namespace boldcast;

std::string templates() { return boldcast::test::mricronDir() + "/templates/"; }

struct Expected {
    const char* file;
    int64_t nx, ny, nz;
    DataType type;
    int sformCode, qformCode;
    Mat4 affine;  // nibabel's get_best_affine
    const char* source;
    const char* code;  // nibabel's aff2axcodes
    int64_t voxOffset;
    const char* md5;   // of the voxel bytes as stored
    double sum;        // exact for the integer types
    double max;
};

const Expected kTemplates[] = {
    {"ch2.nii.gz", 181, 217, 181, DataType::UInt8, 4, 0,
     {{{1, 0, 0, -90}, {0, 1, 0, -125}, {0, 0, 1, -71}, {0, 0, 0, 1}}}, "sform", "RAS", 352,
     "a419e22ec9df21e1b004ca6ce82cf667", 317151210.0, 254},
    {"ch2better.nii.gz", 301, 370, 316, DataType::UInt8, 1, 1,
     {{{0.5, 0, 0, -75}, {0, 0.5, 0, -107}, {0, 0, 0.5, -69.5}, {0, 0, 0, 1}}}, "sform", "RAS", 352,
     "c25d710e9cc11874ecc3bb24c14c57c0", 1222013263.0, 130},
    {"aal.nii.gz", 181, 217, 181, DataType::UInt8, 4, 0,
     {{{1, 0, 0, -90}, {0, 1, 0, -125}, {0, 0, 1, -71}, {0, 0, 0, 1}}}, "sform", "RAS", 352,
     "639648a16e5b1a90dbfffa9b36e9bd53", 76656511.0, 116},
    // vox_offset 1952 with no extensions (extender bytes 0): a gap before the voxels.
    {"HarvardOxford-cort-maxprob-thr0-1mm.nii.gz", 182, 218, 182, DataType::UInt8, 2, 2,
     {{{-1, 0, 0, 90}, {0, 1, 0, -126}, {0, 0, 1, -72}, {0, 0, 0, 1}}}, "sform", "LAS", 1952,
     "0052c06522103cb211598d82a8c8d74b", 32581128.0, 48},
    // int16, vox_offset 32976; its qform (offset 0) disagrees with the sform, which wins.
    {"inia19-NeuroMaps.nii.gz", 168, 206, 128, DataType::Int16, 1, 1,
     {{{0.5, 0, 0, -42}, {0, 0.5, 0, -57.5}, {0, 0, 0.5, -30}, {0, 0, 0, 1}}}, "sform", "RAS", 32976,
     "bc1e2d6d914c33836ebd57fc29ec878c", 502525881.0, 1605},
    // float32; the sum is numpy's (pairwise) float64 sum, compared with a tolerance.
    {"inia19-t1-brain.nii.gz", 168, 206, 128, DataType::Float32, 1, 0,
     {{{0.5, 0, 0, -42}, {0, 0.5, 0, -57.5}, {0, 0, 0.5, -30}, {0, 0, 0, 1}}}, "sform", "RAS", 352,
     "79df815dd80af22963454415d5d7a8b3", 75356682.64319038, 383.175537109375},
    // vox_offset 2640, x flipped; the qform (code 2) is the identity, the sform wins.
    {"jhu189.nii.gz", 157, 189, 136, DataType::UInt8, 2, 2,
     {{{-1, 0, 0, 78}, {0, 1, 0, -112}, {0, 0, 1, -50}, {0, 0, 0, 1}}}, "sform", "LAS", 2640,
     "4bcc05d3e922f50ee1358bfcdcab6e09", 106507886.0, 189},
};

void checkTemplate(const Expected& e) {
    INFO("template " << e.file);
    const std::string path = templates() + e.file;
    REQUIRE(std::filesystem::exists(path));
    const NiftiImage img = readNifti(path);
    const NiftiHeader& h = img.header;
    CHECK(h.format == NiftiFormat::Nifti1);
    CHECK(h.byteOrder == ByteOrder::Little);
    CHECK(h.ndim == 3);
    CHECK(h.dims[0] == e.nx);
    CHECK(h.dims[1] == e.ny);
    CHECK(h.dims[2] == e.nz);
    CHECK(h.datatype == e.type);
    CHECK(h.sformCode == e.sformCode);
    CHECK(h.qformCode == e.qformCode);
    CHECK(h.voxOffset == e.voxOffset);
    CHECK(h.extensions.empty());
    CHECK(std::string(h.affineSource()) == e.source);
    const Mat4 a = h.bestAffine();
    INFO("affine row 0: " << a[0][0] << " " << a[0][1] << " " << a[0][2] << " " << a[0][3]);
    INFO("affine row 1: " << a[1][0] << " " << a[1][1] << " " << a[1][2] << " " << a[1][3]);
    INFO("affine row 2: " << a[2][0] << " " << a[2][1] << " " << a[2][2] << " " << a[2][3]);
    CHECK(maxAbsDifference(a, e.affine) == 0.0);
    CHECK(axisOrientation(a).code() == e.code);
    CHECK_FALSE(img.isMapped());

    const uint64_t voxels = static_cast<uint64_t>(e.nx * e.ny * e.nz);
    REQUIRE(img.voxelCount() == voxels);
    REQUIRE(img.byteCount() == voxels * static_cast<uint64_t>(bytesPerVoxel(e.type)));
    CHECK(boldcast::test::md5Hex(img.bytes(), img.byteCount()) == e.md5);

    double sum = 0.0, max = -1e300;
    if (e.type == DataType::UInt8) {
        uint64_t s = 0;
        uint8_t m = 0;
        for (uint64_t i = 0; i < voxels; ++i) {
            s += img.bytes()[i];
            m = std::max(m, img.bytes()[i]);
        }
        CHECK(s == static_cast<uint64_t>(e.sum));
        sum = static_cast<double>(s);
        max = m;
    } else {
        for (uint64_t i = 0; i < voxels; ++i) {
            const double v = img.rawValue(i);
            sum += v;
            max = std::max(max, v);
        }
    }
    if (e.type == DataType::Float32) {
        CHECK(sum == Approx(e.sum).epsilon(1e-9));
    } else {
        CHECK(sum == e.sum);
    }
    CHECK(max == e.max);
    // scl_slope 1, scl_inter 0 in all of these: values equal raw values.
    CHECK(h.hasScaling());
    CHECK(h.slope() == 1.0);
    CHECK(h.inter() == 0.0);
}

}  // namespace

TEST_CASE("nifti mricron: ch2.nii.gz (181x217x181 uint8, sform_code 4, qform_code 0)", "[nifti][mricron]") {
    checkTemplate(kTemplates[0]);
    // The voxel at the centre, as nibabel reads it.
    const NiftiImage img = readNifti(templates() + "ch2.nii.gz");
    CHECK(img.rawValue(90 + 181 * (108 + 217 * 90)) == 33.0);
}

TEST_CASE("nifti mricron: ch2better.nii.gz (301x370x316 uint8, half-millimetre, both forms code 1)", "[nifti][mricron]") {
    checkTemplate(kTemplates[1]);
    // Here the qform agrees with the sform.
    const NiftiHeader h = readNiftiHeader(templates() + "ch2better.nii.gz");
    CHECK(maxAbsDifference(h.qformAffine(), kTemplates[1].affine) < 1e-6);
}

TEST_CASE("nifti mricron: aal.nii.gz (atlas, ch2 dims)", "[nifti][mricron]") { checkTemplate(kTemplates[2]); }

TEST_CASE("nifti mricron: HarvardOxford-cort-maxprob-thr0-1mm.nii.gz (vox_offset 1952, LAS)", "[nifti][mricron]") {
    checkTemplate(kTemplates[3]);
    const NiftiHeader h = readNiftiHeader(templates() + "HarvardOxford-cort-maxprob-thr0-1mm.nii.gz");
    CHECK(h.pixdim[0] == -1.0);
    CHECK(maxAbsDifference(h.qformAffine(), {{{-1, 0, 0, 90}, {0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1}}}) < 1e-6);
}

TEST_CASE("nifti mricron: inia19-NeuroMaps.nii.gz (int16, vox_offset 32976)", "[nifti][mricron]") {
    checkTemplate(kTemplates[4]);
    const NiftiImage img = readNifti(templates() + "inia19-NeuroMaps.nii.gz");
    CHECK(img.value(84 + 168 * (103 + 206 * 64)) == 1497.0);
}

TEST_CASE("nifti mricron: inia19-t1-brain.nii.gz (float32)", "[nifti][mricron]") {
    checkTemplate(kTemplates[5]);
    const NiftiImage img = readNifti(templates() + "inia19-t1-brain.nii.gz");
    CHECK(img.rawValue(1091086) == 383.175537109375);  // the maximum, at nibabel's argmax
    CHECK(img.value(84 + 168 * (103 + 206 * 64)) == 88.77368927001953);
}

TEST_CASE("nifti mricron: jhu189.nii.gz (vox_offset 2640, LAS)", "[nifti][mricron]") { checkTemplate(kTemplates[6]); }

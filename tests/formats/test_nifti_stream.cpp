// NiftiStreamWriter: volume-at-a-time writing gives the same file as writeNifti.
#include <catch2/catch.hpp>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "boldcast/error.h"
#include "boldcast/nifti.h"
#include "test_paths.h"

using namespace boldcast;

namespace {
std::vector<char> bytesOf(const std::string& p) {
    std::ifstream f(p, std::ios::binary);
    return std::vector<char>(std::istreambuf_iterator<char>(f), {});
}
}  // namespace

TEST_CASE("nifti stream writer: volume by volume equals writeNifti, plain and gzip, both byte orders", "[nifti]") {
    const std::string dir = test::scratchDir("nifti-stream");
    NiftiHeader h = makeHeader({5, 4, 3, 6}, DataType::Float32);
    Mat4 a = identity4();
    a[0][0] = -2.0;
    a[1][2] = 0.5;
    a[0][3] = 10;
    setAffine(h, a, 2, 1);
    h.pixdim[4] = 2.5;
    std::vector<float> v(5 * 4 * 3 * 6);
    for (size_t i = 0; i < v.size(); ++i) v[i] = static_cast<float>(i) * 0.25f - 7.0f;
    std::vector<uint8_t> raw(v.size() * 4);
    std::memcpy(raw.data(), v.data(), raw.size());
    const NiftiImage img(h, raw);
    for (const char* ext : {".nii", ".nii.gz"})
        for (ByteOrder order : {ByteOrder::Little, ByteOrder::Big}) {
            INFO(ext << (order == ByteOrder::Big ? " big" : " little"));
            NiftiWriteOptions o;
            o.byteOrder = order;
            const std::string whole = dir + "/whole" + ext, streamed = dir + "/streamed" + ext;
            writeNifti(whole, img, o);
            {
                NiftiStreamWriter w(streamed, h, o);
                for (int t = 0; t < 6; ++t) w.writeVolume(v.data() + t * 60);
                w.commit();
            }
            CHECK(bytesOf(whole) == bytesOf(streamed));
            const NiftiImage back = readNifti(streamed);
            REQUIRE(back.voxelCount() == v.size());
            for (size_t i = 0; i < v.size(); ++i) REQUIRE(back.value(i) == v[i]);
        }
}

TEST_CASE("nifti stream writer: too few or too many volumes is an error and leaves no file", "[nifti]") {
    const std::string dir = test::scratchDir("nifti-stream-bad");
    const NiftiHeader h = makeHeader({2, 2, 2, 3}, DataType::Int16);
    const std::vector<int16_t> vol(8, 1);
    {
        NiftiStreamWriter w(dir + "/short.nii", h);
        w.writeVolume(vol.data());
        REQUIRE_THROWS_WITH(w.commit(), Catch::Contains("1 of the 3"));
    }
    CHECK_FALSE(std::ifstream(dir + "/short.nii").good());
    NiftiStreamWriter w(dir + "/long.nii", h);
    for (int i = 0; i < 3; ++i) w.writeVolume(vol.data());
    CHECK_THROWS_WITH(w.writeVolume(vol.data()), Catch::Contains("more than the 3"));
    CHECK_THROWS_AS(NiftiStreamWriter(dir + "/no/such/dir/x.nii", h), IoError);
}

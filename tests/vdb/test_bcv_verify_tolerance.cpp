// The tolerance of `boldcast verify --against`: every value the .bcv writer
// quantizes and the reader dequantizes lies within bcvQuantizationTolerance of
// the float32 source (what the .vdb holds), and that tolerance is tight.
#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "boldcast/bcv.h"
#include "boldcast/bcv_vdb.h"
#include "boldcast/error.h"
#include "boldcast/json.h"
#include "boldcast/vdb_io.h"
#include "boldcast/volume.h"
#include "test_paths.h"

using namespace boldcast;

namespace {

Grid boxGrid(std::array<int64_t, 3> dims) {
    Grid g;
    g.dims = dims;
    g.indexToWorld = {{{2, 0, 0, -10}, {0, 2, 0, -20}, {0, 0, 2.5, -5}, {0, 0, 0, 1}}};
    return g;
}

// What quantization error each case had, against the tolerance and half a step.
struct Tally {
    uint64_t cases = 0;
    uint64_t beyondHalfStep = 0;  // |d - v| > step / 2: the float32 rounding of d counts
    double worstShare = 0.0;      // the largest |d - v| / tolerance
};

void checkValue(double step, double offset, float source, float dequantized, Tally& tally) {
    const double err = std::fabs(static_cast<double>(source) - dequantized);
    const double tol = bcvQuantizationTolerance(step, offset, source, dequantized);
    INFO("step " << step << " offset " << offset << " source " << source << " dequantized " << dequantized);
    REQUIRE(err <= tol);
    // Tight: half a step, one float32 rounding of the larger value, and no more than
    // a millionth of a step besides.
    const double larger = std::max(std::fabs(static_cast<double>(source)), std::fabs(static_cast<double>(dequantized)));
    REQUIRE(tol <= 0.5 * step * (1 + 1e-6) + std::ldexp(larger, -23) + std::ldexp(1.0, -140));
    ++tally.cases;
    tally.beyondHalfStep += err > 0.5 * step;
    tally.worstShare = std::max(tally.worstShare, err / tol);
}

// A value near the middle between two quantization levels (the worst case for the
// rounding), or anywhere in [-limit, limit].
float sampleValue(std::mt19937_64& rng, double limit, double predictedStep) {
    std::uniform_real_distribution<double> unit(-1.0, 1.0);
    if (rng() % 2 == 0) return static_cast<float>(unit(rng) * limit);
    const double levels = std::floor(limit / predictedStep);
    const double k = std::floor(std::fabs(unit(rng)) * (levels - 1));
    const double v = (k + 0.5) * predictedStep * (unit(rng) < 0 ? -1 : 1);
    float f = static_cast<float>(v);
    const int ulps = static_cast<int>(rng() % 5) - 2;
    for (int n = 0; n < std::abs(ulps); ++n) f = std::nextafter(f, ulps > 0 ? INFINITY : -INFINITY);
    return std::clamp(f, static_cast<float>(-limit), static_cast<float>(limit));
}

}  // namespace

TEST_CASE("bcv verify tolerance: every dequantized value of random scales, offsets and magnitudes",
          "[bcv][verify]") {
    const std::string dir = test::scratchDir("bcv_tolerance");
    std::mt19937_64 rng(20261217);
    std::uniform_real_distribution<double> exponent(-6.0, 6.0), unit(0.0, 1.0);
    const Grid grid = boxGrid({8, 8, 8});
    const size_t n = grid.voxelCount();
    Tally structural, activity;
    for (int file = 0; file < 48; ++file) {
        const std::string path = dir + "/t" + std::to_string(file) + ".bcv";
        const BcvActivityType type = file % 4 == 3 ? BcvActivityType::Int8 : BcvActivityType::Int16;
        BcvWriteOptions options;
        options.activityType = type;
        options.codec = bcv::Codec::None;
        BcvWriter w(path, options);

        // Structural: a random range [lo, lo + width] at a random magnitude, with an
        // offset that is small, comparable to or far larger than the range.
        const double width = std::pow(10.0, exponent(rng));
        const double lo = (unit(rng) - 0.5) * width * std::pow(10.0, 3.0 * unit(rng)) * (file % 3 == 0 ? 0.0 : 1.0);
        FloatVolume s(grid);
        for (size_t i = 0; i < n; ++i) s.voxels[i] = static_cast<float>(lo + width * unit(rng));
        s.voxels[0] = static_cast<float>(lo);
        s.voxels[1] = static_cast<float>(lo + width);
        const double predictedStructStep = width / 65535.0;
        for (size_t i = 2; i < n; i += 2)
            s.voxels[i] = static_cast<float>(lo) +
                          std::fabs(sampleValue(rng, width, predictedStructStep));  // near the middle of two levels
        for (float& v : s.voxels) v = std::clamp(v, s.voxels[0], s.voxels[1]);
        w.setStructural(s);

        // Activity: each step its own magnitude, so its own scale.
        const int64_t steps = 8;
        const double qmax = type == BcvActivityType::Int16 ? 32767.0 : 127.0;
        w.beginActivity(grid, steps, 2.0);
        std::vector<std::vector<float>> sources;
        for (int64_t t = 0; t < steps; ++t) {
            const double limit = std::pow(10.0, exponent(rng));
            std::vector<float> a(n);
            for (float& v : a) v = sampleValue(rng, limit, limit / qmax);
            a[n - 1] = static_cast<float>(limit);  // sets the scale
            w.addStep(a.data(), 2.0 * static_cast<double>(t));
            sources.push_back(std::move(a));
        }
        w.finish(Json::object());

        const auto f = BcvFile::open(path);
        const FloatVolume back = f->structuralVolume();
        for (size_t i = 0; i < n; ++i)
            checkValue(f->structuralScale(), f->structuralOffset(), s.voxels[i], back.voxels[i], structural);
        for (int64_t t = 0; t < steps; ++t) {
            const FloatVolume a = f->stepActivity(t);
            for (size_t i = 0; i < n; ++i)
                checkValue(f->stepInfo(t).scale, 0.0, sources[static_cast<size_t>(t)][i], a.voxels[i], activity);
        }
    }
    CHECK(structural.cases == 48 * 512);
    CHECK(activity.cases == 48 * 8 * 512);
    // Half a step alone is not enough: the float32 rounding of the result adds to it.
    CHECK(activity.beyondHalfStep > 0);
    CHECK(structural.beyondHalfStep > 0);
    // And the tolerance is nearly reached.
    CHECK(activity.worstShare > 0.99);
    CHECK(structural.worstShare > 0.99);
}

TEST_CASE("bcv verify tolerance: the pair prep wrote that verify rejected", "[bcv][verify]") {
    // Reconstructed from "activity step 3 voxel (27,8,12) = -2.0440502...: the .bcv
    // holds -2.0439963... (tolerance 5.388e-05)": a step whose largest |value| gives the
    // scale 0x1.c3ee7cp-14, with q = -18970. float32(q * scale) lies 5.388e-05 from the
    // source, beyond half a step (plus a 1e-4 share of it) by less than half an ulp.
    const float maxAbs = 0x1.c3ead8p+1f;
    const float source = -0x1.05a37p+1f;
    const std::string dir = test::scratchDir("bcv_tolerance_case");
    const Grid grid = boxGrid({32, 16, 16});
    const size_t n = grid.voxelCount();
    const size_t voxel = 27 + 32 * (8 + 16 * 12);
    BcvWriter w(dir + "/run.bcv");
    VdbWriter vdb(dir + "/run.vdb", Json());
    w.beginActivity(grid, 4, 2.0);
    for (int64_t t = 0; t < 4; ++t) {
        FloatVolume a(grid);
        a.voxels[5] = maxAbs;
        if (t == 3) a.voxels[voxel] = source;
        w.addStep(a.voxels.data(), 2.0 * static_cast<double>(t));
        vdb.addActivityStep(t, 2.0 * static_cast<double>(t), a);
    }
    w.finish(Json::object());
    vdb.write();

    const auto f = BcvFile::open(dir + "/run.bcv");
    REQUIRE(f->stepInfo(3).scale == 0x1.c3ee7cp-14f);
    const float dequantized = f->stepActivity(3).voxels[voxel];
    REQUIRE(dequantized == -18970.0f * 0x1.c3ee7cp-14f);
    const double err = std::fabs(static_cast<double>(source) - dequantized);
    const double scale = f->stepInfo(3).scale;
    CHECK(err > 0.5 * scale * (1 + 1e-4));  // what verify allowed before
    CHECK(err <= bcvQuantizationTolerance(scale, 0.0, source, dequantized));

    const Json summary = verifyBcvAgainstVdb(*f, dir + "/run.vdb");
    CHECK(summary["voxels_compared"].asInt() == static_cast<int64_t>(4 * n));
    CHECK(summary["timesteps"].asInt() == 4);
}

TEST_CASE("bcv verify tolerance: a value one step off is still rejected", "[bcv][verify]") {
    const std::string dir = test::scratchDir("bcv_tolerance_reject");
    const Grid grid = boxGrid({8, 8, 8});
    BcvWriter w(dir + "/run.bcv");
    w.beginActivity(grid, 1, 2.0);
    FloatVolume a(grid);
    for (size_t i = 0; i < a.voxels.size(); ++i) a.voxels[i] = static_cast<float>(i) * 0.01f - 2.0f;
    w.addStep(a.voxels.data(), 0.0);
    w.finish(Json::object());
    const auto f = BcvFile::open(dir + "/run.bcv");
    const float scale = f->stepInfo(0).scale;
    // The .vdb's value moved by 0.55 of a step from what the .bcv dequantizes to.
    FloatVolume moved = f->stepActivity(0);
    moved.voxels[100] += 0.55f * scale;
    VdbWriter vdb(dir + "/run.vdb", Json());
    vdb.addActivityStep(0, 0.0, moved);
    vdb.write();
    REQUIRE_THROWS_AS(verifyBcvAgainstVdb(*f, dir + "/run.vdb"), FormatError);
    REQUIRE_THROWS_WITH(verifyBcvAgainstVdb(*f, dir + "/run.vdb"),
                        Catch::Contains("activity step 0 voxel (4,4,1)") && Catch::Contains("tolerance"));
}

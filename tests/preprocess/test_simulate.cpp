// Tests for the phantom run simulator: determinism (repeat runs and thread
// counts), the functional header and its oblique, i-flipped affine, the truth
// regions at the world centres the description gives, the BOLD effect inside
// and outside them, the block design, and the files writeSimulatedRun makes.
// Seed size only (the HCP-sized run is far too big for a unit test).
#include "boldcast/affine.h"
#include "boldcast/design.h"
#include "boldcast/error.h"
#include "boldcast/json.h"
#include "boldcast/nifti.h"
#include "boldcast/simulate.h"

#include <catch2/catch.hpp>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <vector>

#include "test_paths.h"

using boldcast::Json;
using boldcast::Mat4;
using boldcast::NiftiImage;
using boldcast::SimulatedRun;
using boldcast::SimulateOptions;
using boldcast::SimulateSize;
using boldcast::Vec3;

namespace {

// The default seed-size run, simulated once for the tests that only read it.
const SimulatedRun& defaultRun() {
    static const SimulatedRun run = boldcast::simulateRun(SimulateOptions{});
    return run;
}

bool sameBytes(const NiftiImage& a, const NiftiImage& b) {
    return a.byteCount() == b.byteCount() && std::memcmp(a.bytes(), b.bytes(), a.byteCount()) == 0;
}

int16_t voxel(const NiftiImage& func, uint64_t v, int64_t t) {
    int16_t x;
    std::memcpy(&x, func.bytes() + (static_cast<uint64_t>(t) * func.header.voxelsPerVolume() + v) * 2, 2);
    return x;
}

// Per-voxel percent change, task minus rest, after removing a quadratic trend;
// volumes count as task when t·TR lies in [onset + 6 s, onset + duration + 6 s)
// of some event (the HRF's delay), rest otherwise.
double percentChange(const SimulatedRun& run, uint64_t v) {
    const NiftiImage& f = run.functional;
    const int64_t n = f.header.timepoints();
    const double tr = f.header.trSeconds();
    std::vector<double> y(static_cast<size_t>(n));
    for (int64_t t = 0; t < n; ++t) y[static_cast<size_t>(t)] = voxel(f, v, t);
    // Least-squares fit of 1, τ, τ² (normal equations, 3x3, by Cramer's rule).
    double m[3][3] = {}, r[3] = {};
    for (int64_t t = 0; t < n; ++t) {
        const double tau = 2.0 * static_cast<double>(t) / static_cast<double>(n - 1) - 1.0;
        const double b[3] = {1.0, tau, tau * tau};
        for (int i = 0; i < 3; ++i) {
            r[i] += b[i] * y[static_cast<size_t>(t)];
            for (int j = 0; j < 3; ++j) m[i][j] += b[i] * b[j];
        }
    }
    auto det3 = [](const double a[3][3]) {
        return a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0]) +
               a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]);
    };
    const double d = det3(m);
    double c[3];
    for (int k = 0; k < 3; ++k) {
        double mk[3][3];
        for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j) mk[i][j] = j == k ? r[i] : m[i][j];
        c[k] = det3(mk) / d;
    }
    double task = 0.0, rest = 0.0, mean = 0.0;
    int nTask = 0, nRest = 0;
    for (int64_t t = 0; t < n; ++t) {
        const double tau = 2.0 * static_cast<double>(t) / static_cast<double>(n - 1) - 1.0;
        const double trend = c[0] + c[1] * tau + c[2] * tau * tau;
        const double resid = y[static_cast<size_t>(t)] - trend;
        mean += y[static_cast<size_t>(t)];
        const double time = static_cast<double>(t) * tr;
        bool inTask = false;
        for (const auto& e : run.events)
            if (time >= e.onset + 6.0 && time < e.onset + e.duration + 6.0) inTask = true;
        if (inTask) {
            task += resid;
            ++nTask;
        } else {
            rest += resid;
            ++nRest;
        }
    }
    mean /= static_cast<double>(n);
    return 100.0 * (task / nTask - rest / nRest) / mean;
}

double regionPercentChange(const SimulatedRun& run, float sign, size_t& count) {
    double sum = 0.0;
    count = 0;
    for (uint64_t v = 0; v < run.truth.voxels.size(); ++v) {
        if (run.truth.voxels[v] != sign) continue;
        sum += percentChange(run, v);
        ++count;
    }
    return count ? sum / static_cast<double>(count) : 0.0;
}

std::vector<int64_t> indexOfWorld(const Mat4& indexToWorld, const Vec3& world) {
    const Vec3 idx = boldcast::transformPoint(boldcast::inverseAffine(indexToWorld), world);
    return {std::llround(idx[0]), std::llround(idx[1]), std::llround(idx[2])};
}

std::string readText(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

}  // namespace

TEST_CASE("simulate: the same options give byte-identical runs, at 1 and 2 threads", "[simulate]") {
    const SimulatedRun& a = defaultRun();
    SimulatedRun one, two;
    {
        tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
        one = boldcast::simulateRun(SimulateOptions{});
    }
    {
        tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 2);
        two = boldcast::simulateRun(SimulateOptions{});
    }
    for (const SimulatedRun* b : {&one, &two}) {
        CHECK(sameBytes(a.functional, b->functional));
        CHECK(sameBytes(a.structural, b->structural));
        CHECK(a.truth.voxels == b->truth.voxels);
        CHECK(a.truth.grid == b->truth.grid);
        CHECK(a.description == b->description);
        CHECK(a.description.dump() == b->description.dump());
        REQUIRE(a.events.size() == b->events.size());
        for (size_t i = 0; i < a.events.size(); ++i) CHECK(a.events[i].onset == b->events[i].onset);
    }
}

TEST_CASE("simulate: options.threads gives the same run, and another seed a different one", "[simulate]") {
    SimulateOptions o;
    o.structural = "analytic";
    const SimulatedRun base = boldcast::simulateRun(o);
    o.threads = 1;
    const SimulatedRun single = boldcast::simulateRun(o);
    CHECK(sameBytes(base.functional, single.functional));
    CHECK(sameBytes(base.structural, single.structural));
    o.threads = 0;
    o.seed = 2;
    const SimulatedRun other = boldcast::simulateRun(o);
    CHECK_FALSE(sameBytes(base.functional, other.functional));
    CHECK(other.description["seed"].asInt() == 2);
    // The regions and the grid do not depend on the seed.
    CHECK(base.truth.voxels == other.truth.voxels);

    o.threads = -1;
    CHECK_THROWS_AS(boldcast::simulateRun(o), boldcast::Error);
    o.threads = 0;
    o.structural = boldcast::test::scratchDir("simulate-missing") + "/no-such-structural.nii.gz";
    CHECK_THROWS_AS(boldcast::simulateRun(o), boldcast::Error);
}

TEST_CASE("simulate: the functional header (int16, 4D, TR 3 s, oblique, i flipped, sform and qform)", "[simulate]") {
    const SimulatedRun& run = defaultRun();
    const auto& h = run.functional.header;
    CHECK(h.ndim == 4);
    CHECK(h.dims[0] == 64);
    CHECK(h.dims[1] == 64);
    CHECK(h.dims[2] == 24);
    CHECK(h.dims[3] == 126);
    CHECK(h.datatype == boldcast::DataType::Int16);
    CHECK(h.bitpix == 16);
    CHECK(run.functional.byteCount() == 64u * 64u * 24u * 126u * 2u);
    CHECK(h.pixdim[4] == 3.0);
    CHECK(h.trSeconds() == 3.0);
    CHECK(std::string(boldcast::spaceUnitName(h.xyztUnits)) == "mm");
    CHECK(std::string(boldcast::timeUnitName(h.xyztUnits)) == "s");
    CHECK(h.hasScaling());
    CHECK(h.slope() == 1.0);
    CHECK(h.inter() == 0.0);
    CHECK(h.sformCode > 0);
    CHECK(h.qformCode > 0);
    CHECK(std::string(h.affineSource()) == "sform");

    const Mat4 a = h.sformAffine();
    // The qform carries the same (rigid) orientation.
    CHECK(boldcast::maxAbsDifference(a, h.qformAffine()) < 1e-4);
    CHECK(h.pixdim[0] == -1.0);  // qfac: a left-handed (i-flipped) grid
    // Oblique: off-diagonal rotation terms well away from zero.
    CHECK(std::fabs(a[1][2]) > 0.5);
    CHECK(std::fabs(a[2][1]) > 0.3);
    CHECK(std::fabs(a[0][1]) > 0.1);
    // i runs toward the left (x decreases), j anterior, k superior.
    const auto o = boldcast::axisOrientation(a);
    CHECK(o.worldAxis[0] == 0);
    CHECK(o.flip[0]);
    CHECK(o.worldAxis[1] == 1);
    CHECK_FALSE(o.flip[1]);
    CHECK(o.worldAxis[2] == 2);
    CHECK_FALSE(o.flip[2]);
    CHECK(a[0][0] < 0.0);
    // Voxel sizes as the description gives them.
    const Json& f = run.description["functional"];
    for (int c = 0; c < 3; ++c) {
        const double len = std::sqrt(a[0][c] * a[0][c] + a[1][c] * a[1][c] + a[2][c] * a[2][c]);
        CHECK(len == Approx(f["voxelSizeMm"][static_cast<size_t>(c)].asNumber()).margin(1e-9));
        CHECK(h.pixdim[static_cast<size_t>(c) + 1] == Approx(len).margin(1e-6));
        for (int r = 0; r < 4; ++r)
            CHECK(f["affine"][static_cast<size_t>(r)][static_cast<size_t>(c)].asNumber() == Approx(a[r][c]).margin(1e-12));
    }
    CHECK(run.truth.grid.indexToWorld == a);
    CHECK(run.truth.grid.dims == (std::array<int64_t, 3>{64, 64, 24}));
    CHECK(f["timepoints"].asInt() == 126);
    CHECK(run.description["trSeconds"].asNumber() == 3.0);
}

TEST_CASE("simulate: the structural is Colin27 (or the analytic head) on its 1 mm grid", "[simulate]") {
    const SimulatedRun& run = defaultRun();
    const auto& h = run.structural.header;
    CHECK(h.ndim == 3);
    CHECK(h.dims[0] == 181);
    CHECK(h.dims[1] == 217);
    CHECK(h.dims[2] == 181);
    CHECK(h.datatype == boldcast::DataType::UInt8);
    CHECK(h.sformCode > 0);
    const Mat4 a = h.bestAffine();
    CHECK(a[0][0] == 1.0);
    CHECK(a[1][1] == 1.0);
    CHECK(a[2][2] == 1.0);
    CHECK(a[0][3] == -90.0);
    const std::string colin = boldcast::test::mricronDir() + "/templates/ch2.nii.gz";
    const std::string kind = run.description["structuralSource"]["kind"].asString();
    if (std::filesystem::exists(colin)) {
        CHECK(kind == "colin27");
        const NiftiImage ch2 = boldcast::readNifti(colin);
        CHECK(sameBytes(ch2, run.structural));
    } else {
        CHECK(kind == "analytic");
    }
}

TEST_CASE("simulate: truth regions lie at the description's world centres", "[simulate]") {
    const SimulatedRun& run = defaultRun();
    const Json& regions = run.description["regions"];
    REQUIRE(regions.size() == 3);
    int positive = 0, negative = 0;
    for (const Json& r : regions.items()) {
        INFO("region " << r["name"].asString());
        const Vec3 c{r["centreMm"][0].asNumber(), r["centreMm"][1].asNumber(), r["centreMm"][2].asNumber()};
        const auto idx = indexOfWorld(run.truth.grid.indexToWorld, c);
        for (int a = 0; a < 3; ++a) {
            REQUIRE(idx[static_cast<size_t>(a)] >= 0);
            REQUIRE(idx[static_cast<size_t>(a)] < run.truth.grid.dims[static_cast<size_t>(a)]);
        }
        const double sign = r["sign"].asNumber();
        CHECK(run.truth.at(idx[0], idx[1], idx[2]) == static_cast<float>(sign));
        CHECK(r["radiusMm"].asNumber() > 4.0);
        CHECK(r["truthVoxels"].asInt() > 10);
        (sign > 0 ? positive : negative) += 1;
        // Amplitudes: +activation% positive, -0.75x negative.
        CHECK(r["amplitudePercent"].asNumber() == Approx(sign > 0 ? 2.0 : -1.5));
    }
    CHECK(positive == 2);
    CHECK(negative == 1);

    int64_t plus = 0, minus = 0, other = 0;
    for (float v : run.truth.voxels) {
        if (v == 1.0f) ++plus;
        else if (v == -1.0f) ++minus;
        else if (v != 0.0f) ++other;
    }
    CHECK(plus == regions[0]["truthVoxels"].asInt() + regions[1]["truthVoxels"].asInt());
    CHECK(minus == regions[2]["truthVoxels"].asInt());
    CHECK(other == 0);

    // A truth voxel's centre lies within its region's radius; and the regions
    // sit in bright (brain) baseline.
    const Json& r0 = regions[0];
    const Vec3 c0{r0["centreMm"][0].asNumber(), r0["centreMm"][1].asNumber(), r0["centreMm"][2].asNumber()};
    const auto idx = indexOfWorld(run.truth.grid.indexToWorld, c0);
    const uint64_t v = run.truth.grid.index(idx[0], idx[1], idx[2]);
    double mean = 0.0;
    for (int64_t t = 0; t < 126; ++t) mean += voxel(run.functional, v, t);
    mean /= 126.0;
    CHECK(mean > 400.0);
    CHECK(mean < 1500.0);
}

TEST_CASE("simulate: the events are 30 s blocks every 60 s from 30 s", "[simulate]") {
    const SimulatedRun& run = defaultRun();
    REQUIRE(run.events.size() == 6);
    for (size_t i = 0; i < run.events.size(); ++i) {
        CHECK(run.events[i].onset == 30.0 + 60.0 * static_cast<double>(i));
        CHECK(run.events[i].duration == 30.0);
        CHECK(run.events[i].trialType == "task");
    }
    const Json& onsets = run.description["design"]["onsetsSeconds"];
    REQUIRE(onsets.size() == 6);
    CHECK(onsets[5].asNumber() == 330.0);
}

TEST_CASE("simulate: task raises the positive regions, lowers the negative one, leaves the rest", "[simulate]") {
    const SimulatedRun& run = defaultRun();
    size_t nPos = 0, nNeg = 0;
    const double pos = regionPercentChange(run, 1.0f, nPos);
    const double neg = regionPercentChange(run, -1.0f, nNeg);
    INFO("positive " << pos << "% over " << nPos << " voxels, negative " << neg << "% over " << nNeg);
    REQUIRE(nPos > 20);
    REQUIRE(nNeg > 10);
    CHECK(pos > 0.55 * 2.0);
    CHECK(pos < 1.25 * 2.0);
    CHECK(neg < -0.55 * 1.5);
    CHECK(neg > -1.25 * 1.5);

    // Bright voxels at least 25 mm from every region centre: no effect.
    const Json& regions = run.description["regions"];
    const auto& g = run.truth.grid;
    double sum = 0.0;
    size_t count = 0;
    for (int64_t k = 0; k < g.dims[2]; ++k)
        for (int64_t j = 0; j < g.dims[1]; j += 2)
            for (int64_t i = 0; i < g.dims[0]; i += 2) {
                const Vec3 w = boldcast::transformPoint(g.indexToWorld, {double(i), double(j), double(k)});
                bool far = true;
                for (const Json& r : regions.items()) {
                    double d2 = 0.0;
                    for (size_t a = 0; a < 3; ++a) d2 += std::pow(w[a] - r["centreMm"][a].asNumber(), 2);
                    if (d2 < 25.0 * 25.0) far = false;
                }
                const uint64_t v = g.index(i, j, k);
                if (!far || voxel(run.functional, v, 0) < 500) continue;
                sum += percentChange(run, v);
                ++count;
            }
    INFO("outside: " << sum / static_cast<double>(count) << "% over " << count << " voxels");
    REQUIRE(count > 1000);
    CHECK(std::fabs(sum / static_cast<double>(count)) < 0.1);
}

TEST_CASE("simulate: baseline looks like an EPI (bright brain, dark background)", "[simulate]") {
    const SimulatedRun& run = defaultRun();
    const auto& h = run.functional.header;
    const uint64_t perVolume = h.voxelsPerVolume();
    // The grid's corners lie outside the head.
    const int64_t nx = h.dims[0], ny = h.dims[1], nz = h.dims[2];
    for (int64_t k : {int64_t{0}, nz - 1})
        for (int64_t j : {int64_t{0}, ny - 1})
            for (int64_t i : {int64_t{0}, nx - 1}) {
                const uint64_t v = static_cast<uint64_t>(i + nx * (j + ny * k));
                CHECK(voxel(run.functional, v, 0) < 200);
                CHECK(voxel(run.functional, v, 0) >= 0);
            }
    // Roughly the brain's share of the grid is bright; the brightest voxels are CSF-like.
    uint64_t bright = 0;
    int16_t max = 0;
    for (uint64_t v = 0; v < perVolume; ++v) {
        const int16_t x = voxel(run.functional, v, 0);
        if (x > 450) ++bright;
        max = std::max(max, x);
    }
    const double fraction = static_cast<double>(bright) / static_cast<double>(perVolume);
    INFO("bright fraction " << fraction << ", max " << max);
    CHECK(fraction > 0.15);
    CHECK(fraction < 0.45);
    CHECK(max > 1000);
    CHECK(max < 2000);
}

TEST_CASE("simulate: the analytic head gives a run with the same design and effects", "[simulate]") {
    SimulateOptions o;
    o.structural = "analytic";
    const SimulatedRun run = boldcast::simulateRun(o);
    CHECK(run.description["structuralSource"]["kind"].asString() == "analytic");
    CHECK(run.structural.header.dims[0] == 181);
    CHECK(run.structural.header.dims[1] == 217);
    CHECK(run.functional.header.dims[3] == 126);
    CHECK(run.events.size() == 6);
    size_t nPos = 0, nNeg = 0;
    const double pos = regionPercentChange(run, 1.0f, nPos);
    const double neg = regionPercentChange(run, -1.0f, nNeg);
    INFO("positive " << pos << "%, negative " << neg << "%");
    CHECK(pos > 1.0);
    CHECK(pos < 2.6);
    CHECK(neg < -0.8);
    CHECK(neg > -2.0);

    // Quieter options: no noise, no drift, activation 5% -> a clean effect.
    o.noisePercent = 0.0;
    o.colouredPercent = 0.0;
    o.driftPercent = 0.0;
    o.activationPercent = 5.0;
    const SimulatedRun clean = boldcast::simulateRun(o);
    const Json& r = clean.description["regions"][0];
    const auto idx = indexOfWorld(clean.truth.grid.indexToWorld,
                                  {r["centreMm"][0].asNumber(), r["centreMm"][1].asNumber(), r["centreMm"][2].asNumber()});
    const uint64_t v = clean.truth.grid.index(idx[0], idx[1], idx[2]);
    // Rest before the first block: the constant baseline; the response's
    // peak: baseline·1.05 (to the int16 rounding).
    const double b = voxel(clean.functional, v, 0);
    CHECK(voxel(clean.functional, v, 5) == b);
    double peak = 0.0;
    for (int64_t t = 0; t < 126; ++t) peak = std::max(peak, double(voxel(clean.functional, v, t)));
    CHECK(peak / b == Approx(1.05).margin(1.5 / b));

    o.noisePercent = -1.0;
    CHECK_THROWS_AS(boldcast::simulateRun(o), boldcast::Error);
}

TEST_CASE("simulate: writeSimulatedRun writes the five files, which read back", "[simulate]") {
    const SimulatedRun& run = defaultRun();
    const std::string dir = boldcast::test::scratchDir("simulate-write") + "/run/nested";
    const std::vector<std::string> paths = boldcast::writeSimulatedRun(run, dir);
    REQUIRE(paths.size() == 5);
    const std::vector<std::string> names = {"struct.nii.gz", "func.nii.gz", "events.tsv", "truth.nii.gz", "simulation.json"};
    for (size_t i = 0; i < names.size(); ++i) {
        CHECK(std::filesystem::path(paths[i]).filename().string() == names[i]);
        CHECK(std::filesystem::exists(paths[i]));
    }
    // Nothing else (no temporaries) is left in the directory.
    CHECK(std::distance(std::filesystem::directory_iterator(dir), std::filesystem::directory_iterator()) == 5);

    const NiftiImage func = boldcast::readNifti(dir + "/func.nii.gz");
    CHECK(sameBytes(func, run.functional));
    CHECK(func.header.datatype == boldcast::DataType::Int16);
    CHECK(func.header.trSeconds() == 3.0);
    CHECK(func.header.dims[3] == 126);
    CHECK(boldcast::maxAbsDifference(func.header.sformAffine(), run.functional.header.sformAffine()) < 1e-5);
    CHECK(boldcast::maxAbsDifference(func.header.qformAffine(), run.functional.header.sformAffine()) < 1e-4);

    const NiftiImage st = boldcast::readNifti(dir + "/struct.nii.gz");
    CHECK(sameBytes(st, run.structural));
    CHECK(st.header.sformCode > 0);

    const NiftiImage truth = boldcast::readNifti(dir + "/truth.nii.gz");
    CHECK(truth.header.datatype == boldcast::DataType::Float32);
    CHECK(truth.header.ndim == 3);
    CHECK(truth.header.dims[0] == 64);
    CHECK(boldcast::maxAbsDifference(truth.header.sformAffine(), run.truth.grid.indexToWorld) < 1e-5);
    const auto values = truth.toFloat32();
    CHECK(std::equal(values.begin(), values.end(), run.truth.voxels.begin(), run.truth.voxels.end()));

    const std::string tsv = readText(dir + "/events.tsv");
    CHECK(tsv.rfind("onset\tduration\ttrial_type\n", 0) == 0);
    CHECK(tsv.find("30\t30\ttask\n") != std::string::npos);
    CHECK(tsv.find("330\t30\ttask\n") != std::string::npos);
    const auto events = boldcast::readEventsTsv(dir + "/events.tsv");
    REQUIRE(events.size() == run.events.size());
    for (size_t i = 0; i < events.size(); ++i) {
        CHECK(events[i].onset == run.events[i].onset);
        CHECK(events[i].duration == run.events[i].duration);
        CHECK(events[i].trialType == "task");
        CHECK(events[i].line == run.events[i].line);
    }

    const Json parsed = Json::parse(readText(dir + "/simulation.json"), "simulation.json");
    CHECK(parsed == run.description);
    CHECK(parsed["functional"]["dims"][2].asInt() == 24);
    CHECK(parsed["noise"]["colouredFwhmMm"].asNumber() == 6.0);

    // Writing again over the same directory replaces the files.
    CHECK_NOTHROW(boldcast::writeSimulatedRun(run, dir));
    CHECK(std::distance(std::filesystem::directory_iterator(dir), std::filesystem::directory_iterator()) == 5);
}

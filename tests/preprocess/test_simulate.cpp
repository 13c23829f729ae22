// Tests for the phantom run simulator: determinism (repeat runs and thread
// counts), the functional header and its oblique, i-flipped affine, the truth
// regions at the world centres the description gives, the BOLD effect inside
// and outside them, the block design, and the files writeSimulatedRun makes;
// the temporal noise (AR(1), 1/f drift, aliased cardiac and respiratory signal)
// against closed forms, and the null run. Seed size only (the HCP-sized run is
// far too big for a unit test).
#include "boldcast/affine.h"
#include "boldcast/design.h"
#include "boldcast/error.h"
#include "boldcast/json.h"
#include "boldcast/nifti.h"
#include "boldcast/prep.h"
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

#include "md5.h"
#include "run_command.h"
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

// ---------------------------------------------------------------------------
// The temporal noise: AR(1), 1/f drift, cardiac and respiratory signal.

namespace {

// Nothing but what a test turns on: no noise, drift or activation.
SimulateOptions quietOptions() {
    SimulateOptions o;
    o.noisePercent = 0.0;
    o.colouredPercent = 0.0;
    o.driftPercent = 0.0;
    o.activationPercent = 0.0;
    return o;
}

std::vector<double> seriesOf(const NiftiImage& f, uint64_t v) {
    std::vector<double> y(static_cast<size_t>(f.header.timepoints()));
    for (size_t t = 0; t < y.size(); ++t) y[t] = voxel(f, v, static_cast<int64_t>(t));
    return y;
}

double meanOf(const std::vector<double>& y) {
    double m = 0.0;
    for (double x : y) m += x;
    return m / static_cast<double>(y.size());
}

// Σ(y − ȳ)² / T: the variance over the run.
double varianceOf(const std::vector<double>& y) {
    const double m = meanOf(y);
    double s = 0.0;
    for (double x : y) s += (x - m) * (x - m);
    return s / static_cast<double>(y.size());
}

std::vector<uint64_t> brainVoxels(const SimulatedRun& run) {
    std::vector<uint64_t> v;
    for (uint64_t i = 0; i < run.tissue.size(); ++i)
        if (run.tissue[i] != boldcast::Tissue::Outside) v.push_back(i);
    return v;
}

// |Σ_t h_t (y_t − ȳ) e^(−2πijt/T)|² at j = 1..T/2 (index j − 1), h the Hann window or 1.
std::vector<double> periodogram(const std::vector<double>& y, bool hann) {
    const size_t T = y.size();
    const double m = meanOf(y);
    const double pi = 3.14159265358979323846;
    std::vector<double> p(T / 2);
    for (size_t j = 1; j <= T / 2; ++j) {
        double re = 0.0, im = 0.0;
        for (size_t t = 0; t < T; ++t) {
            const double h = hann ? 0.5 - 0.5 * std::cos(2.0 * pi * static_cast<double>(t) / static_cast<double>(T - 1)) : 1.0;
            const double a = 2.0 * pi * static_cast<double>((j * t) % T) / static_cast<double>(T);
            re += h * (y[t] - m) * std::cos(a);
            im -= h * (y[t] - m) * std::sin(a);
        }
        p[j - 1] = re * re + im * im;
    }
    return p;
}

// Where a sampling every TR puts frequency f: |f − k/TR|, k the nearest integer.
double aliased(double f, double tr) { return std::fabs(f - std::round(f * tr) / tr); }

std::string md5Of(const NiftiImage& image) { return boldcast::test::md5Hex(image.bytes(), image.byteCount()); }

}  // namespace

TEST_CASE("simulate --ar1 0.5: a null run's lag-1 autocorrelation and sigma are AR(1)'s closed forms", "[simulate]") {
    // White noise only, 5 % (int16's rounding is under 0.01 % of its variance), no activation.
    SimulateOptions o = quietOptions();
    o.noisePercent = 5.0;
    const double T = 126.0;
    for (double rho : {0.5, 0.0}) {
        o.ar1 = rho;
        const SimulatedRun run = boldcast::simulateRun(o);
        const std::vector<uint64_t> brain = brainVoxels(run);
        REQUIRE(brain.size() > 10000);
        double sumR = 0.0, sumR2 = 0.0, sumVar = 0.0, sumRounding = 0.0;
        for (uint64_t v : brain) {
            const std::vector<double> y = seriesOf(run.functional, v);
            const double m = meanOf(y);
            double s0 = 0.0, s1 = 0.0;
            for (size_t t = 0; t < y.size(); ++t) {
                s0 += (y[t] - m) * (y[t] - m);
                if (t + 1 < y.size()) s1 += (y[t] - m) * (y[t + 1] - m);
            }
            const double r1 = s1 / s0;
            sumR += r1;
            sumR2 += r1 * r1;
            sumVar += s0 / (T - 1.0) / (m * m);
            sumRounding += 1.0 / (12.0 * m * m);
        }
        const double n = static_cast<double>(brain.size());
        const double meanR = sumR / n, sdR = std::sqrt(sumR2 / n - meanR * meanR);
        // Marriott & Pope (1954), Kendall (1954): the mean-removed lag-1 sample autocorrelation of
        // AR(1) has E[r1] = ρ − (1 + 4ρ)/T + O(T⁻²). The voxels' noise is independent, so their mean
        // has the sampling SD sd(r1)/√n (about 0.0004 here); 4 of them, plus 5/T² for the next term.
        const double expected = rho - (1.0 + 4.0 * rho) / T;
        const double tolerance = 4.0 * sdR / std::sqrt(n) + 5.0 / (T * T);
        INFO("rho " << rho << ": mean r1 " << meanR << " (sd " << sdR << ", " << n << " voxels), expected " << expected << " +/- "
                    << tolerance);
        CHECK(std::fabs(meanR - expected) < tolerance);
        // σ stays noisePercent: E[Σ(x − x̄)²/(T − 1)] = σ²·(T − Σ_s Σ_t ρ^|s−t| / T)/(T − 1), plus
        // the rounding's 1/12 (relative to the baseline ȳ²).
        double sumRho = 0.0;
        for (int s = 0; s < 126; ++s)
            for (int t = 0; t < 126; ++t) sumRho += std::pow(rho, std::abs(s - t));
        const double q = (T - sumRho / T) / (T - 1.0);
        const double sigma = o.noisePercent / 100.0;
        CHECK(sumVar / n == Approx(sigma * sigma * q + sumRounding / n).epsilon(0.01));
        CHECK(run.description["noise"].has("ar1") == (rho != 0.0));
    }
}

TEST_CASE("simulate --ar1: the AR(1) noise is the white run's own draws filtered, across the chunks", "[simulate]") {
    SimulateOptions o = quietOptions();
    const SimulatedRun flat = boldcast::simulateRun(o);  // the baseline, rounded
    o.noisePercent = 5.0;
    const SimulatedRun white = boldcast::simulateRun(o);
    o.ar1 = 0.5;
    const SimulatedRun ar = boldcast::simulateRun(o);
    const double rho = 0.5, c = std::sqrt(1.0 - rho * rho), sigma = 0.05;
    // w from the white run, e_t = ρe_(t−1) + √(1 − ρ²)w_t from e_0 = w_0, and the AR run's value.
    // Bound: the AR run's rounding (0.5), the baseline's (0.5·(1 + σ|e|)), and each w's error
    // (0.5 + 0.5·(1 + σ|w|))/(bσ) carried by the filter's gain ≤ max(1, √(1 − ρ²)/(1 − ρ)) = 1.73:
    // 0.5 + 0.65 + 1.95 = 3.1 with |w|, |e| ≤ 6.
    double worst = 0.0;
    int64_t differs = 0, firstDiffers = 0, compared = 0;
    for (uint64_t v : brainVoxels(ar)) {
        const double b = voxel(flat.functional, v, 0);
        if (b < 200.0) continue;
        double e = 0.0;
        for (int64_t t = 0; t < 126; ++t) {
            const double w = (voxel(white.functional, v, t) / b - 1.0) / sigma;
            e = t == 0 ? w : rho * e + c * w;
            const double y = voxel(ar.functional, v, t);
            worst = std::max(worst, std::fabs(y - b * (1.0 + sigma * e)));
            differs += std::fabs(y - voxel(white.functional, v, t)) > 5.0;
            if (t == 0) firstDiffers += y != voxel(white.functional, v, 0);
            ++compared;
        }
    }
    INFO("worst " << worst << " over " << compared << " values; " << differs << " differ from the white run by > 5");
    REQUIRE(compared > 1000000);
    CHECK(worst < 3.5);
    CHECK(firstDiffers == 0);              // e_0 = w_0: the stationary start
    CHECK(differs > compared / 4);         // and the filter does change the run
}

TEST_CASE("simulate: with ar1, drift-1f and physio 0 the run is today's, byte for byte", "[simulate]") {
    SimulateOptions o;
    o.ar1 = 0.0;
    o.drift1fPercent = 0.0;
    o.physioPercent = 0.0;
    const SimulatedRun zeros = boldcast::simulateRun(o);
    CHECK(sameBytes(zeros.functional, defaultRun().functional));
    CHECK(zeros.description.dump() == defaultRun().description.dump());
    CHECK_FALSE(zeros.description["noise"].has("ar1"));
    // The digests of the same runs made before these options existed (a3fdce1's boldcast simulate).
    if (zeros.description["structuralSource"]["kind"].asString() == "colin27")
        CHECK(md5Of(zeros.functional) == "df8883a8e70691e8cc7f12e0ce212059");
    SimulateOptions moving;
    moving.structural = "analytic";
    moving.motionMm = 1.5;
    moving.motionDeg = 1.0;
    const SimulatedRun m = boldcast::simulateRun(moving);
    CHECK(md5Of(m.functional) == "fce443359aa4f18d0926c3ad2012c970");
    CHECK(md5Of(m.raw) == "1437263035617ae95276a0fde1610462");
}

TEST_CASE("simulate: AR(1), 1/f drift and physio give the same run at 1 and 2 threads", "[simulate]") {
    SimulateOptions o;
    o.ar1 = 0.4;
    o.drift1fPercent = 1.0;
    o.physioPercent = 1.0;
    o.motionMm = 1.0;
    o.motionDeg = 1.0;
    o.threads = 1;
    const SimulatedRun one = boldcast::simulateRun(o);
    o.threads = 2;
    const SimulatedRun two = boldcast::simulateRun(o);
    CHECK(sameBytes(one.functional, two.functional));
    CHECK(sameBytes(one.raw, two.raw));
    CHECK(one.description.dump() == two.description.dump());
    {
        tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 2);
        o.threads = 0;
        const SimulatedRun all = boldcast::simulateRun(o);
        CHECK(sameBytes(one.functional, all.functional));
    }
    // They change the run.
    o.ar1 = 0.0;
    o.drift1fPercent = 0.0;
    o.physioPercent = 0.0;
    CHECK_FALSE(sameBytes(one.functional, boldcast::simulateRun(o).functional));
}

TEST_CASE("simulate --drift-1f: power falls as 1/f, sigma is the percentage, half of it brain-wide", "[simulate]") {
    SimulateOptions o = quietOptions();
    o.drift1fPercent = 5.0;
    const SimulatedRun run = boldcast::simulateRun(o);
    const std::vector<uint64_t> brain = brainVoxels(run);
    REQUIRE(brain.size() > 10000);
    std::vector<double> power(63, 0.0), global(126, 0.0);
    double worstSigma = 0.0;
    size_t used = 0;
    for (size_t n = 0; n < brain.size(); n += 7, ++used) {
        const std::vector<double> y = seriesOf(run.functional, brain[n]);
        const std::vector<double> p = periodogram(y, false);
        for (size_t j = 0; j < p.size(); ++j) power[j] += p[j];
        // The drift's σ over the run, of the baseline (its mean: the series have mean 0).
        worstSigma = std::max(worstSigma, std::fabs(std::sqrt(varianceOf(y)) / meanOf(y) - 0.05));
    }
    // Least squares of log P on log f over j = 1..T/2.
    double sx = 0.0, sy = 0.0, sxx = 0.0, sxy = 0.0;
    const double k = static_cast<double>(power.size());
    for (size_t j = 0; j < power.size(); ++j) {
        const double x = std::log(static_cast<double>(j + 1)), yv = std::log(power[j] / static_cast<double>(used));
        sx += x;
        sy += yv;
        sxx += x * x;
        sxy += x * yv;
    }
    const double slope = (k * sxy - sx * sy) / (k * sxx - sx * sx);
    INFO("log-log slope " << slope << " over " << used << " voxels; worst |sigma - 5 %| " << worstSigma);
    CHECK(slope == Approx(-1.0).margin(0.25));
    CHECK(worstSigma < 0.0005);  // 5 % ± 0.05 %: exact but for int16's rounding
    // Half the variance is one brain-wide series: two voxels' drifts correlate by 0.5 on average.
    double sumCorr = 0.0;
    int pairs = 0;
    for (size_t n = 0; n + brain.size() / 2 < brain.size(); n += 11, ++pairs) {
        const std::vector<double> a = seriesOf(run.functional, brain[n]), b = seriesOf(run.functional, brain[n + brain.size() / 2]);
        const double ma = meanOf(a), mb = meanOf(b);
        double ab = 0.0, aa = 0.0, bb = 0.0;
        for (size_t t = 0; t < a.size(); ++t) {
            ab += (a[t] - ma) * (b[t] - mb);
            aa += (a[t] - ma) * (a[t] - ma);
            bb += (b[t] - mb) * (b[t] - mb);
        }
        sumCorr += ab / std::sqrt(aa * bb);
    }
    INFO("mean correlation " << sumCorr / pairs << " over " << pairs << " pairs");
    CHECK(sumCorr / pairs == Approx(0.5).margin(0.05));
    const Json& f = run.description["noise"]["drift1f"];
    CHECK(f["lowestHz"].asNumber() == Approx(1.0 / 378.0));
    CHECK(f["highestHz"].asNumber() == Approx(1.0 / 6.0));
    CHECK(run.description["noise"]["drift1fPercent"].asNumber() == 5.0);
}

TEST_CASE("simulate --physio: CSF carries the weight ratio over grey, at the aliased cardiac and respiratory frequencies", "[simulate]") {
    SimulateOptions o = quietOptions();
    o.physioPercent = 2.0;
    const SimulatedRun run = boldcast::simulateRun(o);
    const Json& p = run.description["noise"]["physio"];
    const double fc = p["cardiacHz"].asNumber(), fr = p["respiratoryHz"].asNumber(), drift = p["cardiacDriftHz"].asNumber();
    CHECK(fc >= 1.0);
    CHECK(fc <= 1.2);
    CHECK(fr >= 0.25);
    CHECK(fr <= 0.3);
    CHECK(p["weights"]["csf"].asNumber() == 3.0);
    CHECK(p["weights"]["grey"].asNumber() == 1.0);
    CHECK(p["weights"]["white"].asNumber() == 0.5);
    CHECK(p["vesselVoxels"].asInt() > 10);
    const double tr = 3.0, T = 126.0, bin = 1.0 / (T * tr);
    CHECK(p["cardiacAliasedHz"].asNumber() == Approx(aliased(fc, tr)));

    // Away from the dorsal midline (the sinus's ×2) every voxel has its tissue's weight, and the
    // same series: its variance over the run, of the baseline², is weight²·(physio %)²·var(series).
    const auto& g = run.truth.grid;
    double var[4] = {0, 0, 0, 0};
    int64_t count[4] = {0, 0, 0, 0};
    uint64_t brightestCsf = 0;
    double brightest = 0.0;
    for (uint64_t v : brainVoxels(run)) {
        const int64_t i = static_cast<int64_t>(v % 64), j = static_cast<int64_t>((v / 64) % 64), k = static_cast<int64_t>(v / 4096);
        const Vec3 w = boldcast::transformPoint(g.indexToWorld, {double(i), double(j), double(k)});
        if (std::fabs(w[0]) < 20.0) continue;
        const std::vector<double> y = seriesOf(run.functional, v);
        const double m = meanOf(y);
        const int c = static_cast<int>(run.tissue[v]);
        var[c] += (varianceOf(y) - 1.0 / 12.0) / (m * m);
        ++count[c];
        if (run.tissue[v] == boldcast::Tissue::Csf && m > brightest) {
            brightest = m;
            brightestCsf = v;
        }
    }
    const int csf = static_cast<int>(boldcast::Tissue::Csf), grey = static_cast<int>(boldcast::Tissue::Grey),
              white = static_cast<int>(boldcast::Tissue::White);
    REQUIRE(count[csf] > 100);
    REQUIRE(count[grey] > 1000);
    REQUIRE(count[white] > 1000);
    for (int c : {csf, grey, white}) var[c] /= static_cast<double>(count[c]);
    INFO("relative variance: CSF " << var[csf] << ", grey " << var[grey] << ", white " << var[white]);
    CHECK(var[csf] / var[grey] == Approx(9.0).epsilon(0.02));
    CHECK(var[white] / var[grey] == Approx(0.25).epsilon(0.02));
    // The series: two unit cosines and two half-amplitude harmonics, variance 1.25 over a long run.
    CHECK(var[grey] / (0.02 * 0.02) == Approx(1.25).epsilon(0.1));

    // The brightest CSF voxel's spectrum. The respiratory rate is constant: least squares on its
    // fundamental and harmonic at the sampled times gives the fundamental's amplitude, 3 × 2 % of
    // the baseline, and removes both.
    const std::vector<double> y = seriesOf(run.functional, brightestCsf);
    const double m = meanOf(y);
    const double pi = 3.14159265358979323846;
    std::vector<std::vector<double>> cols(5, std::vector<double>(y.size()));
    for (size_t t = 0; t < y.size(); ++t) {
        const double a = 2.0 * pi * fr * static_cast<double>(t) * tr;
        cols[0][t] = 1.0;
        cols[1][t] = std::cos(a);
        cols[2][t] = std::sin(a);
        cols[3][t] = std::cos(2.0 * a);
        cols[4][t] = std::sin(2.0 * a);
    }
    // Normal equations by Gauss-Jordan elimination (5 × 5).
    double M[5][6] = {};
    for (int r = 0; r < 5; ++r) {
        for (int cc = 0; cc < 5; ++cc)
            for (size_t t = 0; t < y.size(); ++t) M[r][cc] += cols[r][t] * cols[cc][t];
        for (size_t t = 0; t < y.size(); ++t) M[r][5] += cols[r][t] * y[t];
    }
    for (int r = 0; r < 5; ++r) {
        const double d = M[r][r];
        for (int cc = 0; cc < 6; ++cc) M[r][cc] /= d;
        for (int r2 = 0; r2 < 5; ++r2)
            if (r2 != r) {
                const double f = M[r2][r];
                for (int cc = 0; cc < 6; ++cc) M[r2][cc] -= f * M[r][cc];
            }
    }
    const double amplitude = std::hypot(M[1][5], M[2][5]) / m;
    INFO("respiratory amplitude " << amplitude << " of the baseline " << m);
    CHECK(amplitude == Approx(0.06).epsilon(0.05));
    std::vector<double> rest(y.size());
    for (size_t t = 0; t < y.size(); ++t) {
        rest[t] = y[t];
        for (int r = 0; r < 5; ++r) rest[t] -= M[r][5] * cols[static_cast<size_t>(r)][t];
    }
    // Without it, the strongest frequency is the cardiac rate aliased at the TR: somewhere in the
    // alias of its swing [fc − drift, fc + drift] (Hann window, to within a bin).
    const std::vector<double> spectrum = periodogram(rest, true);
    const size_t peak = static_cast<size_t>(std::max_element(spectrum.begin(), spectrum.end()) - spectrum.begin());
    const double fPeak = static_cast<double>(peak + 1) * bin;
    double nearest = 1e9, bandLo = 1e9, bandHi = 0.0;
    for (int s = 0; s <= 1000; ++s) {
        const double a = aliased(fc - drift + 2.0 * drift * s / 1000.0, tr);
        nearest = std::min(nearest, std::fabs(a - fPeak));
        bandLo = std::min(bandLo, a);
        bandHi = std::max(bandHi, a);
    }
    INFO("peak " << fPeak << " Hz; the cardiac alias band " << bandLo << " to " << bandHi << " Hz; respiratory alias "
                 << aliased(fr, tr) << " Hz");
    CHECK(nearest <= 1.01 * bin);
    // Not the respiratory's, which the fit removed, and the band is narrow against Nyquist (1/6 Hz).
    CHECK(std::fabs(fPeak - aliased(fr, tr)) > 2.0 * bin);
    CHECK(bandHi - bandLo < 0.035);
    // The same run before the fit peaks at the respiratory alias (a constant rate, one bin).
    const std::vector<double> whole = periodogram(y, true);
    const size_t wholePeak = static_cast<size_t>(std::max_element(whole.begin(), whole.end()) - whole.begin());
    CHECK(std::fabs(static_cast<double>(wholePeak + 1) * bin - aliased(fr, tr)) <= 1.01 * bin);
}

TEST_CASE("simulate: bad --ar1, --drift-1f and --physio name the flag and the value", "[simulate]") {
    auto message = [](SimulateOptions o) {
        o.structural = "analytic";
        try {
            boldcast::simulateRun(o);
        } catch (const boldcast::Error& e) {
            return std::string(e.what());
        }
        return std::string("no error");
    };
    for (double rho : {1.0, -1.0, 1.5, std::nan(""), HUGE_VAL}) {
        SimulateOptions o;
        o.ar1 = rho;
        const std::string m = message(o);
        INFO(m);
        CHECK(m.find("--ar1 = " + boldcast::toString(rho)) != std::string::npos);
    }
    SimulateOptions o;
    o.drift1fPercent = -1.0;
    CHECK(message(o).find("--drift-1f = -1") != std::string::npos);
    o.drift1fPercent = 0.0;
    o.physioPercent = -0.5;
    CHECK(message(o).find("--physio = -0.5") != std::string::npos);
    o.physioPercent = HUGE_VAL;
    CHECK(message(o).find("--physio = inf") != std::string::npos);

#ifdef BOLDCAST_EXE
    // The same from the command line.
    const std::string dir = boldcast::test::scratchDir("simulate-flags");
    for (const std::vector<std::string>& bad : std::vector<std::vector<std::string>>{
             {"--ar1", "1"}, {"--ar1", "-1.2"}, {"--drift-1f", "-2"}, {"--physio", "-1"}}) {
        const auto r = boldcast::test::runCommand(BOLDCAST_EXE, {"simulate", "-o", dir + "/bad", "--structural", "analytic", bad[0], bad[1]}, dir);
        INFO(bad[0] << " " << bad[1] << ": " << r.err);
        CHECK(r.code != 0);
        CHECK(r.err.find(bad[0] + " = " + bad[1]) != std::string::npos);
    }
#endif
}

#ifdef BOLDCAST_EXE
TEST_CASE("simulate --amp 0: a null run, its truth all 0, written, prepped and scored", "[simulate]") {
    const std::string dir = boldcast::test::scratchDir("simulate-null");
    const auto r = boldcast::test::runCommand(BOLDCAST_EXE, {"simulate", "-o", dir + "/sim", "--amp", "0", "--ar1", "0.5", "--seed", "3"}, dir);
    INFO(r.err);
    REQUIRE(r.code == 0);
    const Json sim = Json::parse(readText(dir + "/sim/simulation.json"), "simulation.json");
    CHECK(sim["activationPercent"].asNumber() == 0.0);
    CHECK(sim["noise"]["ar1"].asNumber() == 0.5);
    for (const Json& region : sim["regions"].items()) {
        CHECK(region["truthVoxels"].asInt() == 0);
        CHECK(region["amplitudePercent"].asNumber() == 0.0);
    }
    const NiftiImage truth = boldcast::readNifti(dir + "/sim/truth.nii.gz");
    const auto values = truth.toFloat32();
    REQUIRE(values.size() == 64u * 64u * 24u);
    CHECK(std::all_of(values.begin(), values.end(), [](float v) { return v == 0.0f; }));
    // --amp is --activation: the same run.
    const auto same = boldcast::test::runCommand(BOLDCAST_EXE, {"simulate", "-o", dir + "/sim2", "--activation", "0", "--ar1", "0.5", "--seed", "3"}, dir);
    REQUIRE(same.code == 0);
    CHECK(readText(dir + "/sim/func.nii.gz") == readText(dir + "/sim2/func.nii.gz"));

    // Events mode on it, scored: no truth voxels, so the Dice is 0 over the task steps whatever is shown.
    boldcast::PrepOptions prep;
    prep.func = dir + "/sim/func.nii.gz";
    prep.events = dir + "/sim/events.tsv";
    prep.output = dir + "/null.bcv";
    prep.quiet = true;
    prep.progress = false;
    boldcast::runPrep(prep);
    const boldcast::DiceScore score = boldcast::scoreAgainstTruth(prep.output, dir + "/sim/truth.nii.gz", dir + "/sim/events.tsv");
    CHECK(score.steps > 0);
    CHECK(score.dice == 0.0);
}
#endif

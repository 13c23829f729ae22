// The CPU renderer's pieces below the image: the four-wide samplers against
// their scalar forms and closed-form trilinear interpolation, and the skip
// cells against the samples they let the renderer leave out.
#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "boldcast/bcv.h"
#include "boldcast/json.h"
#include "boldcast/raycast.h"
#include "boldcast/render_shared.h"
#include "boldcast/skip_grid.h"
#include "boldcast/transfer.h"
#include "boldcast/view.h"
#include "samplers.h"
#include "test_paths.h"

using namespace boldcast;

namespace {

// 1 mm voxels, index space = world space.
Grid identityGrid(const std::array<int64_t, 3>& dims) {
    Grid g;
    g.dims = dims;
    g.indexToWorld = identity4();
    return g;
}

// Clamp-to-edge trilinear interpolation in double, from the definition.
template <class Vox>
double trilinearReference(const std::vector<Vox>& v, const std::array<int32_t, 3>& n, double x, double y, double z) {
    const double p[3] = {x, y, z};
    int lo[3], hi[3];
    double f[3];
    for (int a = 0; a < 3; ++a) {
        const double c = std::min(std::max(p[a], 0.0), static_cast<double>(n[a] - 1));
        lo[a] = static_cast<int>(std::floor(c));
        hi[a] = std::min(lo[a] + 1, n[a] - 1);
        f[a] = c - lo[a];
    }
    double sum = 0;
    for (int c = 0; c < 8; ++c) {
        const int i = c & 1 ? hi[0] : lo[0], j = c & 2 ? hi[1] : lo[1], k = c & 4 ? hi[2] : lo[2];
        const double w = (c & 1 ? f[0] : 1 - f[0]) * (c & 2 ? f[1] : 1 - f[1]) * (c & 4 ? f[2] : 1 - f[2]);
        sum += w * static_cast<double>(v[static_cast<size_t>(i + n[0] * (j + n[1] * k))]);
    }
    return sum;
}

template <class Vox>
void checkSampler(const std::array<int32_t, 3>& n, uint32_t seed) {
    std::mt19937 rng(seed);
    std::vector<Vox> v(static_cast<size_t>(n[0]) * static_cast<size_t>(n[1]) * static_cast<size_t>(n[2]));
    std::uniform_int_distribution<int> value(0, sizeof(Vox) == 1 ? 255 : 65535);
    for (Vox& q : v) q = static_cast<Vox>(value(rng));
    const float scale = 0.5f, offset = -3.0f;
    const auto s = cpu::StructuralSampler<Vox>::forVolume(v.data(), {n[0], n[1], n[2]}, scale, offset);
    // Positions from a voxel outside each face to a voxel beyond it, and the exact faces.
    std::uniform_real_distribution<float> px(-1.0f, static_cast<float>(n[0])), py(-1.0f, static_cast<float>(n[1])),
        pz(-1.0f, static_cast<float>(n[2]));
    for (int trial = 0; trial < 2000; ++trial) {
        cpu::F4 x, y, z;
        for (int l = 0; l < 4; ++l) {
            x[l] = trial % 7 == 0 ? static_cast<float>(n[0] - 1) : px(rng);
            y[l] = trial % 11 == 0 ? 0.0f : py(rng);
            z[l] = pz(rng);
        }
        const cpu::F4 four = s.sample4(x, y, z);
        // Eight lanes: these four, then the same positions reversed.
        cpu::Lanes<8>::F x8, y8, z8;
        for (int l = 0; l < 4; ++l) {
            x8[l] = x8[7 - l] = x[l];
            y8[l] = y8[7 - l] = y[l];
            z8[l] = z8[7 - l] = z[l];
        }
        const cpu::Lanes<8>::F eight = s.template sampleN<8>(x8, y8, z8);
        for (int l = 0; l < 4; ++l) {
            const float one = s(x[l], y[l], z[l]);
            INFO("dims " << n[0] << "x" << n[1] << "x" << n[2] << " at (" << x[l] << ", " << y[l] << ", " << z[l] << ")");
            // Lanes copied out first: clang takes no address of a vector element.
            const float lane4 = four[l], lane8 = eight[l], lane8r = eight[7 - l];
            CHECK(std::memcmp(&one, &lane4, sizeof(float)) == 0);
            CHECK(std::memcmp(&one, &lane8, sizeof(float)) == 0);
            CHECK(std::memcmp(&one, &lane8r, sizeof(float)) == 0);
            const double ref = offset + scale * trilinearReference(v, n, x[l], y[l], z[l]);
            CHECK(std::fabs(static_cast<double>(one) - ref) <= 1e-5 * (sizeof(Vox) == 1 ? 255.0 : 65535.0));
        }
    }
}

}  // namespace

TEST_CASE("samplers: four- and eight-wide structural sampling equal the scalar sampler and closed-form trilinear", "[render][samplers]") {
    SECTION("uint8") {
        checkSampler<uint8_t>({7, 5, 6}, 1);
        checkSampler<uint8_t>({2, 2, 2}, 2);
    }
    SECTION("uint16") { checkSampler<uint16_t>({9, 4, 3}, 3); }
    SECTION("axes of one voxel") {
        checkSampler<uint8_t>({1, 5, 6}, 4);
        checkSampler<uint8_t>({7, 1, 1}, 5);
        checkSampler<uint16_t>({1, 1, 4}, 6);
    }
}

TEST_CASE("samplers: the four-wide window and table index equal the shared formulas", "[render][samplers]") {
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> value(-50.0f, 350.0f);
    const float lo = 12.5f, hi = 240.0f, inv = shared::windowInverse(lo, hi);
    for (int trial = 0; trial < 5000; ++trial) {
        cpu::F4 v;
        for (int l = 0; l < 4; ++l) v[l] = trial % 13 == 0 ? (l % 2 ? lo : hi) : value(rng);
        const cpu::I4 fused = cpu::windowedIndex4(v, lo, inv);
        cpu::Lanes<8>::F v8;
        for (int l = 0; l < 8; ++l) v8[l] = v[l % 4];
        const cpu::Lanes<8>::I fused8 = cpu::windowedIndex<8>(v8, lo, inv);
        for (int l = 0; l < 8; ++l) CHECK(fused8[l] == fused[l % 4]);
        const cpu::I4 plain = cpu::tableIndex4(cpu::windowValue4(v, lo, inv));
        for (int l = 0; l < 4; ++l) {
            INFO("value " << v[l]);
            CHECK(fused[l] == shared::tableIndex(shared::windowValue(v[l], lo, inv)));
            CHECK(plain[l] == fused[l]);
        }
    }
}

namespace {

std::shared_ptr<const BcvFile> structuralFile(const std::string& name, const std::array<int64_t, 3>& dims, int brick,
                                              std::vector<float>& values, uint32_t seed) {
    FloatVolume v(identityGrid(dims), 0.0f);
    // Mostly zero, with sparse bright voxels and a few one-voxel walls: many cells empty,
    // and flagged cells next to empty ones everywhere.
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    for (int64_t k = 0; k < dims[2]; ++k)
        for (int64_t j = 0; j < dims[1]; ++j)
            for (int64_t i = 0; i < dims[0]; ++i) {
                float& q = v.voxels[static_cast<size_t>(v.grid.index(i, j, k))];
                if (u(rng) < 0.01f) q = 255.0f;
                if (i == 11 || j == 6) q = 200.0f;
            }
    v.voxels[0] = 0.0f;  // the value range starts at 0
    values.assign(v.voxels.begin(), v.voxels.end());
    BcvWriteOptions o;
    o.brickSize = brick;
    const std::string path = test::scratchDir("skip_grid") + "/" + name + ".bcv";
    {
        BcvWriter w(path, o);
        w.setStructural(v);
        w.finish(Json::object());
    }
    return BcvFile::open(path);
}

// Structural mode over the uint8 range, the settings the skip-grid tests vary the TF of.
RenderSettings structuralFullWindow() {
    RenderSettings s;
    s.mode = shared::kModeStructural;
    s.windowLo = 0;
    s.windowHi = 255;
    return s;
}

}  // namespace

TEST_CASE("shared rays: firstSample is the first lattice index at or past a parameter, in the loops' float arithmetic",
          "[render][samplers]") {
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> t0s(0.0f, 400.0f), dts(0.01f, 4.0f), spans(-5.0f, 3000.0f);
    for (int i = 0; i < 20000; ++i) {
        const float t0 = t0s(rng), dt = dts(rng), invDt = 1.0f / dt, ta = t0 + spans(rng) * dt;
        const int maxSteps = 3000 + 8;
        const int k = shared::firstSample(t0, dt, invDt, maxSteps, ta);
        INFO("t0 " << t0 << " dt " << dt << " ta " << ta);
        REQUIRE(k >= 0);
        CHECK(t0 + static_cast<float>(k) * dt >= ta);
        if (k > 0) CHECK(!(t0 + static_cast<float>(k - 1) * dt >= ta));
    }
    // A leap that never ends (a face kFar away) lands past every sample a ray can have.
    CHECK(shared::firstSample(1.0f, 0.5f, 2.0f, 100, shared::kFar) >= 100);
}

TEST_CASE("shared rays: pixelRay clips to the box and the planes, and leapExit leaves the largest empty cell", "[render][samplers]") {
    // Orthographic, one ray from (-10, 2, 3) along +x through the box [-0.5, 9.5]³.
    ViewRays v{};
    v.base = {-10.0f, 2.0f, 3.0f};
    v.dir = {1.0f, 0.0f, 0.0f};
    v.perspective = 0;
    v.boxHi = {9.5f, 9.5f, 9.5f};
    shared::Ray r;
    REQUIRE(shared::pixelRay(v, 0.0f, 0.0f, r));
    CHECK(r.t0 == 9.5f);
    CHECK(r.c0 == 9.5f);
    CHECK(r.c1 == 19.5f);
    CHECK(r.invD.x == 1.0f);
    CHECK(r.invD.y == shared::kFar);
    CHECK(r.invD.z == shared::kFar);
    CHECK((r.ahead.x == 1.0f && r.ahead.y == 1.0f && r.ahead.z == 1.0f));
    CHECK((r.inward.x == shared::kLeapMargin && r.inward.y == shared::kLeapMargin));
    CHECK((r.fo.x == 0.0f && r.fd.x == 0.0f));  // no functional grid
    // Level-0 cells of 4 voxels; cell (3, 0, 0) lies in an empty level-1 cell spanning x in [8, 16).
    CHECK(shared::leapExit(glm::ivec3(3, 0, 0), shared::emptyCellCode(1), 4.0f, r) == 16.0f - shared::kLeapMargin + 10.0f);

    // Keeps x <= 5: the ray ends there.
    v.planes[v.planeCount++] = glm::vec4(1.0f, 0.0f, 0.0f, 5.0f);
    REQUIRE(shared::pixelRay(v, 0.0f, 0.0f, r));
    CHECK(r.c0 == 9.5f);
    CHECK(r.c1 == 15.0f);
    // Keeps y <= 1, which the ray, parallel to it at y = 2, never enters.
    v.planes[v.planeCount++] = glm::vec4(0.0f, 1.0f, 0.0f, 1.0f);
    CHECK_FALSE(shared::pixelRay(v, 0.0f, 0.0f, r));
}

TEST_CASE("skip grid: cells nest in the file's bricks", "[render][skip]") {
    std::vector<float> values;
    for (const auto& [brick, cell] : std::vector<std::pair<int, int>>{{16, 2}, {8, 2}, {32, 2}, {12, 3}, {7, 7}, {2, 2}, {3, 3}}) {
        const auto f = structuralFile("nest" + std::to_string(brick), {30, 17, 9}, brick, values, 1);
        const SkipGrid g(*f);
        INFO("brick " << brick);
        CHECK(g.cellSize() == cell);
        CHECK(f->bricks().brickSize % g.cellSize() == 0);
        CHECK(g.dims(0)[0] == (30 + cell - 1) / cell);
        CHECK(g.dims(g.levels() - 1) == std::array<int64_t, 3>{1, 1, 1});
    }
    // A volume smaller than one brick (fewer cell levels than cells per brick edge).
    const auto tiny = structuralFile("tiny", {6, 5, 3}, 32, values, 2);
    SkipGrid g(*tiny);
    CHECK(g.cellSize() == 2);
    CHECK(g.levels() == 3);  // 3x3x2 cells, then 2x2x1, then 1
    CpuRenderer renderer(tiny);
    RenderSettings s = structuralFullWindow();
    s.tf = parseTf("0:0.5,1:0.5");  // every value visible
    g.update(renderer.resolved(s));
    CHECK(g.bricksVisibleFraction() == 1.0);
    CHECK(g.flags(2)[0] == kCellStructural);
    s.tf = parseTf("0:0,0.99:0,1:0.5");  // nothing below the top entry: the mostly-zero volume hides
    g.update(renderer.resolved(s));
    const bool anyBright = std::count(values.begin(), values.end(), 255.0f) > 0;
    CHECK(g.bricksVisibleFraction() == (anyBright ? 1.0 : 0.0));
    CHECK(g.flags(2)[0] == (anyBright ? kCellStructural : 0));
}

TEST_CASE("skip grid: an unflagged cell holds no sample of non-zero opacity, and levels are the union of their children",
          "[render][skip]") {
    std::vector<float> values;
    const std::array<int64_t, 3> n = {29, 22, 19};
    const auto f = structuralFile("cells", n, 8, values, 3);
    SkipGrid g(*f);
    CpuRenderer renderer(f);
    RenderSettings s = structuralFullWindow();
    for (const std::string tf : {"0:0,0.5:0,0.51:0.4,1:0.4", "0:0,0.7:0,0.9:1,0.95:0,1:0", "translucent"}) {
        s.tf = parseTf(tf);
        const RenderSettings r = renderer.resolved(s);
        g.update(r);
        const float inv = shared::windowInverse(0.0f, 255.0f);
        // Sample positions inside each unflagged cell ([c·S, (c+1)·S) per axis, with the volume
        // box's outer half voxel in the first and last cells), with the renderer's own sampler.
        REQUIRE(f->structuralType() == BcvStructuralType::UInt8);
        const auto sampler = cpu::StructuralSampler<uint8_t>::forVolume(f->structuralVoxels(), n, static_cast<float>(f->structuralScale()),
                                         static_cast<float>(f->structuralOffset()));
        std::mt19937 rng(11);
        const auto& d = g.dims(0);
        const float size = static_cast<float>(g.cellSize());
        std::uniform_real_distribution<float> u(0.0f, 1.0f);
        const auto position = [&](int a, int64_t ci) {
            const float lo = ci == 0 ? -0.5f : static_cast<float>(ci) * size;
            const float hi = std::min(static_cast<float>(ci + 1) * size, static_cast<float>(n[a]) - 0.5f);
            return std::min(lo + u(rng) * (hi - lo), std::nextafter(hi, lo));
        };
        uint64_t unflagged = 0, flagged = 0;
        for (int64_t cz = 0; cz < d[2]; ++cz)
            for (int64_t cy = 0; cy < d[1]; ++cy)
                for (int64_t cx = 0; cx < d[0]; ++cx) {
                    if (g.flags(0)[static_cast<size_t>(cx + d[0] * (cy + d[1] * cz))]) {
                        ++flagged;
                        continue;
                    }
                    ++unflagged;
                    for (int trial = 0; trial < 40; ++trial) {
                        const float x = position(0, cx), y = position(1, cy), z = position(2, cz);
                        const int idx = shared::tableIndex(shared::windowValue(sampler(x, y, z), 0.0f, inv));
                        INFO("tf " << tf << " cell (" << cx << ", " << cy << ", " << cz << ") at (" << x << ", " << y << ", " << z << ")");
                        REQUIRE(r.tf.table[static_cast<size_t>(idx)] == 0.0f);
                    }
                }
        INFO("tf " << tf);
        CHECK(unflagged > 0);
        CHECK(flagged > 0);
        for (int L = 1; L < g.levels(); ++L) {
            const auto& cd = g.dims(L - 1);
            const auto& pd = g.dims(L);
            std::vector<uint8_t> expect(g.flags(L).size(), 0);
            for (int64_t z = 0; z < cd[2]; ++z)
                for (int64_t y = 0; y < cd[1]; ++y)
                    for (int64_t x = 0; x < cd[0]; ++x)
                        expect[static_cast<size_t>(x / 2 + pd[0] * (y / 2 + pd[1] * (z / 2)))] |=
                            g.flags(L - 1)[static_cast<size_t>(x + cd[0] * (y + cd[1] * z))];
            CHECK(expect == g.flags(L));
        }
    }
    // Without skipping every cell is flagged.
    s.skip = false;
    g.update(renderer.resolved(s));
    for (int L = 0; L < g.levels(); ++L)
        for (uint8_t b : g.flags(L)) REQUIRE(b == kCellStructural);
    CHECK(g.bricksVisibleFraction() == 1.0);
}

TEST_CASE("skip grid: a cell's code is its flags, or names the largest empty cell holding it", "[render][skip]") {
    std::vector<float> values;
    const std::array<int64_t, 3> n = {37, 26, 21};
    const auto f = structuralFile("codes", n, 8, values, 5);
    SkipGrid g(*f);
    CpuRenderer renderer(f);
    RenderSettings s = structuralFullWindow();
    uint64_t emptyAbove0 = 0;
    for (const std::string tf : {"0:0,0.5:0,0.51:0.4,1:0.4", "0:0,0.9:0,0.95:1,1:1"}) {
        s.tf = parseTf(tf);
        g.update(renderer.resolved(s));
        const uint8_t* codes = g.paddedCodes();
        const auto& d = g.dims(0);
        const auto flagsAt = [&](int L, int64_t x, int64_t y, int64_t z) {
            const auto& dl = g.dims(L);
            return g.flags(L)[static_cast<size_t>((x >> L) + dl[0] * ((y >> L) + dl[1] * (z >> L)))];
        };
        for (int64_t z = 0; z < d[2]; ++z)
            for (int64_t y = 0; y < d[1]; ++y)
                for (int64_t x = 0; x < d[0]; ++x) {
                    const int code = codes[static_cast<size_t>(x | (y << g.paddedShiftY()) | (z << g.paddedShiftZ()))];
                    const uint8_t flags = flagsAt(0, x, y, z);
                    INFO("tf " << tf << " cell (" << x << ", " << y << ", " << z << ") code " << code);
                    if (flags) {
                        REQUIRE(code == flags);
                        continue;
                    }
                    REQUIRE(code == shared::emptyCellCode(shared::emptyCellLevel(code)));
                    const int L = shared::emptyCellLevel(code);
                    REQUIRE(flagsAt(L, x, y, z) == 0);
                    if (L + 1 < g.levels()) REQUIRE(flagsAt(L + 1, x, y, z) != 0);
                    emptyAbove0 += L > 0;
                }
        // The pad cells beyond the grid carry the parts sampled.
        CHECK(codes[static_cast<size_t>(d[0])] == kCellStructural);
    }
    CHECK(emptyAbove0 > 0);
    // Codes follow the flags when they change (and a file's every cell when nothing is skipped).
    s.skip = false;
    g.update(renderer.resolved(s));
    const uint8_t* codes = g.paddedCodes();
    CHECK(codes[0] == kCellStructural);
}

TEST_CASE("skip grid: a cell takes the activity bit of every brick its region reaches", "[render][skip]") {
    // Structural 40x36x20 (brick 8: 5x5x3 bricks, cells of 2), a functional grid of the same
    // size with sparse activity; per step, every level-0 cell's activity bit must cover each
    // brick whose voxel-centred box [b·8 − ½, (b+1)·8 − ½) meets the cell's [c·2, (c+1)·2).
    const std::array<int64_t, 3> n = {40, 36, 20};
    FloatVolume v(identityGrid(n), 100.0f);
    v.voxels[0] = 0.0f;
    std::vector<std::vector<float>> steps(3, std::vector<float>(v.grid.voxelCount(), 0.0f));
    std::mt19937 rng(5);
    std::uniform_int_distribution<size_t> where(0, v.grid.voxelCount() - 1);
    for (auto& st : steps)
        for (int i = 0; i < 12; ++i) st[where(rng)] = (i % 2 ? 9.0f : -9.0f);
    BcvWriteOptions o;
    o.brickSize = 8;
    const std::string path = test::scratchDir("skip_grid") + "/act.bcv";
    {
        BcvWriter w(path, o);
        w.setStructural(v);
        w.beginActivity(v.grid, static_cast<int64_t>(steps.size()), 2.0);
        for (size_t t = 0; t < steps.size(); ++t) w.addStep(steps[t].data(), 2.0 * static_cast<double>(t));
        w.finish(Json::object());
    }
    const auto f = BcvFile::open(path);
    SkipGrid g(*f);
    CpuRenderer renderer(f);
    REQUIRE(g.cellSize() == 2);
    RenderSettings s;
    s.mode = shared::kModeActivity;
    s.thresholdPos = s.thresholdNeg = 3.0;
    const auto& d = g.dims(0);
    const BrickGrid& bricks = f->bricks();
    uint64_t lit = 0;
    for (int64_t t : {0, 1, 2, 1, 0}) {  // forwards and back: the per-step partial rebuild
        s.time = t;
        const RenderSettings r = renderer.resolved(s);
        g.update(r);
        const bcv::ActivityBound* ab = f->stepBounds(t);
        for (int64_t cz = 0; cz < d[2]; ++cz)
            for (int64_t cy = 0; cy < d[1]; ++cy)
                for (int64_t cx = 0; cx < d[0]; ++cx) {
                    bool expect = false;
                    const int64_t c[3] = {cx, cy, cz};
                    int64_t lo[3], hi[3];
                    for (int a = 0; a < 3; ++a) {
                        // Bricks whose box meets [2c, 2c + 2): b·8 − ½ < 2c + 2 and (b+1)·8 − ½ > 2c.
                        lo[a] = (2 * c[a] + 1) / 8;  // smallest b with (b+1)·8 − ½ > 2c
                        hi[a] = std::min<int64_t>((2 * c[a] + 2) / 8, bricks.bricks[a] - 1);  // largest b with b·8 − ½ < 2c + 2
                    }
                    for (int64_t bz = lo[2]; bz <= hi[2]; ++bz)
                        for (int64_t by = lo[1]; by <= hi[1]; ++by)
                            for (int64_t bx = lo[0]; bx <= hi[0]; ++bx) {
                                const bcv::ActivityBound& b = ab[bricks.index(bx, by, bz)];
                                expect = expect || b.posMax >= r.thresholdPos || -b.negMin >= r.thresholdNeg;
                            }
                    const bool got = g.flags(0)[static_cast<size_t>(cx + d[0] * (cy + d[1] * cz))] & kCellActivity;
                    INFO("time " << t << " cell (" << cx << ", " << cy << ", " << cz << ")");
                    REQUIRE(got == expect);
                    lit += got;
                }
    }
    CHECK(lit > 0);
}

// The CPU raycaster against closed forms: a constant-density sphere and slab
// (brightness 255·(1 − (1 − α0)^L) over a chord of L voxels), where a single
// functional voxel projects, brick skipping that changes no byte, early ray
// termination within its residual, the sample statistics, and the settings errors.
#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "boldcast/bcv.h"
#include "boldcast/error.h"
#include "boldcast/json.h"
#include "boldcast/lut.h"
#include "boldcast/raycast.h"
#include "boldcast/render_shared.h"
#include "boldcast/transfer.h"
#include "test_paths.h"

#include <glm/gtc/constants.hpp>

namespace {

using namespace boldcast;
using shared::kModeActivity;
using shared::kModeCombined;
using shared::kModeMinIp;
using shared::kModeMip;
using shared::kModeStructural;

constexpr double kPi = glm::pi<double>();
// The elevation of a cube's diagonal: atan(1/√2).
const double kDiagonalElevation = std::atan(1.0 / std::sqrt(2.0)) * 180.0 / kPi;

double dbl(int64_t v) { return static_cast<double>(v); }

double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }

// 1 mm voxels, axis aligned, the grid's centre at the world origin.
Grid centredGrid(const std::array<int64_t, 3>& dims) {
    Grid g;
    g.dims = dims;
    g.indexToWorld = identity4();
    for (int a = 0; a < 3; ++a) g.indexToWorld[a][3] = -(dbl(dims[a]) - 1.0) / 2.0;
    return g;
}

// Rotation by `deg` degrees about `axis` (Rodrigues).
Mat3 rotation(Vec3 axis, double deg) {
    const double n = std::sqrt(dot(axis, axis));
    for (double& c : axis) c /= n;
    const double a = deg * kPi / 180.0, c = std::cos(a), s = std::sin(a), C = 1.0 - c;
    const double x = axis[0], y = axis[1], z = axis[2];
    return {{{c + x * x * C, x * y * C - z * s, x * z * C + y * s},
             {y * x * C + z * s, c + y * y * C, y * z * C - x * s},
             {z * x * C - y * s, z * y * C + x * s, c + z * z * C}}};
}

// An oblique grid: index -> world = R·diag(sizes)·index + t, with t chosen so the
// grid's centre lands on `centreWorld` (a negative size flips that axis).
Grid obliqueGrid(const std::array<int64_t, 3>& dims, const Mat3& R, const Vec3& sizes, const Vec3& centreWorld) {
    Grid g;
    g.dims = dims;
    g.indexToWorld = identity4();
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) g.indexToWorld[r][c] = R[r][c] * sizes[c];
    const Vec3 ci = {(dbl(dims[0]) - 1) / 2, (dbl(dims[1]) - 1) / 2, (dbl(dims[2]) - 1) / 2};
    for (int r = 0; r < 3; ++r) {
        double v = centreWorld[r];
        for (int c = 0; c < 3; ++c) v -= g.indexToWorld[r][c] * ci[c];
        g.indexToWorld[r][3] = v;
    }
    return g;
}

std::shared_ptr<const BcvFile> writeBcv(const std::string& path, const FloatVolume* structural, const Grid* functional,
                                        const std::vector<std::vector<float>>& steps, int brickSize) {
    BcvWriteOptions o;
    o.brickSize = brickSize;
    BcvWriter w(path, o);
    if (structural) w.setStructural(*structural);
    if (functional) {
        w.beginActivity(*functional, static_cast<int64_t>(steps.size()), 2.0);
        for (size_t t = 0; t < steps.size(); ++t) w.addStep(steps[t].data(), 2.0 * static_cast<double>(t));
    }
    w.finish(Json::object());
    return BcvFile::open(path);
}

// Every entry white: a sample's colour equals its opacity, so R = G = B = A.
ColourLut whiteLut() {
    ColourLut l;
    l.name = "white";
    for (auto& e : l.rgb) e = {255, 255, 255};
    return l;
}

// Opacity a0 for table entries 128..255 (normalised value >= 127.5/255 once rounded
// to the nearest entry), 0 for 0..127: a step at the half level.
OpacityTf stepTf(double a0) { return piecewiseTf({{0.0, 0.0}, {127.0 / 255.0, 0.0}, {128.0 / 255.0, a0}, {1.0, a0}}); }

// 255·(1 − (1 − α0)^L): a white medium of opacity α0 per voxel over L voxels.
double brightness(double a0, double L) { return 255.0 * (1.0 - std::pow(1.0 - a0, std::max(L, 0.0))); }

struct Image {
    int w = 0, h = 0;
    std::vector<uint8_t> rgba;
    RenderStats stats;
    const uint8_t* px(int x, int y) const { return &rgba[(static_cast<size_t>(y) * static_cast<size_t>(w) + static_cast<size_t>(x)) * 4]; }
};

Image renderImage(CpuRenderer& r, const RenderSettings& s) {
    Image im;
    im.w = s.width;
    im.h = s.height;
    // Filled with a marker so that a pixel the renderer never wrote shows up.
    im.rgba.assign(static_cast<size_t>(s.width) * static_cast<size_t>(s.height) * 4, 0xAB);
    r.render(s, im.rgba.data(), &im.stats);
    return im;
}

// The bounding radius render() frames: centre of the voxel grid to its farthest box corner.
double boundingRadius(const Grid& g) {
    const Vec3 c = transformPoint(g.indexToWorld, {(dbl(g.dims[0]) - 1) / 2, (dbl(g.dims[1]) - 1) / 2, (dbl(g.dims[2]) - 1) / 2});
    double r = 0;
    for (int k = 0; k < 8; ++k) {
        const Vec3 p = transformPoint(g.indexToWorld, {k & 1 ? dbl(g.dims[0]) - 0.5 : -0.5, k & 2 ? dbl(g.dims[1]) - 0.5 : -0.5,
                                                       k & 4 ? dbl(g.dims[2]) - 0.5 : -0.5});
        const Vec3 d = sub(p, c);
        r = std::max(r, std::sqrt(dot(d, d)));
    }
    return r;
}

// The screen axes of the orbit camera (raycast.h): the eye lies along
// back = (sin az·cos el, cos az·cos el, sin el) from the centre (azimuth 0 at
// +y, anterior; positive azimuth toward +x, the subject's right); screen right
// = normalize(−back × ẑ) = (−cos az, sin az, 0); screen up = right × −back
// = (−sin az·sin el, −cos az·sin el, cos el). Default: right = −x, up = +z.
struct Basis {
    Vec3 right, up;
};
Basis orbitBasis(double azDeg, double elDeg) {
    const double az = azDeg * kPi / 180.0, el = elDeg * kPi / 180.0;
    return {{-std::cos(az), std::sin(az), 0.0}, {-std::sin(az) * std::sin(el), -std::cos(az) * std::sin(el), std::cos(el)}};
}

// Continuous pixel coordinates (column, row; pixel centres at integers, row 0 at
// the top) where world point p projects in an orthographic view. A pixel's ray
// passes at u·halfH along right and v·halfH along up from the centre, with
// u = ((col + 0.5)/W·2 − 1)·W/H + panX and v = 1 − (row + 0.5)/H·2 + panY;
// halfH = bounding radius / zoom.
std::array<double, 2> projectOrtho(const Vec3& p, const Vec3& centre, const Basis& b, double halfH, int w, int h, double panX = 0,
                                   double panY = 0) {
    const Vec3 d = sub(p, centre);
    const double u = dot(d, b.right) / halfH, v = dot(d, b.up) / halfH;
    const double aspect = static_cast<double>(w) / h;
    return {((u - panX) / aspect + 1.0) / 2.0 * w - 0.5, (1.0 - (v - panY)) / 2.0 * h - 0.5};
}

// The screen offset (mm along right, along up) of pixel (col, row)'s orthographic ray from the centre.
std::array<double, 2> pixelOffset(int col, int row, int w, int h, double halfH, double panX = 0, double panY = 0) {
    const double aspect = static_cast<double>(w) / h;
    return {(((col + 0.5) / w * 2.0 - 1.0) * aspect + panX) * halfH, (1.0 - (row + 0.5) / h * 2.0 + panY) * halfH};
}

std::string describe(const RenderSettings& s) {
    std::ostringstream o;
    o << "mode " << s.mode << " blend " << s.blend << " tf '" << s.tf.description << "' window " << s.windowLo << ".." << s.windowHi
      << " step " << s.step << " ert " << (s.useErt ? s.ert : -1.0) << " clips " << s.clips.size() << " time " << s.time << " thr "
      << s.thresholdPos << "/" << s.thresholdNeg << " | " << s.width << "x" << s.height << (s.camera.perspective ? " persp" : " ortho")
      << " az " << s.camera.azimuthDeg << " el " << s.camera.elevationDeg << " zoom " << s.camera.zoom << " pan " << s.camera.panX << ","
      << s.camera.panY << " fov " << s.camera.fovDeg;
    return o.str();
}

// ---------------------------------------------------------------------------
// The adversarial scene for skipping: brick size 8, an outer layer of bricks
// (with its 1-voxel apron) holding only the background, and inside it a smooth
// field, a constant block (a zero-opacity island for band transfer functions),
// single voxels on brick boundaries and corners, and sparse activity on an
// oblique functional grid, one voxel at exactly threshold·1.0001.

struct SkipScene {
    std::shared_ptr<const BcvFile> file;
    double background = 0;
    double threshold = 0;  // the stored just-above voxel / 1.0001
    int64_t steps = 4;
};

SkipScene makeSkipScene(const std::string& path, const std::array<int64_t, 3>& dims, bool inverted) {
    const int brick = 8;
    Grid g = centredGrid(dims);
    SkipScene sc;
    sc.background = inverted ? 255 : 0;
    FloatVolume v(g, static_cast<float>(sc.background));
    // Interior voxels: outside every outer brick's apron (the first brick's apron reaches
    // voxel 8, the last brick's starts one voxel before it).
    std::array<int64_t, 3> lo{}, hi{};
    for (int a = 0; a < 3; ++a) {
        const int64_t nb = (dims[a] + brick - 1) / brick;
        lo[a] = brick + 1;
        hi[a] = (nb - 1) * brick - 2;
    }
    auto inside = [&](int64_t i, int64_t j, int64_t k) {
        return i >= lo[0] && i <= hi[0] && j >= lo[1] && j <= hi[1] && k >= lo[2] && k <= hi[2];
    };
    const double cx = dbl(lo[0] + hi[0]) / 2, cy = dbl(lo[1] + hi[1]) / 2, cz = dbl(lo[2] + hi[2]) / 2;
    const double rx = dbl(hi[0] - lo[0]) * 0.3, ry = dbl(hi[1] - lo[1]) * 0.3, rz = dbl(hi[2] - lo[2]) * 0.3;
    for (int64_t k = lo[2]; k <= hi[2]; ++k)
        for (int64_t j = lo[1]; j <= hi[1]; ++j)
            for (int64_t i = lo[0]; i <= hi[0]; ++i) {
                const double ex = (dbl(i) - cx) / rx, ey = (dbl(j) - cy) / ry, ez = (dbl(k) - cz) / rz;
                if (ex * ex + ey * ey + ez * ez <= 1.0) {
                    const double f = 0.5 + 0.5 * std::sin(0.45 * dbl(i) + 0.2 * dbl(j)) * std::cos(0.35 * dbl(k) - 0.1 * dbl(i));
                    v.at(i, j, k) = static_cast<float>(std::floor(40.0 + 200.0 * f));
                }
            }
    // A constant block of value 100 (x = 0.39) in one corner of the interior.
    for (int64_t k = hi[2] - 7; k <= hi[2]; ++k)
        for (int64_t j = lo[1]; j <= lo[1] + 7; ++j)
            for (int64_t i = lo[0]; i <= lo[0] + 7; ++i) v.at(i, j, k) = 100.0f;
    // One-voxel features on brick faces, edges and corners (indices 15|16, 23|24, 31|32).
    const float bright = inverted ? 0.0f : 255.0f;
    const std::array<std::array<int64_t, 3>, 12> singles = {{{15, 15, 15},
                                                            {16, 16, 16},
                                                            {23, 16, 31},
                                                            {24, 15, 32},
                                                            {31, 24, 16},
                                                            {32, 23, 15},
                                                            {15, 31, 24},
                                                            {16, 24, 23},
                                                            {31, 31, 31},
                                                            {32, 9, 16},
                                                            {9, 23, 32},
                                                            {24, 30, 9}}};
    const std::array<float, 4> values = {bright, 77.0f, 178.0f, 200.0f};
    size_t nSingles = 0;
    for (size_t s = 0; s < singles.size(); ++s) {
        const auto& p = singles[s];
        if (!inside(p[0], p[1], p[2])) continue;
        v.at(p[0], p[1], p[2]) = values[s % values.size()];
        ++nSingles;
    }
    REQUIRE(nSingles >= 8);

    // Functional: rotated, anisotropic, the j axis flipped, centred near the volume's centre.
    const Grid fg = obliqueGrid({14, 12, 13}, rotation({0.3, -1.0, 0.8}, 33.0), {2.2, -3.1, 2.7}, {1.0, -0.5, 0.7});
    std::vector<std::vector<float>> steps(static_cast<size_t>(sc.steps), std::vector<float>(fg.voxelCount(), 0.0f));
    auto setAct = [&](size_t t, int64_t i, int64_t j, int64_t k, float a) { steps[t][fg.index(i, j, k)] = a; };
    // t = 0: positive and negative blobs well above the threshold (about 3).
    setAct(0, 6, 5, 6, 10.0f);
    setAct(0, 7, 6, 6, 6.0f);
    setAct(0, 5, 6, 7, -8.0f);
    setAct(0, 7, 5, 5, -4.0f);
    setAct(0, 6, 6, 5, 3.5f);
    // t = 1: the step's maximum just above the threshold on a 2×2×2 block (so the trilinear
    // value is exactly that inside the block's cell, where samples see it), a voxel just
    // below, a weak negative.
    for (int64_t k = 6; k <= 7; ++k)
        for (int64_t j = 4; j <= 5; ++j)
            for (int64_t i = 6; i <= 7; ++i) setAct(1, i, j, k, 3.0f * 1.0001f);
    setAct(1, 5, 6, 5, 3.0f * 0.9999f);
    setAct(1, 5, 5, 4, -2.0f);
    // t = 2: no activity at all. t = 3: isolated strong voxels (30× the threshold), whose
    // trilinear tents stay above it out to weight 1/30, close to their footprints' edges.
    // They lie within (7, 3.5, 7) mm of the centre: B's interior is only ±10 mm in y, and an
    // outer brick's footprint reaches a rotated brick's bounding box plus a voxel inward.
    int strong = 0;
    for (int64_t k = 3; k <= 9; ++k)
        for (int64_t j = 2; j <= 9; ++j)
            for (int64_t i = 3; i <= 10; ++i) {
                const Vec3 w = transformPoint(fg.indexToWorld, {dbl(i), dbl(j), dbl(k)});
                if ((i + j + k) % 3 != 0 || std::fabs(w[0]) > 7 || std::fabs(w[1]) > 3.5 || std::fabs(w[2]) > 7) continue;
                setAct(3, i, j, k, strong % 2 ? -90.0f : 90.0f);
                ++strong;
            }
    REQUIRE(strong >= 4);
    sc.file = writeBcv(path, &v, &fg, steps, brick);
    const FloatVolume stored = sc.file->stepActivity(1);
    const float top = stored.at(6, 5, 6);
    REQUIRE(top > 2.99f);
    REQUIRE(stored.at(7, 4, 7) == top);
    // The threshold is exact: the stored voxel is threshold·1.0001.
    sc.threshold = static_cast<double>(top) / 1.0001;
    REQUIRE(static_cast<double>(top) > sc.threshold);

    // The outer layer of bricks holds no activity reaching the threshold at any time step,
    // so wherever the structural part is empty there, every ray crosses an invisible brick.
    const BrickGrid& bg = sc.file->bricks();
    for (int64_t t = 0; t < sc.steps; ++t) {
        const bcv::ActivityBound* ab = sc.file->stepBounds(t);
        for (int64_t bz = 0; bz < bg.bricks[2]; ++bz)
            for (int64_t by = 0; by < bg.bricks[1]; ++by)
                for (int64_t bx = 0; bx < bg.bricks[0]; ++bx) {
                    const bool outer = bx == 0 || by == 0 || bz == 0 || bx == bg.bricks[0] - 1 || by == bg.bricks[1] - 1 ||
                                       bz == bg.bricks[2] - 1;
                    if (!outer) continue;
                    const auto& b = ab[bg.index(bx, by, bz)];
                    INFO("t " << t << " brick " << bx << "," << by << "," << bz << " bound " << b.posMax << "," << b.negMin);
                    REQUIRE(static_cast<double>(b.posMax) < sc.threshold);
                    REQUIRE(-static_cast<double>(b.negMin) < sc.threshold);
                }
    }
    return sc;
}

// Whether the outer layer of bricks (pure background, apron included) is invisible to
// the structural part for these resolved settings: the brick range test of raycast.cpp
// (MIP: max > window low; MinIP: min < window high; else the transfer function's
// entries around the background, widened by one entry).
bool outerLayerEmpty(const RenderSettings& s, double bg) {
    if (s.mode == kModeActivity) return true;
    if (s.mode == kModeMip) return !(bg > s.windowLo);
    if (s.mode == kModeMinIp) return !(bg < s.windowHi);
    const int idx = shared::tableIndex(shared::windowValue(static_cast<float>(bg), static_cast<float>(s.windowLo), static_cast<float>(s.windowHi)));
    for (int i = std::max(0, idx - 1); i <= std::min(shared::kTfSize - 1, idx + 1); ++i)
        if (s.tf.table[static_cast<size_t>(i)] != 0.0f) return false;
    return true;
}

// Transfer functions with zero-opacity islands.
std::vector<OpacityTf> adversarialTfs() {
    std::vector<OpacityTf> tfs;
    // Two narrow bands (around x = 0.3 and 0.7), zero elsewhere.
    tfs.push_back(piecewiseTf({{0.28, 0.0}, {0.30, 0.6}, {0.32, 0.0}, {0.68, 0.0}, {0.70, 0.9}, {0.72, 0.0}}));
    // Single entries: 77 (the value of some one-voxel features) and 200.
    OpacityTf one;
    one.table.assign(shared::kTfSize, 0.0f);
    one.table[77] = 0.5f;
    one.table[200] = 0.8f;
    one.description = "entries 77 and 200";
    tfs.push_back(one);
    tfs.push_back(gaussianTf(0.5, 0.05, 0.9));
    tfs.push_back(presetTf("translucent"));
    tfs.push_back(presetTf("skin"));
    tfs.push_back(stepTf(0.3));
    return tfs;
}

// The checks every skip/no-skip pair must pass: the same bytes, the same rays and
// non-zero samples (skipping removes only zero-opacity samples), fewer samples
// where the scene has empty space.
Image checkSkipPair(CpuRenderer& r, RenderSettings s, bool expectReduction) {
    s.skip = false;
    const Image off = renderImage(r, s);
    s.skip = true;
    const Image on = renderImage(r, s);
    INFO(describe(s));
    INFO("samples skip " << on.stats.samples << " (zero " << on.stats.zeroOpacitySamples << "), no skip " << off.stats.samples
                         << " (zero " << off.stats.zeroOpacitySamples << "), bricks visible " << on.stats.bricksVisibleFraction);
    REQUIRE(on.rgba.size() == off.rgba.size());
    const bool same = std::memcmp(on.rgba.data(), off.rgba.data(), on.rgba.size()) == 0;
    if (!same) {
        size_t first = 0, count = 0;
        for (size_t i = 0; i < on.rgba.size(); ++i)
            if (on.rgba[i] != off.rgba[i]) {
                if (count++ == 0) first = i;
            }
        const size_t p = first / 4;
        INFO("bytes differing " << count << ", first at pixel (" << p % static_cast<size_t>(s.width) << ", "
                                << p / static_cast<size_t>(s.width) << ") channel " << first % 4 << ": skip "
                                << int(on.rgba[first]) << " vs no skip " << int(off.rgba[first]));
        CHECK(same);
    }
    CHECK(on.stats.rays == off.stats.rays);
    CHECK(on.stats.samples <= off.stats.samples);
    CHECK(off.stats.zeroOpacitySamples <= off.stats.samples);
    CHECK(on.stats.zeroOpacitySamples <= on.stats.samples);
    CHECK(on.stats.samples - on.stats.zeroOpacitySamples == off.stats.samples - off.stats.zeroOpacitySamples);
    CHECK(off.stats.zeroOpacitySamples >= off.stats.samples - on.stats.samples);
    CHECK(off.stats.bricksVisibleFraction == 1.0);
    if (expectReduction && off.stats.rays > 0) {
        CHECK(on.stats.bricksVisibleFraction < 1.0);
        CHECK(on.stats.samples < off.stats.samples);
    }
    return on;
}

// The same skipped frame from a renderer that leaps from every empty cell (`leaper`,
// leap voxels 1) as from the default one, which steps through gaps below 64 voxels
// (every gap of these small volumes): the same bytes and the same samples, since
// either way exactly the samples in empty cells go unclassified. Returns the leaps.
uint64_t checkLeapsChangeNothing(CpuRenderer& leaper, RenderSettings s, const Image& stepped) {
    s.skip = true;
    const Image leapt = renderImage(leaper, s);
    INFO(describe(s));
    CHECK(std::memcmp(leapt.rgba.data(), stepped.rgba.data(), stepped.rgba.size()) == 0);
    CHECK(leapt.stats.samples == stepped.stats.samples);
    CHECK(leapt.stats.zeroOpacitySamples == stepped.stats.zeroOpacitySamples);
    CHECK(stepped.stats.leaps <= leapt.stats.leaps);
    return leapt.stats.leaps;
}

bool anyOpacity(const Image& im) {
    for (size_t i = 3; i < im.rgba.size(); i += 4)
        if (im.rgba[i]) return true;
    return false;
}

}  // namespace

// ---------------------------------------------------------------------------

TEST_CASE("render: constant-density sphere brightness follows the chord length", "[render]") {
    // Value 255 at voxel centres within R = 30 of the grid centre (47.5, 47.5, 47.5), 0
    // outside. No voxel centre lies at exactly R: its squared distance is (a² + b² + c²)/4
    // for odd a, b, c, which is 3 mod 8 over 4, never 3600/4.
    const int64_t n = 96;
    const double R = 30.0, c = 47.5;
    FloatVolume v(centredGrid({n, n, n}));
    for (int64_t k = 0; k < n; ++k)
        for (int64_t j = 0; j < n; ++j)
            for (int64_t i = 0; i < n; ++i) {
                const double dx = dbl(i) - c, dy = dbl(j) - c, dz = dbl(k) - c;
                if (dx * dx + dy * dy + dz * dz <= R * R) v.at(i, j, k) = 255.0f;
            }
    const auto file = writeBcv(test::scratchDir("render_sphere") + "/sphere.bcv", &v, nullptr, {}, 16);
    CpuRenderer r(file);

    const double a0 = 0.05;
    RenderSettings s;
    s.width = s.height = 65;
    s.mode = kModeStructural;
    s.windowLo = 0;
    s.windowHi = 255;
    s.tf = stepTf(a0);
    REQUIRE(s.tf.table[127] == 0.0f);
    REQUIRE(s.tf.table[128] == static_cast<float>(a0));
    REQUIRE(s.tf.table[255] == static_cast<float>(a0));
    s.lut = whiteLut();
    s.useErt = false;
    s.camera.perspective = false;
    // halfH = 32.5 mm over 65 rows: 1 mm pixels, the ray of pixel (32, 32) through the centre.
    const double radius = boundingRadius(v.grid);
    CHECK(radius == Approx(std::sqrt(3.0) * 48.0));
    const double halfH = 32.5;
    s.camera.zoom = radius / halfH;
    const Basis b = orbitBasis(0, 0);
    CHECK(b.right[0] == -1.0);
    CHECK(b.up[2] == 1.0);

    // Tolerances. A sample is opaque (α0, step-corrected to 1 − (1 − α0)^Δt) where the
    // trilinear value rounds to entry >= 128, i.e. value >= 127.5: the half level, crossed
    // midway between the last voxel centre inside and the first outside. (a) Sampling: the
    // N lattice points t0 + kΔt in an opaque interval of length L number L/Δt ± 1, so
    // the composite is A = 1 − (1 − α0)^(NΔt) with NΔt ∈ [L − Δt, L + Δt]. (b) The
    // trilinear edge: along a ray through a column of voxel centres at transverse distance
    // ρ, the inside centres are the half-integers s with |s| <= h = sqrt(R² − ρ²), the last
    // at floor(h − 0.5) + 0.5, so the half-level interval has length
    // L_edge = 2·(floor(h − 0.5) + 1), within 1 voxel of the chord 2h. (c) Output rounding: 0.5.
    // Brightness rises with L, so B(L_lo) − 0.5 <= pixel <= B(L_hi) + 0.5. (Here the lattice
    // starts on the box face y = 95.5 and, at Δt = 1 or 0.5, lands on both half-level
    // crossings, which lie at half-integer y; both count, so N = L/Δt + 1: the upper end.)
    auto checkPixel = [&](const Image& im, int col, int row, double Llo, double Lhi) {
        const uint8_t* p = im.px(col, row);
        const double lo = brightness(a0, Llo) - 0.51, hi = brightness(a0, Lhi) + 0.51;
        INFO("pixel (" << col << ", " << row << ") = " << int(p[0]) << ", expected " << lo << " .. " << hi << " (L " << Llo << " .. "
                       << Lhi << ")");
        CHECK(double(p[0]) >= lo);
        CHECK(double(p[0]) <= hi);
        // White: the colour equals the opacity.
        CHECK(p[1] == p[0]);
        CHECK(p[2] == p[0]);
        CHECK(p[3] == p[0]);
    };

    for (const double dt : {1.0, 0.5}) {
        s.step = dt;
        INFO("step " << dt);
        {
            // The centre pixel: the ray runs between four columns at transverse (±0.5, ±0.5),
            // all with h = sqrt(900 − 0.5) = 29.99, inside centres up to |s| = 29.5, so the half
            // level is crossed at |s| = 30 exactly: L = 60 = 2R.
            s.camera.panX = s.camera.panY = 0;
            const Image im = renderImage(r, s);
            const auto off = pixelOffset(32, 32, 65, 65, halfH);
            CHECK(off[0] == 0.0);
            CHECK(off[1] == 0.0);
            checkPixel(im, 32, 32, 60.0 - dt, 60.0 + dt);
            // The closed form itself, with the sampling tolerance only.
            const double expect = brightness(a0, 60.0);
            const double slope = 255.0 * -std::log(1.0 - a0) * std::pow(1.0 - a0, 60.0 - dt);  // dB/dL at the low end
            CHECK(std::fabs(double(im.px(32, 32)[0]) - expect) <= slope * dt + 0.51);
            // A corner pixel, 45 mm from the centre: outside the sphere, inside the box.
            const uint8_t* corner = im.px(0, 0);
            CHECK(corner[0] == 0);
            CHECK(corner[3] == 0);
            CHECK(im.stats.rays == 65u * 65u);
        }
        {
            // Off-centre pixels, panned half a pixel so that every ray runs along a column of
            // voxel centres (tolerance (b) applies exactly). Pixel (32 + dx, 32 + dy) passes at
            // dx + 0.5 mm along screen right (world −x) and 0.5 − dy along up (world +z).
            s.camera.panX = s.camera.panY = 0.5 / halfH;
            const Image im = renderImage(r, s);
            const std::array<std::array<int, 2>, 6> offsets = {{{0, 0}, {10, 0}, {-15, 12}, {20, -13}, {0, 27}, {-7, -21}}};
            for (const auto& o : offsets) {
                const int col = 32 + o[0], row = 32 + o[1];
                const auto off = pixelOffset(col, row, 65, 65, halfH, s.camera.panX, s.camera.panY);
                CHECK(off[0] == Approx(o[0] + 0.5).margin(1e-9));
                CHECK(off[1] == Approx(0.5 - o[1]).margin(1e-9));
                const Vec3 world = {off[0] * b.right[0] + off[1] * b.up[0], off[0] * b.right[1] + off[1] * b.up[1],
                                    off[0] * b.right[2] + off[1] * b.up[2]};
                const double rho2 = world[0] * world[0] + world[2] * world[2];
                const double h = std::sqrt(R * R - rho2);
                const double chord = 2.0 * h;
                const double edge = 2.0 * (std::floor(h - 0.5) + 1.0);
                INFO("rho " << std::sqrt(rho2) << " chord " << chord << " half-level interval " << edge);
                REQUIRE(std::fabs(edge - chord) < 1.0);
                checkPixel(im, col, row, edge - dt, edge + dt);
                checkPixel(im, col, row, chord - 1.0 - dt, chord + 1.0 + dt);
            }
        }
        {
            // Perspective: the centre pixel's ray is the view axis itself (u = v = 0).
            RenderSettings p = s;
            p.camera.perspective = true;
            p.camera.zoom = 1;
            p.camera.panX = p.camera.panY = 0;
            const Image im = renderImage(r, p);
            checkPixel(im, 32, 32, 60.0 - dt, 60.0 + dt);
        }
    }
}

TEST_CASE("render: slab seen along its normal is uniform with L = thickness", "[render]") {
    // Value 255 for j in 14..33 (20 voxels), 0 elsewhere; azimuth 0 looks along −y, the
    // slab's normal. The half level lies at j = 13.5 and 33.5: L = 20 on every ray.
    const int64_t n = 48;
    FloatVolume v(centredGrid({n, n, n}));
    for (int64_t k = 0; k < n; ++k)
        for (int64_t j = 14; j <= 33; ++j)
            for (int64_t i = 0; i < n; ++i) v.at(i, j, k) = 255.0f;
    const auto file = writeBcv(test::scratchDir("render_slab") + "/slab.bcv", &v, nullptr, {}, 8);
    CpuRenderer r(file);
    const double a0 = 0.05, L = 20.0;
    RenderSettings s;
    s.width = s.height = 64;
    s.mode = kModeStructural;
    s.windowLo = 0;
    s.windowHi = 255;
    s.tf = stepTf(a0);
    s.lut = whiteLut();
    s.useErt = false;
    s.camera.perspective = false;
    const double halfH = boundingRadius(v.grid);  // zoom 1
    for (const double dt : {1.0, 0.5})
        for (const bool skip : {false, true}) {
            s.step = dt;
            s.skip = skip;
            INFO("step " << dt << " skip " << skip);
            const Image im = renderImage(r, s);
            // The box spans ±24 mm across the view; rays within it see the same column (the slab
            // spans x and z, and every ray enters at y = 47.5, so all share one sample lattice).
            const uint8_t* ref = nullptr;
            uint64_t hits = 0, mismatches = 0, missesNonZero = 0;
            for (int row = 0; row < s.height; ++row)
                for (int col = 0; col < s.width; ++col) {
                    const auto off = pixelOffset(col, row, s.width, s.height, halfH);
                    const double m = std::max(std::fabs(off[0]), std::fabs(off[1]));
                    const uint8_t* p = im.px(col, row);
                    if (m < 23.9) {
                        ++hits;
                        if (!ref) ref = p;
                        else if (std::memcmp(ref, p, 4) != 0) ++mismatches;
                    } else if (m > 24.1) {
                        if (p[0] || p[1] || p[2] || p[3]) ++missesNonZero;
                    }
                }
            REQUIRE(ref != nullptr);
            CHECK(mismatches == 0);
            CHECK(missesNonZero == 0);
            CHECK(im.stats.rays == hits);
            const double lo = brightness(a0, L - dt) - 0.51, hi = brightness(a0, L + dt) + 0.51;
            INFO("slab pixel " << int(ref[0]) << ", expected " << lo << " .. " << hi << " (closed form " << brightness(a0, L) << ")");
            CHECK(double(ref[0]) >= lo);
            CHECK(double(ref[0]) <= hi);
            CHECK(ref[1] == ref[0]);
            CHECK(ref[2] == ref[0]);
            CHECK(ref[3] == ref[0]);
            // Bricks j = 0..7 and 40..47 (aprons 0..8, 39..47) hold only zeros: 4 of 6 rows visible.
            if (skip) CHECK(im.stats.bricksVisibleFraction == Approx(4.0 / 6.0));
            else CHECK(im.stats.bricksVisibleFraction == 1.0);
        }
}

TEST_CASE("render: a single functional voxel on an oblique grid projects where the camera puts it", "[render]") {
    // Structural: 48³ zeros (1 mm, centred) giving the brick space and the framing.
    const Grid sg = centredGrid({48, 48, 48});
    const FloatVolume sv(sg, 0.0f);
    // Functional: rotated 25°, anisotropic (2.5, 3, 3.5 mm), the i axis flipped.
    const Grid fg = obliqueGrid({12, 10, 9}, rotation({1.0, 2.0, 0.5}, 25.0), {-2.5, 3.0, 3.5}, {1.5, -2.0, 2.5});
    const std::array<int64_t, 3> vox = {3, 6, 5};
    std::vector<std::vector<float>> steps(1, std::vector<float>(fg.voxelCount(), 0.0f));
    steps[0][fg.index(vox[0], vox[1], vox[2])] = 10.0f;
    const auto file = writeBcv(test::scratchDir("render_voxel") + "/voxel.bcv", &sv, &fg, steps, 8);
    CpuRenderer r(file);
    const Vec3 P = transformPoint(fg.indexToWorld, {dbl(vox[0]), dbl(vox[1]), dbl(vox[2])});
    for (const double c : P) REQUIRE(std::fabs(c) < 20.0);  // well inside the structural box
    const Vec3 centre = {0, 0, 0};

    RenderSettings s;
    s.width = s.height = 64;
    s.mode = kModeActivity;
    s.thresholdPos = s.thresholdNeg = 5.0;  // above threshold where the trilinear tent is >= 0.5
    s.step = 0.25;
    s.camera.perspective = false;
    s.camera.zoom = 2.0;
    const double halfH = boundingRadius(sg) / s.camera.zoom;
    struct View {
        double az, el;
        Basis basis;  // the documented screen axes
    };
    // Azimuth 0: right = −x, up = +z. Azimuth 90 (the viewer at the subject's right, +x,
    // looking toward −x): right = +y, up = +z. Elevation 90 (above, looking down; the
    // orbit from azimuth 0 tips up toward −y): right = −x, up = −y. The renderer clamps
    // elevation to 89.9°, which moves P's projection by |P|·sin 0.1° < 0.05 px here.
    const std::array<View, 3> views = {{{0, 0, {{-1, 0, 0}, {0, 0, 1}}}, {90, 0, {{0, 1, 0}, {0, 0, 1}}}, {0, 90, {{-1, 0, 0}, {0, -1, 0}}}}};
    for (const View& view : views) {
        // The basis the orbit formulas give agrees with the documented one.
        const Basis ob = orbitBasis(view.az, view.el);
        for (int a = 0; a < 3; ++a) {
            CHECK(ob.right[a] == Approx(view.basis.right[a]).margin(1e-12));
            CHECK(ob.up[a] == Approx(view.basis.up[a]).margin(1e-12));
        }
        s.camera.azimuthDeg = view.az;
        s.camera.elevationDeg = view.el;
        const Image im = renderImage(r, s);
        const auto expect = projectOrtho(P, centre, view.basis, halfH, s.width, s.height);
        // The brightest pixel (by opacity, which does not depend on the sample order); a
        // plateau counts as its centroid. And the opacity-weighted centroid: the tent is
        // point-symmetric about the voxel, so its projection is symmetric about P's.
        int best = 0;
        for (size_t i = 3; i < im.rgba.size(); i += 4) best = std::max(best, int(im.rgba[i]));
        double bx = 0, by = 0, nb = 0, wx = 0, wy = 0, wsum = 0;
        for (int row = 0; row < s.height; ++row)
            for (int col = 0; col < s.width; ++col) {
                const int a = im.px(col, row)[3];
                if (a == best) {
                    bx += col;
                    by += row;
                    nb += 1;
                }
                wx += a * col;
                wy += a * row;
                wsum += a;
            }
        INFO("azimuth " << view.az << " elevation " << view.el << ": voxel at world (" << P[0] << ", " << P[1] << ", " << P[2]
                        << ") expected at pixel (" << expect[0] << ", " << expect[1] << ")");
        REQUIRE(best > 0);
        bx /= nb;
        by /= nb;
        INFO("brightest " << best << " at (" << bx << ", " << by << ") over " << nb << " pixels; centroid (" << wx / wsum << ", "
                          << wy / wsum << ")");
        CHECK(std::hypot(bx - expect[0], by - expect[1]) <= 1.5);
        CHECK(std::hypot(wx / wsum - expect[0], wy / wsum - expect[1]) <= 0.5);
    }
}

TEST_CASE("render: brick skipping changes no byte on adversarial scenes", "[render]") {
    const std::string dir = test::scratchDir("render_skip");
    // A: 48³ (brick corners at the centre, 1 mm pixels put rays on brick faces); B: 45×38×41
    // (partial last bricks) with a bright background.
    struct Named {
        const char* name;
        SkipScene scene;
    };
    std::vector<Named> scenes;
    scenes.push_back({"A", makeSkipScene(dir + "/a.bcv", {48, 48, 48}, false)});
    scenes.push_back({"B", makeSkipScene(dir + "/b.bcv", {45, 38, 41}, true)});
    const std::vector<OpacityTf> tfs = adversarialTfs();
    std::mt19937 rng(20240611u);
    std::uniform_real_distribution<double> U(0.0, 1.0);
    int cases = 0, reductions = 0, leapingCases = 0;
    for (const Named& named : scenes) {
        const SkipScene& sc = named.scene;
        CpuRenderer r(sc.file), leaper(sc.file);
        leaper.setLeapVoxels(1);
        const double radius = boundingRadius(sc.file->brickSpace());
        std::vector<Camera> cams;
        std::vector<std::array<int, 2>> sizes;
        auto fixed = [&](double az, double el, bool persp, double zoom) {
            Camera c;
            c.azimuthDeg = az;
            c.elevationDeg = el;
            c.perspective = persp;
            c.zoom = zoom;
            cams.push_back(c);
            sizes.push_back({49, 49});
        };
        const double mm = radius / 24.5;  // zoom for 1 mm pixels over 49 rows (the box's faces on pixel rays in A)
        fixed(0, 0, false, mm);
        fixed(90, 0, false, mm);
        fixed(0, 90, false, mm);
        fixed(45, kDiagonalElevation, false, 1.0);  // rays along the cube diagonal, the centre ray through brick corners
        fixed(45, kDiagonalElevation, true, 1.0);
        fixed(-135, -kDiagonalElevation, false, 1.3);
        fixed(135, kDiagonalElevation, true, 1.7);
        for (int k = 0; k < 6; ++k) {
            Camera c;
            c.azimuthDeg = 360.0 * U(rng);
            c.elevationDeg = -85.0 + 170.0 * U(rng);
            c.zoom = 0.7 + 1.3 * U(rng);
            c.panX = -0.4 + 0.8 * U(rng);
            c.panY = -0.4 + 0.8 * U(rng);
            c.perspective = U(rng) < 0.5;
            c.fovDeg = 15.0 + 45.0 * U(rng);
            cams.push_back(c);
            sizes.push_back({48, 40});
        }
        for (size_t v = 0; v < cams.size(); ++v)
            for (int mode = kModeCombined; mode <= kModeMinIp; ++mode)
                for (int blend = 0; blend < 2; ++blend) {
                    const int c = cases++;
                    RenderSettings s;
                    s.width = sizes[v][0];
                    s.height = sizes[v][1];
                    s.camera = cams[v];
                    s.mode = mode;
                    s.blend = blend;
                    s.tf = tfs[static_cast<size_t>(c * 7 + static_cast<int>(v)) % tfs.size()];
                    s.step = (c / 3) % 2 ? 1.3 : 0.7;
                    s.useErt = (c / 2) % 2 == 0;
                    s.ert = c % 3 == 0 ? 0.99 : (c % 3 == 1 ? 0.9 : 0.6);
                    if (c % 7 == 0) {
                        s.windowLo = 30;
                        s.windowHi = 220;
                    } else {
                        s.windowLo = 0;
                        s.windowHi = 255;
                    }
                    if (c % 5 == 3) s.lut = builtinLut("nih");
                    s.thresholdPos = s.thresholdNeg = sc.threshold;
                    s.time = static_cast<int64_t>(rng() % static_cast<uint32_t>(sc.steps));
                    const int clipKind = (c / 5) % 4;
                    for (int p = 0; p < clipKind && p < 2; ++p) {
                        ClipPlane cp;
                        cp.normal = {U(rng) - 0.5, U(rng) - 0.5, U(rng) - 0.5};
                        cp.offset = -6.0 + 12.0 * U(rng);
                        s.clips.push_back(cp);
                    }
                    if (clipKind == 3) s.clips.push_back({{1, 1, 1}, 20.0});  // cuts one corner off
                    const RenderSettings resolvedSettings = r.resolved(s);
                    const bool expect = outerLayerEmpty(resolvedSettings, sc.background);
                    reductions += expect;
                    INFO("scene " << named.name << " case " << c);
                    const uint64_t leaps = checkLeapsChangeNothing(leaper, s, checkSkipPair(r, s, expect));
                    leapingCases += leaps > 0;
                }
    }
    // The matrix covered both kinds of case, and leaps in most of those that skip.
    CHECK(reductions > cases / 3);
    CHECK(reductions < cases);
    CHECK(leapingCases > reductions / 2);
}

TEST_CASE("render: brick skipping with the step's extremes and ERT on every mode", "[render]") {
    // The same scene A, the grazing diagonal view, each mode and blend at steps 0.7 and 1.3
    // with ERT on and off, the just-above-threshold time step: the full cross product.
    const SkipScene sc = makeSkipScene(test::scratchDir("render_skip_grid") + "/a.bcv", {48, 48, 48}, false);
    CpuRenderer r(sc.file), leaper(sc.file);
    leaper.setLeapVoxels(1);
    const std::vector<OpacityTf> tfs = adversarialTfs();
    for (const bool persp : {false, true})
        for (int mode = kModeCombined; mode <= kModeMinIp; ++mode)
            for (int blend = 0; blend < 2; ++blend)
                for (const double step : {0.7, 1.3})
                    for (const bool ert : {false, true}) {
                        RenderSettings s;
                        s.width = s.height = 33;
                        s.camera.azimuthDeg = 45;
                        s.camera.elevationDeg = kDiagonalElevation;
                        s.camera.perspective = persp;
                        s.mode = mode;
                        s.blend = blend;
                        s.step = step;
                        s.useErt = ert;
                        s.windowLo = 0;
                        s.windowHi = 255;
                        s.thresholdPos = s.thresholdNeg = sc.threshold;
                        s.time = 1;
                        s.tf = tfs[static_cast<size_t>(mode + 2 * blend) % tfs.size()];
                        const Image im = checkSkipPair(r, s, outerLayerEmpty(r.resolved(s), sc.background));
                        checkLeapsChangeNothing(leaper, s, im);
                        // Time step 1's only activity above threshold is the block at threshold·1.0001:
                        // it must show.
                        if (mode == kModeActivity) CHECK(anyOpacity(im));
                    }
}

TEST_CASE("render: early ray termination differs from none by at most the residual", "[render]") {
    // After termination at accumulated opacity A >= ert, each later sample adds
    // (1 − A_k)·colour_k to a channel, and colour_k <= alpha_k in both blends (additive:
    // min(1, sa·sc + aa·ac) <= min(1, sa + aa); over anatomy: alpha·ac). So the rest of
    // the ray adds at most Σ(1 − A_k)·alpha_k = A_final − A <= 1 − A <= 1 − ert to every
    // channel and to alpha; clamping is 1-Lipschitz and rounding adds at most 1:
    // |on − off| <= 255·(1 − ert) + 1.
    const SkipScene sc = makeSkipScene(test::scratchDir("render_ert") + "/a.bcv", {48, 48, 48}, false);
    CpuRenderer r(sc.file);
    const std::vector<OpacityTf> tfs = adversarialTfs();
    std::mt19937 rng(77u);
    std::uniform_real_distribution<double> U(0.0, 1.0);
    int maxDiffAtHalf = 0;
    for (const double ert : {0.5, 0.8, 0.95, 0.99})
        for (const int mode : {kModeCombined, kModeStructural, kModeActivity})
            for (int blend = 0; blend < 2; ++blend)
                for (const size_t tfi : {size_t(0), size_t(3), size_t(4)}) {
                    RenderSettings s;
                    s.width = s.height = 40;
                    s.mode = mode;
                    s.blend = blend;
                    s.tf = tfs[tfi];
                    s.lut = builtinLut(blend ? "nih" : "gray");
                    s.step = 0.5 + U(rng);
                    s.ert = ert;
                    s.windowLo = 0;
                    s.windowHi = 255;
                    s.thresholdPos = s.thresholdNeg = sc.threshold;
                    s.time = 0;
                    s.camera.azimuthDeg = 360.0 * U(rng);
                    s.camera.elevationDeg = -60.0 + 120.0 * U(rng);
                    s.camera.perspective = U(rng) < 0.5;
                    s.useErt = false;
                    const Image off = renderImage(r, s);
                    s.useErt = true;
                    const Image on = renderImage(r, s);
                    INFO(describe(s));
                    const double bound = 255.0 * (1.0 - ert) + 1.0;
                    int worst = 0;
                    for (size_t i = 0; i < on.rgba.size(); ++i) worst = std::max(worst, std::abs(int(on.rgba[i]) - int(off.rgba[i])));
                    INFO("largest channel difference " << worst << ", bound " << bound);
                    CHECK(double(worst) <= bound);
                    CHECK(on.stats.samples <= off.stats.samples);
                    if (ert == 0.5) maxDiffAtHalf = std::max(maxDiffAtHalf, worst);
                    // The skin preset is opaque (0.9 per voxel): ERT must cut samples.
                    if (tfi == 4 && mode != kModeActivity) CHECK(on.stats.samples < off.stats.samples);
                }
    // Not vacuous: at ert 0.5 termination visibly changes some pixel.
    CHECK(maxDiffAtHalf > 10);
}

TEST_CASE("render: statistics count zero-opacity samples", "[render]") {
    SECTION("slab: closed-form counts per ray") {
        // The slab of the uniform-image test: every ray shares one lattice, crossing the 48-voxel
        // box in 48/Δt samples (+1 when float rounding keeps the exit point), of which the
        // N inside the half-level interval [13.5, 33.5] are opaque: NΔt ∈ [20 − Δt, 20 + Δt],
        // and the pixel is exactly 255·(1 − (1 − α0)^(NΔt)) rounded.
        const int64_t n = 48;
        FloatVolume v(centredGrid({n, n, n}));
        for (int64_t k = 0; k < n; ++k)
            for (int64_t j = 14; j <= 33; ++j)
                for (int64_t i = 0; i < n; ++i) v.at(i, j, k) = 255.0f;
        const auto file = writeBcv(test::scratchDir("render_stats_slab") + "/slab.bcv", &v, nullptr, {}, 8);
        CpuRenderer r(file);
        const double a0 = 0.05;
        RenderSettings s;
        s.width = s.height = 48;
        s.mode = kModeStructural;
        s.windowLo = 0;
        s.windowHi = 255;
        s.tf = stepTf(a0);
        s.lut = whiteLut();
        s.useErt = false;
        s.camera.perspective = false;
        for (const double dt : {1.0, 0.5}) {
            s.step = dt;
            s.skip = false;
            const Image off = renderImage(r, s);
            s.skip = true;
            const Image on = renderImage(r, s);
            INFO("step " << dt << ": rays " << off.stats.rays << " samples " << off.stats.samples << " zero " << off.stats.zeroOpacitySamples
                         << "; skip samples " << on.stats.samples << " zero " << on.stats.zeroOpacitySamples);
            const uint64_t rays = off.stats.rays;
            REQUIRE(rays > 0);
            CHECK(on.stats.rays == rays);
            REQUIRE(off.stats.samples % rays == 0);
            const uint64_t perRay = off.stats.samples / rays;
            const uint64_t lattice = static_cast<uint64_t>(std::lround(48.0 / dt));
            CHECK((perRay == lattice || perRay == lattice + 1));
            const uint64_t opaque = off.stats.samples - off.stats.zeroOpacitySamples;
            REQUIRE(opaque % rays == 0);
            const double N = static_cast<double>(opaque / rays);
            CHECK(N * dt >= 20.0 - dt);
            CHECK(N * dt <= 20.0 + dt);
            // Skipping drops the zero skip cells (2 voxels, cell c spanning [2c, 2c + 2) and reading
            // voxels 2c..2c + 2) below 12 and from 34 only (cell 6 reaches row 14): the opaque count
            // is unchanged, and the visible rows [12, 34) hold 22/Δt ± 1 samples per ray.
            CHECK(on.stats.samples - on.stats.zeroOpacitySamples == opaque);
            REQUIRE(on.stats.samples % rays == 0);
            const double perRaySkip = static_cast<double>(on.stats.samples / rays);
            CHECK(std::fabs(perRaySkip - 22.0 / dt) <= 1.0);
            CHECK(off.stats.zeroOpacitySamples >= off.stats.samples - on.stats.samples);
            CHECK(off.stats.zeroOpacitySamples - on.stats.zeroOpacitySamples == off.stats.samples - on.stats.samples);
            // The image agrees with the counted opaque samples.
            const double expect = brightness(a0, N * dt);
            for (size_t i = 0; i < off.rgba.size(); i += 4) {
                if (off.rgba[i + 3] == 0) continue;
                if (std::fabs(double(off.rgba[i]) - expect) > 1.0) {
                    INFO("pixel " << i / 4 << " = " << int(off.rgba[i]) << ", expected " << expect);
                    CHECK(false);
                    break;
                }
            }
        }
    }
    SECTION("adversarial scene: skipping removes only zero-opacity samples") {
        const SkipScene sc = makeSkipScene(test::scratchDir("render_stats_skip") + "/a.bcv", {48, 48, 48}, false);
        CpuRenderer r(sc.file);
        const std::vector<OpacityTf> tfs = adversarialTfs();
        for (size_t t = 0; t < tfs.size(); ++t)
            for (const int mode : {kModeCombined, kModeStructural, kModeActivity, kModeMip}) {
                RenderSettings s;
                s.width = s.height = 40;
                s.mode = mode;
                s.tf = tfs[t];
                s.windowLo = 0;
                s.windowHi = 255;
                s.thresholdPos = s.thresholdNeg = sc.threshold;
                s.useErt = false;
                s.camera.azimuthDeg = 30.0 + 40.0 * static_cast<double>(t);
                s.camera.elevationDeg = 20.0;
                s.skip = false;
                const Image off = renderImage(r, s);
                s.skip = true;
                const Image on = renderImage(r, s);
                INFO(describe(s));
                INFO("samples " << off.stats.samples << " zero " << off.stats.zeroOpacitySamples << "; skip " << on.stats.samples << " zero "
                                << on.stats.zeroOpacitySamples);
                CHECK(off.stats.zeroOpacitySamples <= off.stats.samples);
                CHECK(on.stats.samples < off.stats.samples);
                CHECK(off.stats.zeroOpacitySamples >= off.stats.samples - on.stats.samples);
                CHECK(off.stats.samples - off.stats.zeroOpacitySamples == on.stats.samples - on.stats.zeroOpacitySamples);
                // Without ERT or skipping every ray that hits the box samples it at least once.
                CHECK(off.stats.samples >= off.stats.rays);
                CHECK(std::memcmp(on.rgba.data(), off.rgba.data(), on.rgba.size()) == 0);
            }
    }
}

TEST_CASE("render: bad settings throw naming the field", "[render]") {
    const SkipScene sc = makeSkipScene(test::scratchDir("render_errors") + "/a.bcv", {48, 48, 48}, false);
    CpuRenderer r(sc.file);
    RenderSettings good;
    good.width = good.height = 8;
    // Defaults resolve against the file: the structural value range as the window, the
    // translucent preset, gray/warm/cool, threshold 1 (no default in the metadata).
    const RenderSettings res = r.resolved(good);
    CHECK(res.windowLo == 0.0);
    CHECK(res.windowHi == 255.0);
    CHECK(res.tf.table.size() == size_t(shared::kTfSize));
    CHECK(res.lut.name == "gray");
    CHECK(res.posLut.name == "warm");
    CHECK(res.negLut.name == "cool");
    CHECK(res.thresholdPos == 1.0);
    CHECK(res.thresholdNeg == 1.0);
    std::vector<uint8_t> buf(8 * 8 * 4);
    CHECK_NOTHROW(r.render(good, buf.data()));

    struct Bad {
        std::string field;
        RenderSettings s;
    };
    std::vector<Bad> bad;
    auto add = [&](const std::string& field, auto edit) {
        RenderSettings s = good;
        edit(s);
        bad.push_back({field, s});
    };
    add("RenderSettings::width = 0", [](RenderSettings& s) { s.width = 0; });
    add("RenderSettings::height = 0", [](RenderSettings& s) { s.height = 0; });
    add("RenderSettings::width = 16385", [](RenderSettings& s) { s.width = 16385; });
    add("RenderSettings::step = 0", [](RenderSettings& s) { s.step = 0; });
    add("RenderSettings::step = -1", [](RenderSettings& s) { s.step = -1; });
    add("RenderSettings::step = 17", [](RenderSettings& s) { s.step = 17; });
    add("RenderSettings::step = nan", [](RenderSettings& s) { s.step = std::nan(""); });
    add("RenderSettings::ert = 1.5", [](RenderSettings& s) { s.ert = 1.5; });
    add("RenderSettings::ert = 0", [](RenderSettings& s) { s.ert = 0; });
    add("RenderSettings::windowLo/windowHi = 5,5", [](RenderSettings& s) {
        s.windowLo = 5;
        s.windowHi = 5;
    });
    add("RenderSettings::windowLo/windowHi = 200,100", [](RenderSettings& s) {
        s.windowLo = 200;
        s.windowHi = 100;
    });
    add("RenderSettings::time = " + std::to_string(sc.steps), [&](RenderSettings& s) { s.time = sc.steps; });
    add("RenderSettings::time = -1", [](RenderSettings& s) { s.time = -1; });
    add("RenderSettings::mode = 5", [](RenderSettings& s) { s.mode = 5; });
    add("RenderSettings::thresholdPos/thresholdNeg = 0,0", [](RenderSettings& s) { s.thresholdPos = 0; });
    for (const Bad& b : bad) {
        INFO(b.field << ": " << describe(b.s));
        CHECK_THROWS_AS(r.resolved(b.s), SettingsError);
        CHECK_THROWS_WITH(r.resolved(b.s), Catch::Contains(b.field));
        CHECK_THROWS_WITH(r.render(b.s, buf.data()), Catch::Contains(b.field));
    }
}

// The packed .bcv format: the bytes of a written file walked field by field at
// the offsets drawn in bcv_layout.h (read as little-endian bytes, not through
// the structs); round trips of synthetic volumes over odd grids, several brick
// sizes and oblique, flipped, anisotropic affines, for every activity dtype and
// codec; metadata contents; per-step sections verified one at a time;
// streaming a long run; and byte-identical output for identical input.
#include <catch2/catch.hpp>

#include <zlib.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "boldcast/affine.h"
#include "boldcast/bcv.h"
#include "boldcast/bcv_layout.h"
#include "boldcast/bricks.h"
#include "boldcast/error.h"
#include "boldcast/json.h"
#include "boldcast/volume.h"
#include "test_paths.h"

namespace {

using namespace boldcast;
namespace fs = std::filesystem;
using Bytes = std::vector<uint8_t>;
using Dims = std::array<int64_t, 3>;

// ---------------------------------------------------------------- bytes

Bytes readFileBytes(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    REQUIRE(in.good());
    return Bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void writeFileBytes(const std::string& path, const Bytes& bytes) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    REQUIRE(out.good());
}

// Little-endian fields at raw byte offsets.
uint64_t le(const Bytes& b, uint64_t off, unsigned n) {
    REQUIRE(off + n <= b.size());
    uint64_t v = 0;
    for (unsigned i = n; i-- > 0;) v = (v << 8) | b[off + i];
    return v;
}
uint16_t u16(const Bytes& b, uint64_t off) { return static_cast<uint16_t>(le(b, off, 2)); }
uint32_t u32(const Bytes& b, uint64_t off) { return static_cast<uint32_t>(le(b, off, 4)); }
uint64_t u64(const Bytes& b, uint64_t off) { return le(b, off, 8); }
float f32(const Bytes& b, uint64_t off) {
    const uint32_t u = u32(b, off);
    float f;
    std::memcpy(&f, &u, 4);
    return f;
}
double f64(const Bytes& b, uint64_t off) {
    const uint64_t u = u64(b, off);
    double d;
    std::memcpy(&d, &u, 8);
    return d;
}
uint32_t crcOf(const Bytes& b, uint64_t off, uint64_t n) {
    REQUIRE(off + n <= b.size());
    return static_cast<uint32_t>(crc32_z(0L, b.data() + off, static_cast<z_size_t>(n)));
}
bool allZero(const Bytes& b, uint64_t from, uint64_t to) {
    REQUIRE(to <= b.size());
    for (uint64_t i = from; i < to; ++i)
        if (b[i] != 0) return false;
    return true;
}
uint64_t roundUp(uint64_t v, uint64_t a) { return (v + a - 1) / a * a; }

// A section table entry read by raw offset.
struct RawEntry {
    uint32_t kind = 0, index = 0;
    uint64_t offset = 0, size = 0, rawSize = 0;
    uint32_t codec = 0, crc = 0;
};

std::vector<RawEntry> rawEntries(const Bytes& b) {
    const uint64_t table = u64(b, 24);
    const uint32_t n = u32(b, 32);
    std::vector<RawEntry> out;
    for (uint32_t i = 0; i < n; ++i) {
        const uint64_t e = table + 64 * uint64_t(i);
        RawEntry r;
        r.kind = u32(b, e + 0);
        r.index = u32(b, e + 4);
        r.offset = u64(b, e + 8);
        r.size = u64(b, e + 16);
        r.rawSize = u64(b, e + 24);
        r.codec = u32(b, e + 32);
        r.crc = u32(b, e + 36);
        out.push_back(r);
    }
    return out;
}

template <class F>
std::string errorOf(F&& f) {
    try {
        f();
    } catch (const Error& e) {
        return e.what();
    }
    return {};
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

// ---------------------------------------------------------------- synthetic inputs

double dbl(int64_t v) { return static_cast<double>(v); }

// Rotation by `angle` about `axis`, times diag(voxel) (negative entries flip), with
// the grid's centre voxel placed at `centre`.
Mat4 obliqueAffine(Vec3 axis, double angle, Vec3 voxel, const Dims& dims, Vec3 centre) {
    const double n = std::sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
    const Vec3 u = {axis[0] / n, axis[1] / n, axis[2] / n};
    const double c = std::cos(angle), s = std::sin(angle);
    const double K[3][3] = {{0, -u[2], u[1]}, {u[2], 0, -u[0]}, {-u[1], u[0], 0}};
    Mat4 m = identity4();
    for (int r = 0; r < 3; ++r)
        for (int q = 0; q < 3; ++q) m[r][q] = ((r == q ? c : 0.0) + (1 - c) * u[r] * u[q] + s * K[r][q]) * voxel[q];
    for (int r = 0; r < 3; ++r) {
        double t = centre[r];
        for (int q = 0; q < 3; ++q) t -= m[r][q] * (dbl(dims[q]) - 1) / 2;
        m[r][3] = t;
    }
    return m;
}

Grid structGrid(const Dims& d) {
    Grid g;
    g.dims = d;
    g.indexToWorld = obliqueAffine({1, 2, 3}, 0.7, {-0.9, 1.1, 1.4}, d, {2, -10, 15});
    return g;
}

Grid funcGrid(const Dims& d) {
    Grid g;
    g.dims = d;
    g.indexToWorld = obliqueAffine({-2, 1, 0.5}, 0.4, {2.5, -3.0, 3.5}, d, {3, -9.5, 14});
    return g;
}

FloatVolume makeStructural(const Grid& g, bool integers, uint32_t seed) {
    std::mt19937 rng(seed);
    std::normal_distribution<double> noise(0.0, 1.0);
    FloatVolume v(g);
    for (int64_t k = 0; k < g.dims[2]; ++k)
        for (int64_t j = 0; j < g.dims[1]; ++j)
            for (int64_t i = 0; i < g.dims[0]; ++i) {
                const double s = std::sin(0.37 * dbl(i) + 0.11 * dbl(j)) * std::cos(0.23 * dbl(k) + 0.05 * dbl(i));
                v.at(i, j, k) = integers ? static_cast<float>(std::clamp(std::floor(128 + 100 * s + 15 * noise(rng)), 0.0, 255.0))
                                         : static_cast<float>(400 + 300 * s + 25 * noise(rng));
            }
    v.voxels.front() = integers ? 0.0f : -12.25f;
    v.voxels.back() = integers ? 255.0f : 1234.5f;
    return v;
}

// Step t: 1 is all zero, 2 is all ≤ 0, 3 all ≥ 0, the rest mixed; about a third zeros.
std::vector<float> makeStep(const Grid& g, int64_t t, uint32_t seed) {
    std::mt19937 rng(seed * 1000u + static_cast<uint32_t>(t));
    std::uniform_real_distribution<double> u(0.0, 1.0);
    std::normal_distribution<double> n(0.0, 1.0);
    std::vector<float> a(g.voxelCount(), 0.0f);
    if (t == 1) return a;
    for (auto& x : a) {
        if (u(rng) < 0.35) continue;
        double v = 3.0 * n(rng) + 0.5;
        if (t == 2) v = -std::fabs(v);
        if (t == 3) v = std::fabs(v);
        x = static_cast<float>(v);
    }
    return a;
}

struct Case {
    bool structural = true, functional = true;
    Grid sgrid = structGrid({7, 5, 3}), fgrid = funcGrid({5, 4, 3});
    bool structIntegers = true;
    int64_t steps = 4;
    double tr = 2.0;
    BcvWriteOptions options;
    Json extra = Json::object();
    uint32_t seed = 1;
};

struct Written {
    FloatVolume structural;
    std::vector<std::vector<float>> steps;
    std::vector<double> times;
};

Written writeCase(const std::string& path, const Case& c) {
    Written w;
    BcvWriter writer(path, c.options);
    if (c.structural) {
        w.structural = makeStructural(c.sgrid, c.structIntegers, c.seed);
        writer.setStructural(w.structural);
    }
    if (c.functional) {
        writer.beginActivity(c.fgrid, c.steps, c.tr);
        for (int64_t t = 0; t < c.steps; ++t) {
            w.steps.push_back(makeStep(c.fgrid, t, c.seed));
            w.times.push_back(dbl(t) * c.tr + 0.25);
            writer.addStep(w.steps.back().data(), w.times.back());
        }
    }
    writer.finish(c.extra);
    return w;
}

void checkGridJson(const Json& j, const Grid& g) {
    REQUIRE(j.isObject());
    const Json& d = j["dims"];
    REQUIRE(d.size() == 3);
    for (size_t a = 0; a < 3; ++a) CHECK(d[a].asInt() == g.dims[a]);
    const Json& rows = j["affine"];
    REQUIRE(rows.size() == 4);
    for (size_t r = 0; r < 4; ++r) {
        REQUIRE(rows[r].size() == 4);
        for (size_t c = 0; c < 4; ++c) CHECK(rows[r][c].asNumber() == g.indexToWorld[r][c]);  // exact
    }
}

size_t countKind(const BcvFile& f, bcv::SectionKind k) {
    size_t n = 0;
    for (const auto& e : f.sections()) n += e.kind == static_cast<uint32_t>(k);
    return n;
}

// Everything a reader can check against the inputs.
void checkFile(const std::string& path, const Case& c, const Written& w) {
    INFO("file " << path);
    std::shared_ptr<const BcvFile> fp;
    REQUIRE_NOTHROW(fp = BcvFile::open(path));
    const BcvFile& f = *fp;
    REQUIRE_NOTHROW(f.verifyChecksums());
    REQUIRE_NOTHROW(verifyBcvInvariants(f));
    CHECK(f.major() == 1);
    CHECK(f.minor() == 0);
    CHECK(f.fileSize() == fs::file_size(path));
    const Json& m = f.metadata();
    CHECK(m["format"].asString() == "bcv");
    CHECK(m["version"].asString() == "1.0");
    CHECK(countKind(f, bcv::SectionKind::Metadata) == 1);

    // Bricks lie over the structural grid when there is one.
    const Grid& space = c.structural ? c.sgrid : c.fgrid;
    CHECK(f.brickSpace() == space);
    CHECK(f.bricks().volumeDims == space.dims);
    CHECK(f.bricks().brickSize == c.options.brickSize);
    for (int a = 0; a < 3; ++a) CHECK(f.bricks().bricks[a] == (space.dims[a] + c.options.brickSize - 1) / c.options.brickSize);
    const Json& mb = m["bricks"];
    CHECK(mb["grid"].asString() == (c.structural ? "structural" : "functional"));
    CHECK(mb["brick_size"].asInt() == c.options.brickSize);
    CHECK(static_cast<uint64_t>(mb["count"].asInt()) == f.bricks().count());
    for (size_t a = 0; a < 3; ++a) CHECK(mb["dims"][a].asInt() == f.bricks().bricks[a]);

    if (c.structural) {
        REQUIRE(f.hasStructural());
        CHECK(f.structuralGrid() == c.sgrid);
        checkGridJson(m["structural"], c.sgrid);
        CHECK(countKind(f, bcv::SectionKind::Structural) == 1);
        CHECK(countKind(f, bcv::SectionKind::StructOctree) == 1);
        const FloatVolume out = f.structuralVolume();
        CHECK(out.grid == c.sgrid);
        REQUIRE(out.voxels.size() == w.structural.voxels.size());
        const auto [mnIt, mxIt] = std::minmax_element(w.structural.voxels.begin(), w.structural.voxels.end());
        const Json& range = m["structural"]["value_range"];
        CHECK(range[0].asNumber() == static_cast<double>(*mnIt));
        CHECK(range[1].asNumber() == static_cast<double>(*mxIt));
        CHECK(m["structural"]["scale"].asNumber() == f.structuralScale());
        CHECK(m["structural"]["offset"].asNumber() == f.structuralOffset());
        if (c.structIntegers) {
            CHECK(f.structuralType() == BcvStructuralType::UInt8);
            CHECK(m["structural"]["dtype"].asString() == "uint8");
            CHECK(f.structuralScale() == 1.0);
            CHECK(f.structuralOffset() == 0.0);
            const uint8_t* raw = f.structuralVoxels();
            size_t bad = 0;
            for (size_t i = 0; i < out.voxels.size(); ++i)
                bad += out.voxels[i] != w.structural.voxels[i] || raw[i] != static_cast<uint8_t>(w.structural.voxels[i]);
            CHECK(bad == 0);
        } else {
            CHECK(f.structuralType() == BcvStructuralType::UInt16);
            CHECK(m["structural"]["dtype"].asString() == "uint16");
            const double scale = f.structuralScale();
            CHECK(scale > 0);
            size_t bad = 0;
            double worst = 0;
            for (size_t i = 0; i < out.voxels.size(); ++i) {
                const double in = w.structural.voxels[i];
                const double err = std::fabs(static_cast<double>(out.voxels[i]) - in);
                worst = std::max(worst, err);
                bad += err > 0.5 * scale * (1 + 1e-6) + 1.2e-7 * std::fabs(in);
            }
            INFO("worst structural error " << worst << ", scale " << scale);
            CHECK(bad == 0);
        }
        const MinMaxOctree& tree = f.structuralOctree();
        REQUIRE(!tree.levels.empty());
        CHECK(tree.dims.back() == Dims{1, 1, 1});
        CHECK(m["bricks"]["octree_levels"].asInt() == static_cast<int64_t>(tree.levels.size()));
        const auto level0 = f.structuralType() == BcvStructuralType::UInt8
                                ? brickMinMax(f.structuralVoxels(), f.bricks())
                                : brickMinMax(reinterpret_cast<const uint16_t*>(f.structuralVoxels()), f.bricks());
        REQUIRE(level0.size() == tree.levels[0].size());
        for (size_t b = 0; b < level0.size(); ++b) {
            CHECK(tree.levels[0][b].min == level0[b].min);
            CHECK(tree.levels[0][b].max == level0[b].max);
        }
    } else {
        CHECK_FALSE(f.hasStructural());
        CHECK(m.find("structural") == nullptr);
        CHECK(countKind(f, bcv::SectionKind::Structural) == 0);
        CHECK(countKind(f, bcv::SectionKind::StructOctree) == 0);
        CHECK_THROWS_AS(f.structuralVoxels(), Error);
        CHECK_THROWS_AS(f.structuralOctree(), Error);
    }

    if (c.functional) {
        const bool wide = c.options.activityType == BcvActivityType::Int16;
        const double qmax = wide ? 32767.0 : 127.0;
        CHECK(f.functionalGrid() == c.fgrid);
        CHECK(f.timesteps() == c.steps);
        CHECK(f.trSeconds() == c.tr);
        CHECK(f.activityType() == c.options.activityType);
        CHECK(f.activityCodec() == c.options.codec);
        const Json& mf = m["functional"];
        checkGridJson(mf, c.fgrid);
        CHECK(mf["timesteps"].asInt() == c.steps);
        CHECK(mf["tr_seconds"].asNumber() == c.tr);
        CHECK(m["activity"]["dtype"].asString() == (wide ? "int16" : "int8"));
        CHECK(m["activity"]["codec"].asString() == bcvCodecName(c.options.codec));
        CHECK(countKind(f, bcv::SectionKind::ActivityInfo) == static_cast<size_t>(c.steps));
        CHECK(countKind(f, bcv::SectionKind::ActivityVolume) == static_cast<size_t>(c.steps));
        CHECK(countKind(f, bcv::SectionKind::ActivityUnion) == 1);
        for (const auto& e : f.sections())
            if (e.kind == static_cast<uint32_t>(bcv::SectionKind::ActivityVolume)) {
                // The codec asked for, or raw when compression would not shrink the step.
                CHECK((e.codec == static_cast<uint32_t>(c.options.codec) || (e.codec == 0 && e.size == e.rawSize)));
                if (e.codec != 0) CHECK(e.size < e.rawSize);
                CHECK(e.rawSize == c.fgrid.voxelCount() * (wide ? 2u : 1u));
            }
        const bcv::ActivityBound* uni = f.unionBounds();
        const uint64_t nb = f.bricks().count();
        for (int64_t t = 0; t < c.steps; ++t) {
            CAPTURE(t);
            const bcv::StepInfo& info = f.stepInfo(t);
            CHECK(info.timeIndex == static_cast<uint32_t>(t));
            CHECK(info.brickCount == nb);
            CHECK(info.timeSeconds == w.times[static_cast<size_t>(t)]);
            const std::vector<float>& in = w.steps[static_cast<size_t>(t)];
            double maxAbs = 0;
            for (float x : in) maxAbs = std::max(maxAbs, std::fabs(static_cast<double>(x)));
            const double scale = info.scale;
            REQUIRE(scale > 0);
            if (maxAbs > 0) {
                // scale = max |value| / 127 or 32767 (as a float, rounded so that no q overflows).
                CHECK(scale >= maxAbs / qmax * (1 - 1e-7));
                CHECK(scale <= maxAbs / qmax * (1 + 1e-5));
            }
            const FloatVolume out = f.stepActivity(t);
            CHECK(out.grid == c.fgrid);
            REQUIRE(out.voxels.size() == in.size());
            size_t bad = 0, nonzero = 0;
            double worst = 0, vmax = 0, vmin = 0;
            for (size_t i = 0; i < in.size(); ++i) {
                const double err = std::fabs(static_cast<double>(out.voxels[i]) - static_cast<double>(in[i]));
                worst = std::max(worst, err);
                bad += err > 0.5 * scale * (1 + 1e-6) + 2.4e-7 * std::fabs(static_cast<double>(in[i]));
                nonzero += out.voxels[i] != 0.0f;
                vmax = std::max(vmax, static_cast<double>(out.voxels[i]));
                vmin = std::min(vmin, static_cast<double>(out.voxels[i]));
                if (in[i] == 0.0f) bad += out.voxels[i] != 0.0f;  // zero stays exactly zero
            }
            INFO("worst activity error " << worst << ", scale " << scale);
            CHECK(bad == 0);
            CHECK(info.nonzero == nonzero);
            CHECK(static_cast<double>(info.maxValue) == vmax);
            CHECK(static_cast<double>(info.minValue) == vmin);
            const bcv::ActivityBound* sb = f.stepBounds(t);
            for (uint64_t b = 0; b < nb; ++b) {
                CHECK(sb[b].posMax >= 0.0f);
                CHECK(sb[b].negMin <= 0.0f);
                CHECK(uni[b].posMax >= sb[b].posMax);
                CHECK(uni[b].negMin <= sb[b].negMin);
            }
        }
        CHECK_THROWS_AS(f.stepInfo(c.steps), Error);
        CHECK_THROWS_AS(f.stepInfo(-1), Error);
        std::vector<uint8_t> scratch;
        CHECK_THROWS_AS(f.stepVolume(c.steps, scratch), Error);
    } else {
        CHECK(f.timesteps() == 0);
        CHECK(m.find("functional") == nullptr);
        CHECK(m.find("activity") == nullptr);
        CHECK(countKind(f, bcv::SectionKind::ActivityInfo) == 0);
        CHECK(countKind(f, bcv::SectionKind::ActivityVolume) == 0);
        CHECK(countKind(f, bcv::SectionKind::ActivityUnion) == 0);
        CHECK_THROWS_AS(f.unionBounds(), Error);
        CHECK_THROWS_AS(f.stepInfo(0), Error);
    }
}

std::string caseName(const Case& c) {
    std::string s;
    if (c.structural)
        s += "s" + std::to_string(c.sgrid.dims[0]) + "x" + std::to_string(c.sgrid.dims[1]) + "x" +
             std::to_string(c.sgrid.dims[2]) + (c.structIntegers ? "u8" : "u16");
    if (c.functional)
        s += "_f" + std::to_string(c.fgrid.dims[0]) + "x" + std::to_string(c.fgrid.dims[1]) + "x" +
             std::to_string(c.fgrid.dims[2]) + (c.options.activityType == BcvActivityType::Int16 ? "i16" : "i8") + "_" +
             bcvCodecName(c.options.codec);
    return s + "_b" + std::to_string(c.options.brickSize);
}

const bcv::Codec kCodecs[] = {bcv::Codec::None, bcv::Codec::Lz4, bcv::Codec::Zstd};
const BcvActivityType kActTypes[] = {BcvActivityType::Int16, BcvActivityType::Int8};

}  // namespace

// ---------------------------------------------------------------- layout

TEST_CASE("bcv layout: header, table and section fields at their drawn byte offsets", "[bcv]") {
    const std::string dir = test::scratchDir("bcv-layout");
    for (int variant = 0; variant < 2; ++variant) {
        Case c;
        c.sgrid = structGrid({37, 21, 11});
        c.fgrid = funcGrid({13, 11, 7});
        c.steps = 3;
        c.options.brickSize = 8;
        c.options.codec = variant == 0 ? bcv::Codec::None : bcv::Codec::Zstd;
        c.options.activityType = variant == 0 ? BcvActivityType::Int16 : BcvActivityType::Int8;
        const bool wide = variant == 0;
        const std::string path = dir + "/layout" + std::to_string(variant) + ".bcv";
        CAPTURE(variant);
        const Written w = writeCase(path, c);
        const Bytes b = readFileBytes(path);
        REQUIRE(b.size() >= 64);

        // FileHeader
        const uint8_t magic[8] = {0x89, 0x42, 0x43, 0x56, 0x0d, 0x0a, 0x1a, 0x0a};
        CHECK(std::memcmp(b.data(), magic, 8) == 0);
        CHECK(u16(b, 8) == 1);
        CHECK(u16(b, 10) == 0);
        CHECK(u32(b, 12) == 64);
        CHECK(u64(b, 16) == b.size());
        const uint64_t table = u64(b, 24);
        const uint32_t count = u32(b, 32);
        CHECK(u32(b, 36) == 64);
        CHECK(table % 64 == 0);
        REQUIRE(table + 64 * uint64_t(count) == b.size());
        CHECK(u32(b, 40) == crcOf(b, table, 64 * uint64_t(count)));
        CHECK(u32(b, 44) == 0);
        CHECK(allZero(b, 48, 60));
        CHECK(u32(b, 60) == crcOf(b, 0, 60));
        // metadata + structural + octree + (info + volume) per step + union
        CHECK(count == 4 + 2 * c.steps);

        // SectionEntry, every one
        std::map<std::pair<uint32_t, uint32_t>, RawEntry> byKey;
        std::vector<RawEntry> all;
        for (uint32_t i = 0; i < count; ++i) {
            const uint64_t e = table + 64 * uint64_t(i);
            RawEntry r;
            r.kind = u32(b, e + 0);
            r.index = u32(b, e + 4);
            r.offset = u64(b, e + 8);
            r.size = u64(b, e + 16);
            r.rawSize = u64(b, e + 24);
            r.codec = u32(b, e + 32);
            r.crc = u32(b, e + 36);
            CAPTURE(i, r.kind, r.index, r.offset, r.size);
            CHECK(allZero(b, e + 40, e + 64));
            REQUIRE(r.kind >= 1);
            REQUIRE(r.kind <= 6);
            if (r.kind != 4 && r.kind != 5) CHECK(r.index == 0);
            else CHECK(r.index < c.steps);
            CHECK(byKey.count({r.kind, r.index}) == 0);
            const uint64_t align = r.kind == 2 || r.kind == 5 ? 4096 : 64;
            CHECK(r.offset % align == 0);
            CHECK(r.offset >= 64);
            REQUIRE(r.offset + r.size <= table);
            CHECK(r.crc == crcOf(b, r.offset, r.size));
            CHECK(r.codec <= 2);
            if (r.codec == 0) CHECK(r.rawSize == r.size);
            byKey[{r.kind, r.index}] = r;
            all.push_back(r);
        }
        REQUIRE(byKey.size() == count);

        // Non-overlap, and every byte outside the header, the sections and the table is zero.
        std::vector<RawEntry> sorted = all;
        std::sort(sorted.begin(), sorted.end(), [](const RawEntry& x, const RawEntry& y) { return x.offset < y.offset; });
        uint64_t at = 64;
        for (const auto& r : sorted) {
            CAPTURE(r.kind, r.index, r.offset, at);
            CHECK(r.offset >= at);
            CHECK(allZero(b, at, r.offset));
            at = r.offset + r.size;
        }
        CHECK(at <= table);
        CHECK(allZero(b, at, table));

        const BrickGrid bricks(c.sgrid.dims, 8);
        REQUIRE(bricks.bricks == Dims{5, 3, 2});
        const uint64_t nb = bricks.count();
        const uint64_t nvS = c.sgrid.voxelCount(), nvF = c.fgrid.voxelCount();

        // STRUCTURAL: nx·ny·nz uint8 voxels, i fastest, uncompressed.
        REQUIRE(byKey.count({2, 0}));
        const RawEntry st = byKey[{2, 0}];
        CHECK(st.size == nvS);
        CHECK(st.rawSize == nvS);
        CHECK(st.codec == 0);
        for (uint64_t i = 0; i < nvS; ++i) REQUIRE(b[st.offset + i] == static_cast<uint8_t>(w.structural.voxels[i]));

        // STRUCT_OCTREE: OctreeHeader, OctreeLevel × levels, padded to 64, then level data.
        REQUIRE(byKey.count({3, 0}));
        const RawEntry oc = byKey[{3, 0}];
        CHECK(oc.codec == 0);
        const uint64_t o = oc.offset;
        CHECK(u32(b, o + 0) == 8);  // brick_size
        const uint32_t levels = u32(b, o + 4);
        CHECK(levels == 4);  // 5x3x2, 3x2x1, 2x1x1, 1x1x1
        CHECK(u32(b, o + 8) == 0);
        CHECK(u32(b, o + 12) == 0);
        const uint64_t headerEnd = 16 + 32 * uint64_t(levels);
        Dims expect = bricks.bricks;
        uint64_t prevEnd = headerEnd;
        std::vector<std::vector<std::pair<uint16_t, uint16_t>>> lv;
        std::vector<Dims> lvDims;
        for (uint32_t l = 0; l < levels; ++l) {
            const uint64_t e = o + 16 + 32 * uint64_t(l);
            CAPTURE(l);
            CHECK(u32(b, e + 0) == expect[0]);
            CHECK(u32(b, e + 4) == expect[1]);
            CHECK(u32(b, e + 8) == expect[2]);
            CHECK(u32(b, e + 12) == 0);
            const uint64_t dataOffset = u64(b, e + 16);
            const uint64_t n = u64(b, e + 24);
            CHECK(n == uint64_t(expect[0] * expect[1] * expect[2]));
            if (l == 0) CHECK(dataOffset == roundUp(headerEnd, 64));
            CHECK(dataOffset >= prevEnd);
            CHECK(dataOffset % 64 == 0);  // docs/bcv.md: each level's array padded to 64
            REQUIRE(dataOffset + 4 * n <= oc.size);
            CHECK(allZero(b, o + prevEnd, o + dataOffset));
            std::vector<std::pair<uint16_t, uint16_t>> nodes;
            for (uint64_t i = 0; i < n; ++i) nodes.push_back({u16(b, o + dataOffset + 4 * i), u16(b, o + dataOffset + 4 * i + 2)});
            lv.push_back(nodes);
            lvDims.push_back(expect);
            prevEnd = dataOffset + 4 * n;
            for (int a = 0; a < 3; ++a) expect[a] = (expect[a] + 1) / 2;
        }
        CHECK(lvDims.back() == Dims{1, 1, 1});
        CHECK(oc.size == roundUp(prevEnd, 64));
        CHECK(allZero(b, o + prevEnd, o + oc.size));
        // Level 0: min/max of the voxels over the brick plus a 1-voxel apron.
        const Dims& sd = c.sgrid.dims;
        for (int64_t bz = 0; bz < 2; ++bz)
            for (int64_t by = 0; by < 3; ++by)
                for (int64_t bx = 0; bx < 5; ++bx) {
                    const int64_t bb[3] = {bx, by, bz};
                    int64_t lo[3], hi[3];
                    for (int a = 0; a < 3; ++a) {
                        lo[a] = std::max<int64_t>(0, bb[a] * 8 - 1);
                        hi[a] = std::min<int64_t>(sd[a] - 1, bb[a] * 8 + 8);
                    }
                    int mn = 999, mx = -1;
                    for (int64_t k = lo[2]; k <= hi[2]; ++k)
                        for (int64_t j = lo[1]; j <= hi[1]; ++j)
                            for (int64_t i = lo[0]; i <= hi[0]; ++i) {
                                const int v = b[st.offset + static_cast<uint64_t>(i + sd[0] * (j + sd[1] * k))];
                                mn = std::min(mn, v);
                                mx = std::max(mx, v);
                            }
                    const auto node = lv[0][static_cast<size_t>(bx + 5 * (by + 3 * bz))];
                    CAPTURE(bx, by, bz);
                    CHECK(node.first == mn);
                    CHECK(node.second == mx);
                }
        for (size_t l = 1; l < lv.size(); ++l) {
            const Dims& cd = lvDims[l - 1];
            const Dims& pd = lvDims[l];
            for (int64_t z = 0; z < cd[2]; ++z)
                for (int64_t y = 0; y < cd[1]; ++y)
                    for (int64_t x = 0; x < cd[0]; ++x) {
                        const auto ch = lv[l - 1][static_cast<size_t>(x + cd[0] * (y + cd[1] * z))];
                        const auto pa = lv[l][static_cast<size_t>(x / 2 + pd[0] * (y / 2 + pd[1] * (z / 2)))];
                        CHECK(pa.first <= ch.first);
                        CHECK(pa.second >= ch.second);
                    }
        }

        // ACTIVITY_INFO[t]: StepInfo (64 bytes) then brick_count × ActivityBound.
        // ACTIVITY_VOLUME[t]: nx·ny·nz int16/int8 voxels, raw or compressed.
        std::vector<float> unionPos(nb, 0.0f), unionNeg(nb, 0.0f);
        int compressedSteps = 0;
        for (uint32_t t = 0; t < c.steps; ++t) {
            CAPTURE(t);
            REQUIRE(byKey.count({4, t}));
            REQUIRE(byKey.count({5, t}));
            const RawEntry in = byKey[{4, t}];
            const RawEntry vo = byKey[{5, t}];
            CHECK(in.codec == 0);
            CHECK(in.size == 64 + 8 * nb);
            const uint64_t s = in.offset;
            CHECK(u32(b, s + 0) == t);
            CHECK(u32(b, s + 4) == nb);
            CHECK(f64(b, s + 8) == w.times[t]);
            const float scale = f32(b, s + 16);
            const float maxValue = f32(b, s + 20);
            const float minValue = f32(b, s + 24);
            const uint32_t nonzero = u32(b, s + 28);
            CHECK(allZero(b, s + 32, s + 64));
            REQUIRE(scale > 0.0f);
            for (uint64_t k = 0; k < nb; ++k) {
                const float pos = f32(b, s + 64 + 8 * k), neg = f32(b, s + 68 + 8 * k);
                CHECK(pos >= 0.0f);
                CHECK(neg <= 0.0f);
                unionPos[k] = std::max(unionPos[k], pos);
                unionNeg[k] = std::min(unionNeg[k], neg);
            }

            CHECK(vo.rawSize == nvF * (wide ? 2u : 1u));
            if (wide) CHECK(vo.codec == 0u);
            else CHECK((vo.codec == 2u || vo.codec == 0u));  // raw when zstd would not shrink it
            if (vo.codec == 0) {
                REQUIRE(vo.size == vo.rawSize);
                int qmax = 0, qmin = 0;
                uint32_t nz = 0;
                size_t bad = 0;
                for (uint64_t i = 0; i < nvF; ++i) {
                    const int q = wide ? static_cast<int16_t>(u16(b, vo.offset + 2 * i)) : static_cast<int8_t>(b[vo.offset + i]);
                    qmax = std::max(qmax, q);
                    qmin = std::min(qmin, q);
                    nz += q != 0;
                    const double value = static_cast<double>(q) * static_cast<double>(scale);
                    bad += std::fabs(value - static_cast<double>(w.steps[t][i])) > 0.5 * static_cast<double>(scale) * (1 + 1e-9);
                }
                CHECK(bad == 0);
                CHECK(nonzero == nz);
                CHECK(maxValue == static_cast<float>(qmax) * scale);
                CHECK(minValue == static_cast<float>(qmin) * scale);
            } else {
                // A zstd frame: magic 0xFD2FB528, little-endian.
                REQUIRE(vo.size >= 4);
                CHECK(vo.size < vo.rawSize);
                CHECK(u32(b, vo.offset) == 0xFD2FB528u);
                ++compressedSteps;
            }
        }

        if (!wide) CHECK(compressedSteps > 0);  // step 1 is all zeros

        // ACTIVITY_UNION: brick_count × ActivityBound, the union over all steps.
        REQUIRE(byKey.count({6, 0}));
        const RawEntry un = byKey[{6, 0}];
        CHECK(un.codec == 0);
        CHECK(un.size == 8 * nb);
        for (uint64_t k = 0; k < nb; ++k) {
            CHECK(f32(b, un.offset + 8 * k) == unionPos[k]);
            CHECK(f32(b, un.offset + 8 * k + 4) == unionNeg[k]);
        }

        // METADATA: UTF-8 JSON.
        REQUIRE(byKey.count({1, 0}));
        const RawEntry me = byKey[{1, 0}];
        CHECK(me.codec == 0);
        const Json meta = Json::parse(std::string(reinterpret_cast<const char*>(b.data() + me.offset), me.size));
        CHECK(meta["format"].asString() == "bcv");
        CHECK(meta["version"].asString() == "1.0");
        checkGridJson(meta["structural"], c.sgrid);
        checkGridJson(meta["functional"], c.fgrid);
        CHECK(meta["structural"]["dtype"].asString() == "uint8");
        CHECK(meta["activity"]["dtype"].asString() == (wide ? "int16" : "int8"));

        // The reader agrees with all of it.
        checkFile(path, c, w);
    }
}

// ---------------------------------------------------------------- round trips

TEST_CASE("bcv round trip: odd dims, brick sizes 16/8/4, oblique flipped grids, every dtype and codec", "[bcv]") {
    const std::string dir = test::scratchDir("bcv-roundtrip");
    const std::vector<std::pair<Dims, Dims>> grids = {{{7, 5, 3}, {5, 4, 3}}, {{33, 17, 9}, {11, 9, 7}}};
    uint32_t seed = 10;
    int files = 0;
    for (const auto& g : grids)
        for (int brick : {16, 8, 4})
            for (bool ints : {true, false})
                for (BcvActivityType at : kActTypes)
                    for (bcv::Codec codec : kCodecs) {
                        Case c;
                        c.sgrid = structGrid(g.first);
                        c.fgrid = funcGrid(g.second);
                        c.structIntegers = ints;
                        c.options.brickSize = brick;
                        c.options.activityType = at;
                        c.options.codec = codec;
                        c.steps = 5;
                        c.tr = 0.72;
                        c.seed = seed++;
                        const std::string path = dir + "/" + caseName(c) + ".bcv";
                        const Written w = writeCase(path, c);
                        checkFile(path, c, w);
                        ++files;
                    }
    CHECK(files == 72);
}

TEST_CASE("bcv round trip: compression levels", "[bcv]") {
    const std::string dir = test::scratchDir("bcv-levels");
    for (bcv::Codec codec : {bcv::Codec::Lz4, bcv::Codec::Zstd})
        for (int level : {1, 12}) {
            Case c;
            c.sgrid = structGrid({33, 17, 9});
            c.fgrid = funcGrid({11, 9, 7});
            c.options.codec = codec;
            c.options.compressionLevel = level;
            const std::string path = dir + "/" + caseName(c) + "_l" + std::to_string(level) + ".bcv";
            checkFile(path, c, writeCase(path, c));
        }
}

TEST_CASE("bcv round trip: structural quantization to uint8 or uint16", "[bcv]") {
    const std::string dir = test::scratchDir("bcv-structural");
    const Grid g = structGrid({33, 17, 9});
    auto roundTrip = [&](const FloatVolume& v, const std::string& name) {
        const std::string path = dir + "/" + name + ".bcv";
        {
            BcvWriter w(path);
            w.setStructural(v);
            w.finish(Json::object());
        }
        auto f = BcvFile::open(path);
        REQUIRE_NOTHROW(f->verifyChecksums());
        REQUIRE_NOTHROW(verifyBcvInvariants(*f));
        return f;
    };
    SECTION("integers 0..255 are stored exactly as uint8") {
        FloatVolume v(g);
        for (size_t i = 0; i < v.voxels.size(); ++i) v.voxels[i] = static_cast<float>(i % 256);
        auto f = roundTrip(v, "bytes");
        CHECK(f->structuralType() == BcvStructuralType::UInt8);
        CHECK(f->structuralVolume().voxels == v.voxels);
    }
    SECTION("a constant zero volume is uint8") {
        auto f = roundTrip(FloatVolume(g, 0.0f), "zeros");
        CHECK(f->structuralType() == BcvStructuralType::UInt8);
        CHECK(f->structuralVolume().voxels == std::vector<float>(g.voxelCount(), 0.0f));
    }
    SECTION("integers beyond 0..255 or fractions are uint16 within scale/2") {
        for (float odd : {256.0f, -1.0f, 254.5f, 1e6f, -3.25e-3f}) {
            CAPTURE(odd);
            FloatVolume v = makeStructural(g, true, 3);
            v.voxels[v.voxels.size() / 2] = odd;
            auto f = roundTrip(v, "odd" + std::to_string(static_cast<int>(odd * 1000)));
            CHECK(f->structuralType() == BcvStructuralType::UInt16);
            const double scale = f->structuralScale();
            const FloatVolume out = f->structuralVolume();
            size_t bad = 0;
            for (size_t i = 0; i < v.voxels.size(); ++i) {
                const double in = v.voxels[i];
                bad += std::fabs(static_cast<double>(out.voxels[i]) - in) > 0.5 * scale * (1 + 1e-6) + 1.2e-7 * std::fabs(in);
            }
            CHECK(bad == 0);
            // The extremes are exact: q = 0 is the offset, q = 65535 the maximum.
            const auto [mn, mx] = std::minmax_element(v.voxels.begin(), v.voxels.end());
            CHECK(*std::min_element(out.voxels.begin(), out.voxels.end()) == Approx(*mn).epsilon(1e-6));
            CHECK(*std::max_element(out.voxels.begin(), out.voxels.end()) == Approx(*mx).epsilon(1e-6));
        }
    }
    SECTION("a constant non-integer volume round-trips exactly") {
        auto f = roundTrip(FloatVolume(g, 3.7f), "constant");
        CHECK(f->structuralType() == BcvStructuralType::UInt16);
        CHECK(f->structuralVolume().voxels == std::vector<float>(g.voxelCount(), 3.7f));
    }
}

TEST_CASE("bcv round trip: functional-only files (bricks over the functional grid)", "[bcv]") {
    const std::string dir = test::scratchDir("bcv-functional-only");
    uint32_t seed = 200;
    for (const Dims& d : std::vector<Dims>{{7, 5, 3}, {33, 17, 9}})
        for (int brick : {16, 8, 4})
            for (BcvActivityType at : kActTypes)
                for (bcv::Codec codec : kCodecs) {
                    Case c;
                    c.structural = false;
                    c.fgrid = funcGrid(d);
                    c.options.brickSize = brick;
                    c.options.activityType = at;
                    c.options.codec = codec;
                    c.steps = 4;
                    c.seed = seed++;
                    const std::string path = dir + "/" + caseName(c) + ".bcv";
                    checkFile(path, c, writeCase(path, c));
                }
}

TEST_CASE("bcv round trip: structural-only files", "[bcv]") {
    const std::string dir = test::scratchDir("bcv-structural-only");
    uint32_t seed = 300;
    for (const Dims& d : std::vector<Dims>{{7, 5, 3}, {33, 17, 9}, {1, 1, 1}})
        for (int brick : {16, 8, 4})
            for (bool ints : {true, false}) {
                Case c;
                c.functional = false;
                c.sgrid = structGrid(d);
                c.structIntegers = ints;
                c.options.brickSize = brick;
                c.seed = seed++;
                const std::string path = dir + "/" + caseName(c) + ".bcv";
                checkFile(path, c, writeCase(path, c));
            }
}

TEST_CASE("bcv metadata: extra members merged, reported by bcvInfoJson", "[bcv]") {
    const std::string dir = test::scratchDir("bcv-extra");
    Json prov = Json::object();
    prov.set("tool", "boldcast prep");
    prov.set("inputs", Json::arrayOf(std::vector<std::string>{"sub-01_T1w.nii.gz", "sub-01_bold.nii.gz"}));
    prov.set("seed", 42);
    Json act = Json::object();
    act.set("mode", "zstat");
    act.set("units", "z");
    act.set("default_threshold", 2.3);
    act.set("floor_threshold", 1.5);
    Json display = Json::object();
    display.set("colormap", "hot");
    Case c;
    c.sgrid = structGrid({33, 17, 9});
    c.fgrid = funcGrid({11, 9, 7});
    c.extra = Json::object();
    c.extra.set("provenance", prov);
    c.extra.set("activity", act);
    c.extra.set("display", display);
    const std::string path = dir + "/extra.bcv";
    const Written w = writeCase(path, c);
    checkFile(path, c, w);

    auto f = BcvFile::open(path);
    const Json& m = f->metadata();
    CHECK(m["provenance"] == prov);
    CHECK(m["display"] == display);
    const Json& ma = m["activity"];
    CHECK(ma["mode"].asString() == "zstat");
    CHECK(ma["units"].asString() == "z");
    CHECK(ma["default_threshold"].asNumber() == 2.3);
    CHECK(ma["floor_threshold"].asNumber() == 1.5);
    // The writer's own activity members are still there.
    CHECK(ma["dtype"].asString() == "int16");
    CHECK(ma["codec"].asString() == "zstd");
    CHECK(ma.has("range"));
    CHECK(ma.has("stored_bytes"));
    CHECK(ma.has("raw_bytes"));

    const Json info = bcvInfoJson(*f);
    CHECK(info["format"].asString() == "bcv");
    CHECK(info["version"].asString() == "1.0");
    CHECK(static_cast<uint64_t>(info["file_size"].asInt()) == fs::file_size(path));
    CHECK(info["provenance"] == prov);
    CHECK(info["activity"]["mode"].asString() == "zstat");
    CHECK(info["activity"]["default_threshold"].asNumber() == 2.3);
    CHECK(info["activity"]["compressed"].asBool());
    CHECK(info["sections"].size() == f->sections().size());
    checkGridJson(info["structural"], c.sgrid);
    checkGridJson(info["functional"], c.fgrid);
    CHECK(info["functional"]["timesteps"].asInt() == c.steps);
}

TEST_CASE("bcv metadata: extra activity members cannot contradict the data", "[bcv]") {
    // "An activity object is merged into the writer's own": a caller's dtype
    // or codec must not replace the writer's description of what it stored.
    const std::string dir = test::scratchDir("bcv-extra-override");
    for (const char* key : {"dtype", "codec"}) {
        CAPTURE(key);
        Case c;
        c.options.activityType = BcvActivityType::Int16;
        c.options.codec = bcv::Codec::Zstd;
        Json act = Json::object();
        act.set(key, std::string(key) == "dtype" ? "int8" : "none");
        c.extra = Json::object();
        c.extra.set("activity", act);
        const std::string path = dir + "/" + key + ".bcv";
        const std::string writeError = errorOf([&] { writeCase(path, c); });
        if (!writeError.empty()) continue;  // rejected by the writer: fine
        std::shared_ptr<const BcvFile> f;
        const std::string openError = errorOf([&] { f = BcvFile::open(path); });
        INFO("the writer accepted it and wrote a file the reader says: " << openError);
        CHECK(openError.empty());
        if (!f) continue;
        CHECK(f->activityType() == BcvActivityType::Int16);
        CHECK(f->activityCodec() == bcv::Codec::Zstd);
        CHECK(f->metadata()["activity"]["dtype"].asString() == "int16");
        CHECK(f->metadata()["activity"]["codec"].asString() == "zstd");
    }
}

// ---------------------------------------------------------------- streaming

TEST_CASE("bcv reader: a damaged step does not stop the other steps being read", "[bcv]") {
    const std::string dir = test::scratchDir("bcv-lazy");
    Case c;
    c.sgrid = structGrid({24, 20, 12});
    c.fgrid = funcGrid({12, 10, 8});
    c.steps = 8;
    c.options.codec = bcv::Codec::None;
    const std::string path = dir + "/good.bcv";
    writeCase(path, c);
    auto good = BcvFile::open(path);

    Bytes b = readFileBytes(path);
    std::mt19937 rng(77);
    for (const RawEntry& e : rawEntries(b)) {
        if ((e.kind != 4 && e.kind != 5) || e.index == 3) continue;
        for (uint64_t i = e.offset; i < e.offset + e.size; ++i) b[i] ^= static_cast<uint8_t>(1 + rng() % 255);
    }
    const std::string damaged = dir + "/damaged.bcv";
    writeFileBytes(damaged, b);

    std::shared_ptr<const BcvFile> f;
    REQUIRE_NOTHROW(f = BcvFile::open(damaged));
    // Step 3 and the structural sections are intact and still read.
    REQUIRE_NOTHROW(f->stepInfo(3));
    CHECK(f->stepInfo(3).scale == good->stepInfo(3).scale);
    CHECK(f->stepActivity(3).voxels == good->stepActivity(3).voxels);
    for (uint64_t k = 0; k < f->bricks().count(); ++k) {
        CHECK(f->stepBounds(3)[k].posMax == good->stepBounds(3)[k].posMax);
        CHECK(f->stepBounds(3)[k].negMin == good->stepBounds(3)[k].negMin);
    }
    CHECK(f->structuralVolume().voxels == good->structuralVolume().voxels);
    CHECK_NOTHROW(f->unionBounds());
    // Every other step fails by name, each time it is asked for.
    for (int64_t t = 0; t < c.steps; ++t) {
        if (t == 3) continue;
        CAPTURE(t);
        const std::string idx = "[" + std::to_string(t) + "]";
        std::vector<uint8_t> scratch;
        for (int again = 0; again < 2; ++again) {
            const std::string info = errorOf([&] { f->stepInfo(t); });
            CHECK(contains(info, "ACTIVITY_INFO" + idx));
            CHECK(contains(info, "checksum"));
            const std::string vol = errorOf([&] { f->stepVolume(t, scratch); });
            CHECK(contains(vol, "ACTIVITY_VOLUME" + idx));
            const std::string act = errorOf([&] { f->stepActivity(t); });
            CHECK((contains(act, "ACTIVITY_INFO" + idx) || contains(act, "ACTIVITY_VOLUME" + idx)));
        }
    }
    const std::string all = errorOf([&] { f->verifyChecksums(); });
    CHECK(contains(all, "ACTIVITY_"));
    // And the intact step still reads after all those failures.
    CHECK(f->stepActivity(3).voxels == good->stepActivity(3).voxels);
}

TEST_CASE("bcv writer: 300 steps of a 64x64x24 run streamed one step at a time", "[bcv]") {
    const std::string dir = test::scratchDir("bcv-stream");
    const std::string path = dir + "/run.bcv";
    const Grid g = funcGrid({64, 64, 24});
    const int64_t steps = 300;
    const size_t n = g.voxelCount();
    // A moving blob over a sparse background: compressible, different every step.
    auto fill = [&](int64_t t, std::vector<float>& a) {
        const double cx = 32 + 20 * std::sin(0.05 * dbl(t)), cy = 32 + 20 * std::cos(0.03 * dbl(t)), cz = 12;
        for (int64_t k = 0; k < 24; ++k)
            for (int64_t j = 0; j < 64; ++j)
                for (int64_t i = 0; i < 64; ++i) {
                    const double r2 = (dbl(i) - cx) * (dbl(i) - cx) + (dbl(j) - cy) * (dbl(j) - cy) + (dbl(k) - cz) * (dbl(k) - cz);
                    const double v = (t % 2 ? 6.0 : -4.0) * std::exp(-r2 / 40.0);
                    a[g.index(i, j, k)] = std::fabs(v) > 0.05 ? static_cast<float>(v) : 0.0f;
                }
        a[static_cast<size_t>(t) % n] = 0.5f + static_cast<float>(t) * 0.01f;
    };
    {
        BcvWriteOptions o;
        o.codec = bcv::Codec::Zstd;
        BcvWriter w(path, o);
        w.beginActivity(g, steps, 0.8);
        std::vector<float> a(n);
        for (int64_t t = 0; t < steps; ++t) {
            fill(t, a);
            w.addStep(a.data(), 0.8 * dbl(t));
        }
        w.finish(Json::object());
    }
    auto f = BcvFile::open(path);
    CHECK(f->timesteps() == steps);
    CHECK(f->fileSize() == fs::file_size(path));
    CHECK(countKind(*f, bcv::SectionKind::ActivityVolume) == static_cast<size_t>(steps));
    CHECK(countKind(*f, bcv::SectionKind::ActivityInfo) == static_cast<size_t>(steps));
    REQUIRE_NOTHROW(f->verifyChecksums());
    REQUIRE_NOTHROW(verifyBcvInvariants(*f));
    std::vector<float> a(n);
    for (int64_t t : {int64_t(0), int64_t(1), int64_t(149), int64_t(299)}) {
        CAPTURE(t);
        fill(t, a);
        const double scale = f->stepInfo(t).scale;
        CHECK(f->stepInfo(t).timeSeconds == 0.8 * dbl(t));
        const FloatVolume out = f->stepActivity(t);
        size_t bad = 0;
        for (size_t i = 0; i < n; ++i)
            bad += std::fabs(static_cast<double>(out.voxels[i]) - static_cast<double>(a[i])) >
                   0.5 * scale * (1 + 1e-6) + 2.4e-7 * std::fabs(static_cast<double>(a[i]));
        CHECK(bad == 0);
    }
}

TEST_CASE("bcv reader: first use from several threads at once", "[bcv]") {
    const std::string dir = test::scratchDir("bcv-threads");
    Case c;
    c.sgrid = structGrid({33, 17, 9});
    c.fgrid = funcGrid({11, 9, 7});
    c.steps = 12;
    c.options.codec = bcv::Codec::Lz4;
    const std::string path = dir + "/threads.bcv";
    writeCase(path, c);
    auto ref = BcvFile::open(path);
    std::vector<std::vector<float>> expected;
    for (int64_t t = 0; t < c.steps; ++t) expected.push_back(ref->stepActivity(t).voxels);
    const std::vector<float> structural = ref->structuralVolume().voxels;
    ref.reset();

    auto f = BcvFile::open(path);
    std::vector<int> mismatches(4, 0);
    std::vector<std::thread> threads;
    for (int k = 0; k < 4; ++k)
        threads.emplace_back([&, k] {
            for (int64_t i = 0; i < c.steps; ++i) {
                const int64_t t = (i + 3 * k) % c.steps;
                mismatches[static_cast<size_t>(k)] += f->stepActivity(t).voxels != expected[static_cast<size_t>(t)];
            }
            mismatches[static_cast<size_t>(k)] += f->structuralVolume().voxels != structural;
            mismatches[static_cast<size_t>(k)] += f->structuralOctree().levels.empty();
            mismatches[static_cast<size_t>(k)] += f->unionBounds() == nullptr;
        });
    for (auto& th : threads) th.join();
    CHECK(mismatches == std::vector<int>(4, 0));
    CHECK_NOTHROW(verifyBcvInvariants(*f));
}

// ---------------------------------------------------------------- determinism

TEST_CASE("bcv writer: identical inputs give byte-identical files", "[bcv]") {
    const std::string dir = test::scratchDir("bcv-determinism");
    for (bcv::Codec codec : kCodecs)
        for (BcvActivityType at : kActTypes)
            for (bool structural : {true, false}) {
                Case c;
                c.structural = structural;
                c.sgrid = structGrid({33, 17, 9});
                c.fgrid = funcGrid({11, 9, 7});
                c.structIntegers = false;
                c.options.codec = codec;
                c.options.activityType = at;
                c.options.brickSize = 8;
                c.steps = 6;
                c.extra = Json::object();
                Json prov = Json::object();
                prov.set("tool", "test");
                c.extra.set("provenance", prov);
                const std::string name = caseName(c);
                CAPTURE(name);
                const std::string a = dir + "/" + name + "_a.bcv", b = dir + "/" + name + "_b.bcv";
                writeCase(a, c);
                writeCase(b, c);
                const Bytes first = readFileBytes(a);
                CHECK(first == readFileBytes(b));
                writeCase(a, c);  // over an existing file
                CHECK(first == readFileBytes(a));
            }
}

// ---------------------------------------------------------------- writer misuse

TEST_CASE("bcv writer: misuse is rejected and leaves no file behind", "[bcv]") {
    const std::string dir = test::scratchDir("bcv-misuse");
    const std::string path = dir + "/out.bcv";
    const Grid sg = structGrid({7, 5, 3});
    const Grid fg = funcGrid({5, 4, 3});
    const FloatVolume sv = makeStructural(sg, true, 1);
    const std::vector<float> step = makeStep(fg, 0, 1);
    auto dirEmpty = [&] { return fs::is_empty(dir); };

    SECTION("brick size") {
        BcvWriteOptions o;
        o.brickSize = 1;
        CHECK_THROWS_AS(BcvWriter(path, o), Error);
        o.brickSize = 257;
        CHECK_THROWS_AS(BcvWriter(path, o), Error);
    }
    SECTION("setStructural after beginActivity, twice") {
        {
            BcvWriter w(path);
            w.beginActivity(fg, 1, 2.0);
            CHECK_THROWS_AS(w.setStructural(sv), Error);
        }
        {
            BcvWriter w(path);
            w.setStructural(sv);
            CHECK_THROWS_AS(w.setStructural(sv), Error);
        }
    }
    SECTION("non-finite voxels") {
        BcvWriter w(path);
        FloatVolume bad = sv;
        bad.voxels[3] = std::nanf("");
        CHECK_THROWS_AS(w.setStructural(bad), Error);
        w.beginActivity(fg, 1, 2.0);
        std::vector<float> s = step;
        s[2] = INFINITY;
        CHECK_THROWS_AS(w.addStep(s.data(), 0.0), Error);
    }
    SECTION("grids outside the format's limits") {
        BcvWriter w(path);
        Grid big = fg;
        big.dims = {4096, 4, 4};
        CHECK_THROWS_WITH(w.beginActivity(big, 1, 2.0), Catch::Contains("dims"));
        Grid singular = fg;
        singular.indexToWorld[0] = {0, 0, 0, 1};
        CHECK_THROWS_AS(w.beginActivity(singular, 1, 2.0), Error);
        CHECK_THROWS_AS(w.beginActivity(fg, 0, 2.0), Error);
        CHECK_THROWS_AS(w.beginActivity(fg, bcv::kMaxTimesteps + 1, 2.0), Error);
        CHECK_THROWS_AS(w.beginActivity(fg, 1, 0.0), Error);
        CHECK_THROWS_AS(w.beginActivity(fg, 1, -1.0), Error);
    }
    SECTION("step counts") {
        BcvWriter w(path);
        CHECK_THROWS_AS(w.addStep(step.data(), 0.0), Error);
        w.beginActivity(fg, 2, 2.0);
        CHECK_THROWS_AS(w.beginActivity(fg, 2, 2.0), Error);
        w.addStep(step.data(), 0.0);
        CHECK_THROWS_AS(w.finish(Json::object()), Error);  // one of two steps
        w.addStep(step.data(), 2.0);
        CHECK_THROWS_AS(w.addStep(step.data(), 4.0), Error);  // a third
    }
    SECTION("nothing to write") {
        BcvWriter w(path);
        CHECK_THROWS_AS(w.finish(Json::object()), Error);
    }
    SECTION("extra metadata") {
        for (const char* reserved : {"structural", "functional", "bricks", "format", "version"}) {
            CAPTURE(reserved);
            BcvWriter w(path);
            w.setStructural(sv);
            w.beginActivity(fg, 1, 2.0);
            w.addStep(step.data(), 0.0);
            Json extra = Json::object();
            extra.set(reserved, 1);
            CHECK_THROWS_AS(w.finish(extra), Error);
        }
        {
            BcvWriter w(path);
            w.setStructural(sv);
            CHECK_THROWS_AS(w.finish(Json::array()), Error);
        }
        {
            BcvWriter w(path);
            w.beginActivity(fg, 1, 2.0);
            w.addStep(step.data(), 0.0);
            Json extra = Json::object();
            extra.set("activity", "zstat");
            CHECK_THROWS_AS(w.finish(extra), Error);
        }
    }
    SECTION("an unfinished writer") {
        BcvWriter w(path);
        w.setStructural(sv);
        w.beginActivity(fg, 3, 2.0);
        w.addStep(step.data(), 0.0);
    }
    CHECK_FALSE(fs::exists(path));
    CHECK(dirEmpty());
}

namespace {

std::vector<uint8_t> fileBytes(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::vector<uint8_t>((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

}  // namespace

TEST_CASE("a .bcv read from byte ranges as they arrive: header, table, metadata, then sections on demand", "[bcv][ranges]") {
    const std::string path = test::scratchDir("bcv_ranges") + "/run.bcv";
    Case c;
    c.options.codec = bcv::Codec::Zstd;
    const Written w = writeCase(path, c);
    const std::vector<uint8_t> all = fileBytes(path);
    const auto mapped = BcvFile::open(path);

    auto ranges = std::make_shared<BcvRanges>(all.size());
    const auto supply = [&](ByteRange r) { ranges->supply(r.offset, all.data() + r.offset, r.size); };
    // Open asks for exactly what it lacks, one range at a time: the header, the table, the metadata.
    std::vector<ByteRange> asked;
    std::shared_ptr<const BcvFile> f;
    for (int round = 0; round < 8 && !f; ++round) {
        try {
            f = BcvFile::open(ranges, "https://host/run.bcv");
        } catch (const BytesMissing& e) {
            asked.push_back(e.range());
            supply(e.range());
        }
    }
    REQUIRE(f);
    REQUIRE(asked.size() == 3);
    CHECK(asked[0] == ByteRange{0, 64});
    const auto& sections = mapped->sections();
    const uint64_t tableBytes = sections.size() * sizeof(bcv::SectionEntry);
    CHECK(asked[1] == ByteRange{all.size() - tableBytes, tableBytes});
    CHECK(asked[2].size == std::find_if(sections.begin(), sections.end(), [](const bcv::SectionEntry& e) {
                               return e.kind == static_cast<uint32_t>(bcv::SectionKind::Metadata);
                           })->size);
    CHECK(f->timesteps() == c.steps);
    CHECK(f->path() == "https://host/run.bcv");

    // Before its sections arrive a step is not loaded, and using it says which bytes are missing.
    CHECK_FALSE(f->stepLoaded(2));
    CHECK_THROWS_AS(f->structuralVoxels(), BytesMissing);
    for (ByteRange r : f->staticRanges()) supply(r);
    const size_t structBytes = c.sgrid.voxelCount();
    REQUIRE(std::memcmp(f->structuralVoxels(), mapped->structuralVoxels(), structBytes) == 0);
    CHECK(f->structuralOctree().levels.size() == mapped->structuralOctree().levels.size());

    // One request spanning both of a step's sections (they are adjacent in the file) is
    // split per section, so either can be released alone.
    const std::vector<ByteRange> step2 = f->stepRanges(2);
    REQUIRE(step2.size() == 2);
    const uint64_t lo = std::min(step2[0].offset, step2[1].offset);
    const uint64_t hi = std::max(step2[0].offset + step2[0].size, step2[1].offset + step2[1].size);
    ranges->supply(lo, all.data() + lo, hi - lo);
    REQUIRE(f->stepLoaded(2));
    CHECK_FALSE(f->stepLoaded(1));
    const FloatVolume a = f->stepActivity(2), b = mapped->stepActivity(2);
    CHECK(a.voxels == b.voxels);
    const uint64_t held = ranges->heldBytes();
    f->releaseStep(2);
    CHECK_FALSE(f->stepLoaded(2));
    CHECK(ranges->heldBytes() < held);

    // Bytes that come back corrupt are verified again, not trusted from the first time.
    std::vector<uint8_t> bad(all.begin() + static_cast<std::ptrdiff_t>(step2[1].offset),
                             all.begin() + static_cast<std::ptrdiff_t>(step2[1].offset + step2[1].size));
    bad[bad.size() / 2] ^= 0x40;
    supply(step2[0]);
    ranges->supply(step2[1].offset, bad.data(), bad.size());
    REQUIRE(f->stepLoaded(2));
    try {
        f->stepActivity(2);
        FAIL("a corrupt step was accepted");
    } catch (const FormatError& e) {
        CHECK_THAT(e.what(), Catch::Contains("https://host/run.bcv") && Catch::Contains("checksum mismatch"));
    }

    // A range outside the file is refused; a file shorter than its header says is truncated.
    CHECK_THROWS_WITH(ranges->supply(all.size() - 4, all.data(), 8), Catch::Contains("outside the file"));
    auto truncated = std::make_shared<BcvRanges>(all.size() / 2);
    truncated->supply(0, all.data(), 64);
    CHECK_THROWS_WITH(BcvFile::open(truncated, "half.bcv"), Catch::Contains("half.bcv") && Catch::Contains("file_size") &&
                                                                 Catch::Contains("truncated"));
}

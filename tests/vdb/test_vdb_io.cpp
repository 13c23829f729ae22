// VdbWriter / VdbSequenceWriter -> readVdb round trips on synthetic volumes
// (odd dims, oblique/sheared/flipped affines, extreme values, NaN, signed zero),
// the grids, transforms and metadata as OpenVDB and vdb_print see them,
// byte-identical rewrites, and the errors for bad input files.
#include <catch2/catch.hpp>

#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>

#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <thread>
#include <vector>

#include "boldcast/affine.h"
#include "boldcast/error.h"
#include "boldcast/vdb_io.h"
#include "boldcast/volume.h"
#include "test_paths.h"

namespace {

using namespace boldcast;
namespace fs = std::filesystem;

// ---------------------------------------------------------------- helpers

std::vector<uint8_t> readFileBytes(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    REQUIRE(in.good());
    return std::vector<uint8_t>((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void writeText(const std::string& path, const std::string& text) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out << text;
    REQUIRE(out.good());
}

uint32_t bits(float x) {
    uint32_t u = 0;
    std::memcpy(&u, &x, sizeof u);
    return u;
}

// An oblique, sheared, left-handed (i flipped) affine with awkward values.
Mat4 obliqueAffine() {
    const double a = 0.37, b = -0.21;
    const double ca = std::cos(a), sa = std::sin(a), cb = std::cos(b), sb = std::sin(b);
    // R = Rz(a) * Rx(b), S = diag(-1.7, 2.3, 3.1) with an i->j shear of 0.15.
    const double r[3][3] = {{ca, -sa * cb, sa * sb}, {sa, ca * cb, -ca * sb}, {0.0, sb, cb}};
    const double s[3][3] = {{-1.7, 0.15, 0.0}, {0.0, 2.3, 0.0}, {0.0, 0.0, 3.1}};
    Mat4 m = identity4();
    for (size_t i = 0; i < 3; ++i)
        for (size_t j = 0; j < 3; ++j) {
            double v = 0.0;
            for (size_t k = 0; k < 3; ++k) v += r[i][k] * s[k][j];
            m[i][j] = v;
        }
    m[0][3] = 90.123456789;
    m[1][3] = -126.3;
    m[2][3] = -72.0000001;
    return m;
}

// Diagonal with values whose (s + t) - t is not s: OpenVDB simplifies this to a
// ScaleTranslateMap and would round the scales' last bits.
Mat4 awkwardDiagonalAffine() {
    Mat4 m = identity4();
    m[0][0] = 0.1;
    m[1][1] = -0.7;  // flipped j
    m[2][2] = 1.3;
    m[0][3] = 123.456;
    m[1][3] = -91.37;
    m[2][3] = 7.77;
    return m;
}

// Deterministic pseudo-random values: a mix of zeros, negatives, positives and
// a sprinkling of special values.
FloatVolume syntheticVolume(std::array<int64_t, 3> dims, const Mat4& affine, uint32_t seed) {
    Grid g;
    g.dims = dims;
    g.indexToWorld = affine;
    FloatVolume v(g);
    uint32_t state = seed * 2654435761u + 12345u;
    auto next = [&state] {
        state = state * 1664525u + 1013904223u;
        return state >> 8;
    };
    for (float& x : v.voxels) {
        const uint32_t r = next();
        if (r % 5 < 2) {
            x = 0.0f;
        } else {
            x = (static_cast<float>(next() % 200001) - 100000.0f) / 997.0f;
        }
    }
    const float specials[] = {std::numeric_limits<float>::quiet_NaN(),
                              -0.0f,
                              std::numeric_limits<float>::infinity(),
                              -std::numeric_limits<float>::infinity(),
                              std::numeric_limits<float>::max(),
                              std::numeric_limits<float>::lowest(),
                              std::numeric_limits<float>::min(),
                              std::numeric_limits<float>::denorm_min(),
                              -std::numeric_limits<float>::denorm_min(),
                              1.0f,
                              -1.0f};
    size_t at = seed % 7;
    for (float s : specials) {
        v.voxels[at % v.voxels.size()] = s;
        at += 13;
    }
    return v;
}

// What the reader gives back for each rule (see vdb_io.h).
float expectedActivity(float x) { return (std::isnan(x) || x == 0.0f) ? 0.0f : x; }
float expectedStructural(float x, float activeAbove) {
    if (!(x > activeAbove)) return 0.0f;
    return x == 0.0f ? 0.0f : x;
}

uint64_t countActivity(const FloatVolume& v) {
    uint64_t n = 0;
    for (float x : v.voxels) n += (!std::isnan(x) && x != 0.0f) ? 1 : 0;
    return n;
}
uint64_t countStructural(const FloatVolume& v, float activeAbove) {
    uint64_t n = 0;
    for (float x : v.voxels) n += (x > activeAbove) ? 1 : 0;
    return n;
}

template <class Rule>
void requireVoxelsMatch(const FloatVolume& original, const FloatVolume& back, Rule rule) {
    REQUIRE(back.grid.dims == original.grid.dims);
    REQUIRE(back.voxels.size() == original.voxels.size());
    size_t mismatches = 0;
    for (size_t n = 0; n < original.voxels.size(); ++n)
        if (bits(back.voxels[n]) != bits(rule(original.voxels[n]))) {
            if (mismatches++ < 5)
                UNSCOPED_INFO("voxel " << n << ": wrote " << original.voxels[n] << ", read " << back.voxels[n]);
        }
    REQUIRE(mismatches == 0);
}

void requireSameAffine(const Mat4& a, const Mat4& b) {
    for (size_t r = 0; r < 4; ++r)
        for (size_t c = 0; c < 4; ++c) {
            INFO("element " << r << "," << c);
            REQUIRE(a[r][c] == b[r][c]);
        }
}

openvdb::GridPtrVecPtr openGrids(const std::string& path, openvdb::MetaMap::Ptr* meta = nullptr) {
    openvdb::initialize();
    openvdb::io::File f(path);
    f.open(false);
    openvdb::GridPtrVecPtr grids = f.getGrids();
    if (meta) *meta = f.getMetadata();
    f.close();
    return grids;
}

openvdb::FloatGrid::Ptr findGrid(const openvdb::GridPtrVecPtr& grids, const std::string& name) {
    for (const auto& g : *grids)
        if (g->getName() == name) {
            auto fg = openvdb::gridPtrCast<openvdb::FloatGrid>(g);
            REQUIRE(fg);
            return fg;
        }
    FAIL("no grid named " << name);
    return nullptr;
}

std::string runCommand(const std::string& command, int& status) {
    std::string out;
    FILE* p = popen(command.c_str(), "r");
    REQUIRE(p != nullptr);
    char buf[4096];
    size_t n;
    while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
    status = pclose(p);
    return out;
}

bool noTemporaries(const std::string& dir) {
    for (const auto& e : fs::directory_iterator(dir))
        if (e.path().filename().string().find(".tmp-") != std::string::npos) return false;
    return true;
}

Json sampleProvenance() {
    Json p = Json::object();
    p.set("tool", "boldcast");
    p.set("input", "sub-01_task-rest_bold.nii.gz");
    Json steps = Json::array();
    steps.push("motion-correct");
    steps.push("z-score");
    p.set("steps", steps);
    p.set("tr", 2.0);
    return p;
}

struct Scene {
    FloatVolume structural;
    float activeAbove = 0.0f;
    std::vector<FloatVolume> steps;
    std::vector<int64_t> times;
    std::vector<double> seconds;
};

Scene makeScene(std::array<int64_t, 3> dims, const Mat4& affine, float activeAbove, int nSteps) {
    Scene s;
    s.structural = syntheticVolume(dims, affine, 1);
    s.activeAbove = activeAbove;
    for (int t = 0; t < nSteps; ++t) {
        s.steps.push_back(syntheticVolume(dims, affine, 100u + static_cast<uint32_t>(t)));
        s.times.push_back(t * 3);  // gaps allowed
        s.seconds.push_back(t * 3 * 2.0 + 0.25);
    }
    return s;
}

void writeScene(const Scene& s, const std::string& path, const Json& provenance) {
    VdbWriter w(path, provenance);
    w.setStructural(s.structural, s.activeAbove);
    for (size_t n = 0; n < s.steps.size(); ++n) w.addActivityStep(s.times[n], s.seconds[n], s.steps[n]);
    w.write();
}

void requireSceneRoundTrips(const Scene& s, const std::string& path, const Json& provenance) {
    const VdbContent c = readVdb(path);
    REQUIRE(c.provenance == provenance);
    REQUIRE(c.hasStructural);
    REQUIRE(c.structural.grid.dims == s.structural.grid.dims);
    requireSameAffine(c.structural.grid.indexToWorld, s.structural.grid.indexToWorld);
    REQUIRE(c.structural.grid == s.structural.grid);
    const float thr = s.activeAbove;
    requireVoxelsMatch(s.structural, c.structural, [thr](float x) { return expectedStructural(x, thr); });
    REQUIRE(c.activity.size() == s.steps.size());
    for (size_t n = 0; n < s.steps.size(); ++n) {
        INFO("step " << n);
        REQUIRE(c.activity[n].timeIndex == s.times[n]);
        REQUIRE(c.activity[n].timeSeconds == s.seconds[n]);
        REQUIRE(c.activity[n].volume.grid == s.steps[n].grid);
        requireVoxelsMatch(s.steps[n], c.activity[n].volume, expectedActivity);
    }
}

}  // namespace

// ---------------------------------------------------------------- names

TEST_CASE("vdb: activity grid and sequence file names", "[vdb]") {
    CHECK(vdbActivityGridName(0) == "activity_0000");
    CHECK(vdbActivityGridName(7) == "activity_0007");
    CHECK(vdbActivityGridName(9999) == "activity_9999");
    CHECK(vdbActivityGridName(12345) == "activity_12345");
    CHECK(vdbSequenceFileName(0) == "activity_0001.vdb");
    CHECK(vdbSequenceFileName(41) == "activity_0042.vdb");
    CHECK(vdbSequenceFileName(9999) == "activity_10000.vdb");
}

// ---------------------------------------------------------------- round trips

TEST_CASE("vdb: 7x5x3 oblique sheared flipped round trip is exact", "[vdb]") {
    const std::string dir = test::scratchDir("vdb_roundtrip_small");
    const std::string path = dir + "/small.vdb";
    const Json prov = sampleProvenance();
    const Scene s = makeScene({7, 5, 3}, obliqueAffine(), 0.5f, 3);
    writeScene(s, path, prov);
    requireSceneRoundTrips(s, path, prov);
    CHECK(noTemporaries(dir));
}

TEST_CASE("vdb: 33x17x9 round trip with an awkward diagonal affine is exact", "[vdb]") {
    const std::string dir = test::scratchDir("vdb_roundtrip_medium");
    const std::string path = dir + "/medium.vdb";
    const Json prov = sampleProvenance();
    Scene s = makeScene({33, 17, 9}, awkwardDiagonalAffine(), -3.0f, 4);
    // Constant blocks covering whole 8^3 leaves, so that pruning makes tiles.
    for (int64_t k = 0; k < 8; ++k)
        for (int64_t j = 0; j < 16; ++j)
            for (int64_t i = 8; i < 24; ++i) {
                s.structural.at(i, j, k) = 42.5f;
                s.steps[1].at(i, j, k) = -7.25f;
                s.steps[2].at(i, j, k) = 0.0f;  // a whole empty region
            }
    writeScene(s, path, prov);
    requireSceneRoundTrips(s, path, prov);

    // Tiles were made: fewer leaves than 8^3 blocks the active voxels touch.
    const auto grids = openGrids(path);
    const auto structural = findGrid(grids, "structural");
    CHECK(structural->tree().activeTileCount() > 0);
    CHECK(structural->tree().leafCount() < 5u * 3u * 2u);
    const auto step1 = findGrid(grids, vdbActivityGridName(3));
    CHECK(step1->tree().activeTileCount() > 0);
}

TEST_CASE("vdb: an all-zero activity step and a negative threshold round trip", "[vdb]") {
    const std::string dir = test::scratchDir("vdb_roundtrip_edge");
    const std::string path = dir + "/edge.vdb";
    Grid g;
    g.dims = {5, 1, 3};
    g.indexToWorld = obliqueAffine();
    FloatVolume empty(g, 0.0f);
    FloatVolume structural(g, 0.0f);  // every voxel 0 > -1: active, value 0
    structural.at(1, 0, 1) = -0.0f;
    structural.at(2, 0, 2) = -5.0f;  // <= activeAbove: comes back 0, inactive
    VdbWriter w(path, Json());
    w.setStructural(structural, -1.0f);
    w.addActivityStep(0, 0.0, empty);
    w.write();
    const VdbContent c = readVdb(path);
    REQUIRE(c.provenance.isNull());
    REQUIRE(c.hasStructural);
    REQUIRE(c.activity.size() == 1);
    requireVoxelsMatch(empty, c.activity[0].volume, expectedActivity);
    requireVoxelsMatch(structural, c.structural, [](float x) { return expectedStructural(x, -1.0f); });
    CHECK(bits(c.structural.at(1, 0, 1)) == bits(0.0f));  // -0.0 stored as +0.0

    const auto grids = openGrids(path);
    CHECK(findGrid(grids, "structural")->activeVoxelCount() == 14);
    CHECK(findGrid(grids, "activity_0000")->activeVoxelCount() == 0);
}

TEST_CASE("vdb: structural only and activity only files", "[vdb]") {
    const std::string dir = test::scratchDir("vdb_partial");
    const Scene s = makeScene({7, 5, 3}, obliqueAffine(), 0.0f, 2);
    {
        VdbWriter w(dir + "/structural_only.vdb", Json("p"));
        w.setStructural(s.structural, 0.0f);
        w.write();
        const VdbContent c = readVdb(dir + "/structural_only.vdb");
        CHECK(c.hasStructural);
        CHECK(c.activity.empty());
        CHECK(c.provenance == Json("p"));
    }
    {
        VdbWriter w(dir + "/activity_only.vdb", Json());
        w.addActivityStep(5, 10.0, s.steps[0]);
        w.addActivityStep(6, 12.0, s.steps[1]);
        w.write();
        const VdbContent c = readVdb(dir + "/activity_only.vdb");
        CHECK_FALSE(c.hasStructural);
        REQUIRE(c.activity.size() == 2);
        CHECK(c.activity[0].timeIndex == 5);
        CHECK(c.activity[1].timeIndex == 6);
        CHECK(c.activity[1].timeSeconds == 12.0);
    }
}

// ---------------------------------------------------------------- what OpenVDB sees

TEST_CASE("vdb: grids, classes, active voxel counts and metadata as OpenVDB reads them", "[vdb]") {
    const std::string dir = test::scratchDir("vdb_grids");
    const std::string path = dir + "/scene.vdb";
    const Json prov = sampleProvenance();
    const Scene s = makeScene({33, 17, 9}, obliqueAffine(), 1.5f, 3);
    writeScene(s, path, prov);

    openvdb::MetaMap::Ptr meta;
    const auto grids = openGrids(path, &meta);
    REQUIRE(grids->size() == 4);
    REQUIRE(meta);
    auto provMeta = meta->getMetadata<openvdb::StringMetadata>("boldcast_provenance");
    REQUIRE(provMeta);
    CHECK(provMeta->value() == prov.dump());
    auto version = meta->getMetadata<openvdb::StringMetadata>("boldcast_version");
    REQUIRE(version);
    CHECK_FALSE(version->value().empty());

    const auto structural = findGrid(grids, "structural");
    CHECK(structural->activeVoxelCount() == countStructural(s.structural, 1.5f));
    for (size_t n = 0; n < s.steps.size(); ++n) {
        const std::string name = vdbActivityGridName(s.times[n]);
        INFO(name);
        const auto g = findGrid(grids, name);
        CHECK(g->activeVoxelCount() == countActivity(s.steps[n]));
        auto ti = g->getMetadata<openvdb::Int64Metadata>("time_index");
        REQUIRE(ti);
        CHECK(ti->value() == s.times[n]);
        auto ts = g->getMetadata<openvdb::DoubleMetadata>("time_seconds");
        REQUIRE(ts);
        CHECK(ts->value() == s.seconds[n]);
    }
    for (const auto& base : *grids) {
        INFO(base->getName());
        CHECK(base->getGridClass() == openvdb::GRID_FOG_VOLUME);
        const auto g = openvdb::gridPtrCast<openvdb::FloatGrid>(base);
        REQUIRE(g);
        CHECK(bits(g->background()) == bits(0.0f));
        auto dims = g->getMetadata<openvdb::Vec3IMetadata>("dims");
        REQUIRE(dims);
        CHECK(dims->value() == openvdb::Vec3i(33, 17, 9));
        // Minimal tree: no inactive voxel holds anything but the background,
        // and no leaf is uniform (it would have been pruned to a tile).
        for (auto it = g->tree().cbeginLeaf(); it; ++it) {
            CHECK_FALSE(it->isEmpty());
            float first = 0.0f;
            bool state = false;
            CHECK_FALSE(it->isConstant(first, state));
        }
        for (auto it = g->cbeginValueOff(); it; ++it) CHECK(*it == 0.0f);
    }
}

TEST_CASE("vdb: grid transforms equal the affine for oblique, sheared, flipped grids", "[vdb]") {
    const std::string dir = test::scratchDir("vdb_transform");
    const Mat4 affines[] = {obliqueAffine(), awkwardDiagonalAffine()};
    int which = 0;
    for (const Mat4& a : affines) {
        INFO("affine " << which);
        const std::string path = dir + "/t" + std::to_string(which++) + ".vdb";
        Grid g;
        g.dims = {7, 5, 3};
        g.indexToWorld = a;
        FloatVolume v(g, 1.0f);
        VdbWriter w(path, Json());
        w.setStructural(v, 0.0f);
        w.addActivityStep(0, 0.0, v);
        w.write();

        const auto grids = openGrids(path);
        for (const auto& base : *grids) {
            INFO(base->getName());
            const openvdb::math::Transform& t = base->transform();
            REQUIRE(t.isLinear());
            // Voxel centres at integer index coordinates, as in NIfTI: (0,0,0) is the translation.
            const std::array<Vec3, 6> samples = {
                Vec3{0, 0, 0}, Vec3{1, 0, 0}, Vec3{0, 1, 0}, Vec3{0, 0, 1}, Vec3{6, 4, 2}, Vec3{-2.5, 3.25, 17.75}};
            for (const Vec3& p : samples) {
                const Vec3 expect = transformPoint(a, p);
                const openvdb::Vec3d got = t.indexToWorld(openvdb::Vec3d(p[0], p[1], p[2]));
                for (int d = 0; d < 3; ++d) CHECK(std::fabs(got[d] - expect[static_cast<size_t>(d)]) < 1e-9);
                const openvdb::Vec3d idx = t.worldToIndex(openvdb::Vec3d(expect[0], expect[1], expect[2]));
                for (int d = 0; d < 3; ++d) CHECK(std::fabs(idx[d] - p[static_cast<size_t>(d)]) < 1e-9);
            }
            // The voxel (i, j, k) with OpenVDB's own index->world lands where our affine puts it.
            const openvdb::Vec3d c = t.indexToWorld(openvdb::Coord(6, 4, 2));
            const Vec3 e = transformPoint(a, Vec3{6, 4, 2});
            for (int d = 0; d < 3; ++d) CHECK(std::fabs(c[d] - e[static_cast<size_t>(d)]) < 1e-9);
        }
        const VdbContent back = readVdb(path);
        requireSameAffine(back.structural.grid.indexToWorld, a);
        requireSameAffine(back.activity.at(0).volume.grid.indexToWorld, a);
    }
}

TEST_CASE("vdb: vdbInfoJson describes every grid", "[vdb]") {
    const std::string dir = test::scratchDir("vdb_info");
    const std::string path = dir + "/scene.vdb";
    const Json prov = sampleProvenance();
    const Scene s = makeScene({7, 5, 3}, obliqueAffine(), 0.5f, 2);
    writeScene(s, path, prov);
    const Json info = vdbInfoJson(path);
    CHECK(info["file"].asString() == path);
    CHECK(info["format"].asString() == "OpenVDB");
    CHECK(info["provenance"] == prov);
    CHECK(info["metadata"]["boldcast_provenance"].asString() == prov.dump());
    const Json& grids = info["grids"];
    REQUIRE(grids.size() == 3);
    std::vector<std::string> names;
    for (const Json& g : grids.items()) {
        const std::string name = g["name"].asString();
        names.push_back(name);
        INFO(name);
        CHECK(g["value_type"].asString() == "float");
        CHECK(g["class"].asString() == openvdb::GridBase::gridClassToString(openvdb::GRID_FOG_VOLUME));
        const Json& t = g["transform"];
        REQUIRE(t.size() == 4);
        for (size_t r = 0; r < 4; ++r)
            for (size_t c = 0; c < 4; ++c) CHECK(std::fabs(t[r][c].asNumber() - obliqueAffine()[r][c]) < 1e-12);
        CHECK(g["metadata"]["dims"] == Json::arrayOf(std::array<int, 3>{7, 5, 3}));
        const Json& bbox = g["bbox"];
        REQUIRE(bbox.isObject());
        for (size_t d = 0; d < 3; ++d) {
            CHECK(bbox["min"][d].asInt() >= 0);
            CHECK(bbox["max"][d].asInt() < s.structural.grid.dims[d]);
        }
    }
    CHECK(names == std::vector<std::string>{"activity_0000", "activity_0003", "structural"});
    CHECK(static_cast<uint64_t>(grids[2]["active_voxel_count"].asInt()) == countStructural(s.structural, 0.5f));
    CHECK(static_cast<uint64_t>(grids[0]["active_voxel_count"].asInt()) == countActivity(s.steps[0]));
    CHECK(grids[1]["metadata"]["time_index"].asInt() == 3);
    CHECK(grids[1]["metadata"]["time_seconds"].asNumber() == s.seconds[1]);
    CHECK(info.dump(2).find("activity_0003") != std::string::npos);
}

TEST_CASE("vdb: vdb_print lists every grid of a written file", "[vdb]") {
    const std::string tool = BOLDCAST_VDB_PRINT;
    if (access(tool.c_str(), X_OK) != 0) {
        WARN(tool << " is missing (Debian package libopenvdb-tools): skipped");
        return;
    }
    const std::string dir = test::scratchDir("vdb_print");
    const std::string path = dir + "/scene.vdb";
    const Scene s = makeScene({7, 5, 3}, obliqueAffine(), 0.5f, 4);
    writeScene(s, path, sampleProvenance());
    int status = 0;
    const std::string out = runCommand(tool + " -l '" + path + "' 2>&1", status);
    INFO(out);
    REQUIRE(status == 0);
    CHECK(out.find("structural") != std::string::npos);
    for (int64_t t : s.times) CHECK(out.find(vdbActivityGridName(t)) != std::string::npos);
    CHECK(out.find("boldcast_provenance") != std::string::npos);
    CHECK(out.find("dims") != std::string::npos);
    CHECK(out.find("time_index") != std::string::npos);
}

// ---------------------------------------------------------------- sequences

TEST_CASE("vdb: the sequence writer writes one file per step, frame = t + 1", "[vdb]") {
    const std::string dir = test::scratchDir("vdb_sequence") + "/seq/nested";
    const Json prov = sampleProvenance();
    const Scene s = makeScene({7, 5, 3}, obliqueAffine(), 0.5f, 3);
    VdbSequenceWriter w(dir, prov);
    CHECK(w.writeStructural(s.structural, s.activeAbove) == dir + "/structural.vdb");
    const std::vector<int64_t> times = {0, 1, 9};
    for (size_t n = 0; n < s.steps.size(); ++n) {
        const std::string written = w.writeStep(times[n], 2.0 * static_cast<double>(times[n]), s.steps[n]);
        CHECK(written == dir + "/" + vdbSequenceFileName(times[n]));
        CHECK(fs::exists(written));  // written as it comes
    }
    std::vector<std::string> files;
    for (const auto& e : fs::directory_iterator(dir)) files.push_back(e.path().filename().string());
    std::sort(files.begin(), files.end());
    CHECK(files == std::vector<std::string>{"activity_0001.vdb", "activity_0002.vdb", "activity_0010.vdb",
                                            "structural.vdb"});

    const VdbContent st = readVdb(dir + "/structural.vdb");
    CHECK(st.hasStructural);
    CHECK(st.activity.empty());
    CHECK(st.provenance == prov);
    requireVoxelsMatch(s.structural, st.structural, [](float x) { return expectedStructural(x, 0.5f); });
    for (size_t n = 0; n < s.steps.size(); ++n) {
        const std::string path = dir + "/" + vdbSequenceFileName(times[n]);
        INFO(path);
        const auto grids = openGrids(path);
        REQUIRE(grids->size() == 1);
        CHECK((*grids)[0]->getName() == "activity");  // one animated grid for Blender/Houdini
        const VdbContent c = readVdb(path);
        CHECK_FALSE(c.hasStructural);
        CHECK(c.provenance == prov);
        REQUIRE(c.activity.size() == 1);
        CHECK(c.activity[0].timeIndex == times[n]);
        CHECK(c.activity[0].timeSeconds == 2.0 * static_cast<double>(times[n]));
        CHECK(c.activity[0].volume.grid == s.steps[n].grid);
        requireVoxelsMatch(s.steps[n], c.activity[0].volume, expectedActivity);
    }
    CHECK_THROWS_AS(w.writeStep(9, 0.0, s.steps[0]), FormatError);
    CHECK_THROWS_AS(w.writeStructural(s.structural, 0.5f), Error);
    CHECK(noTemporaries(dir));
}

// ---------------------------------------------------------------- determinism

TEST_CASE("vdb: rewriting the same content gives byte-identical files", "[vdb]") {
    const std::string dir = test::scratchDir("vdb_determinism");
    const Json prov = sampleProvenance();
    const Scene s = makeScene({33, 17, 9}, obliqueAffine(), 0.5f, 3);
    writeScene(s, dir + "/a.vdb", prov);
    // OpenVDB 10 stamps each header with a random UUID (older versions seeded it
    // from the clock, so also cross a second boundary).
    std::this_thread::sleep_for(std::chrono::milliseconds(1100));
    writeScene(s, dir + "/b.vdb", prov);
    const auto a = readFileBytes(dir + "/a.vdb");
    const auto b = readFileBytes(dir + "/b.vdb");
    REQUIRE(a.size() == b.size());
    CHECK(a == b);
    // Overwriting in place gives the same bytes again.
    writeScene(s, dir + "/a.vdb", prov);
    CHECK(readFileBytes(dir + "/a.vdb") == a);

    // Different content gives a different header UUID (it is derived from the content).
    Scene other = s;
    other.steps[0].voxels[3] += 1.0f;
    writeScene(other, dir + "/c.vdb", prov);
    openvdb::initialize();
    openvdb::io::File fa(dir + "/a.vdb"), fc(dir + "/c.vdb");
    fa.open(false);
    fc.open(false);
    CHECK(fa.getUniqueTag() != fc.getUniqueTag());
    CHECK(fa.getUniqueTag().size() == 36);

    // Sequence files too.
    VdbSequenceWriter w1(dir + "/seq1", prov), w2(dir + "/seq2", prov);
    w1.writeStep(4, 8.0, s.steps[0]);
    w2.writeStep(4, 8.0, s.steps[0]);
    CHECK(readFileBytes(dir + "/seq1/activity_0005.vdb") == readFileBytes(dir + "/seq2/activity_0005.vdb"));
}

// ---------------------------------------------------------------- errors

namespace {

template <class F>
std::string errorMessage(F&& f) {
    try {
        f();
    } catch (const Error& e) {
        return e.what();
    }
    FAIL("no boldcast::Error thrown");
    return "";
}

void writeRawGrid(const std::string& path, openvdb::GridBase::Ptr grid) {
    openvdb::initialize();
    openvdb::io::File f(path);
    f.write(openvdb::GridPtrVec{std::move(grid)});
}

}  // namespace

TEST_CASE("vdb: overwriting a file leaves no temporary and the permissions of the umask", "[vdb]") {
    const std::string dir = test::scratchDir("vdb_atomic");
    const std::string path = dir + "/out.vdb";
    const Scene s = makeScene({7, 5, 3}, obliqueAffine(), 0.5f, 2);
    writeScene(s, path, sampleProvenance());
    const auto first = readFileBytes(path);
    Scene other = s;
    other.steps[1].voxels[2] += 1.0f;
    writeScene(other, path, sampleProvenance());
    CHECK(readFileBytes(path) != first);
    CHECK(readVdb(path).activity[1].volume.voxels[2] == other.steps[1].voxels[2]);
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
    CHECK(names == std::vector<std::string>{"out.vdb"});
    const mode_t mask = ::umask(0);
    ::umask(mask);
    struct stat st {};
    REQUIRE(::stat(path.c_str(), &st) == 0);
    CHECK((st.st_mode & 0777) == (0666 & ~mask));
}

TEST_CASE("vdb: reading a missing file or a non-VDB file fails naming the file", "[vdb]") {
    const std::string dir = test::scratchDir("vdb_errors_files");
    const std::string missing = dir + "/nope.vdb";
    std::string m = errorMessage([&] { readVdb(missing); });
    CHECK(m.find(missing) != std::string::npos);
    CHECK_THROWS_AS(readVdb(missing), IoError);
    CHECK_THROWS_AS(vdbInfoJson(missing), IoError);

    const std::string text = dir + "/text.vdb";
    writeText(text, "this is not a VDB file at all, just some text\n");
    m = errorMessage([&] { readVdb(text); });
    CHECK(m.find(text) != std::string::npos);
    CHECK(m.find("not an OpenVDB file") != std::string::npos);
    CHECK_THROWS_AS(readVdb(text), FormatError);
    CHECK_THROWS_AS(vdbInfoJson(text), FormatError);

    const std::string empty = dir + "/empty.vdb";
    writeText(empty, "");
    CHECK_THROWS_AS(readVdb(empty), FormatError);

    CHECK_THROWS_AS(readVdb(dir), IoError);  // a directory

    // A truncated real file: OpenVDB's exception comes out as a boldcast::Error naming the file.
    const std::string good = dir + "/good.vdb";
    const Scene s = makeScene({33, 17, 9}, obliqueAffine(), 0.5f, 2);
    writeScene(s, good, Json());
    auto bytes = readFileBytes(good);
    for (size_t keep : {size_t(60), bytes.size() / 2, bytes.size() - 9}) {
        INFO("kept " << keep << " of " << bytes.size() << " bytes");
        const std::string cut = dir + "/cut.vdb";
        {
            std::ofstream out(cut, std::ios::binary | std::ios::trunc);
            out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(keep));
        }
        m = errorMessage([&] { readVdb(cut); });
        CHECK(m.find(cut) != std::string::npos);
    }
}

TEST_CASE("vdb: wrong grid types, missing metadata and foreign files are errors naming file and grid", "[vdb]") {
    const std::string dir = test::scratchDir("vdb_errors_grids");
    openvdb::initialize();

    {  // No boldcast grids at all.
        const std::string path = dir + "/density.vdb";
        auto g = openvdb::FloatGrid::create(0.0f);
        g->setName("density");
        g->tree().setValue(openvdb::Coord(1, 2, 3), 1.0f);
        writeRawGrid(path, g);
        const std::string m = errorMessage([&] { readVdb(path); });
        CHECK(m.find(path) != std::string::npos);
        CHECK(m.find("no boldcast grids") != std::string::npos);
        // Any VDB file can still be described.
        const Json info = vdbInfoJson(path);
        REQUIRE(info["grids"].size() == 1);
        CHECK(info["grids"][0]["name"].asString() == "density");
        CHECK(info["grids"][0]["active_voxel_count"].asInt() == 1);
        CHECK(info["provenance"].isNull());
    }
    {  // A structural grid of the wrong value type.
        const std::string path = dir + "/int_structural.vdb";
        auto g = openvdb::Int32Grid::create(0);
        g->setName("structural");
        g->insertMeta("dims", openvdb::Vec3IMetadata(openvdb::Vec3i(4, 4, 4)));
        writeRawGrid(path, g);
        const std::string m = errorMessage([&] { readVdb(path); });
        CHECK(m.find(path) != std::string::npos);
        CHECK(m.find("grid structural") != std::string::npos);
        CHECK(m.find("FloatGrid") != std::string::npos);
        CHECK_THROWS_AS(readVdb(path), FormatError);
    }
    {  // Missing dims.
        const std::string path = dir + "/no_dims.vdb";
        auto g = openvdb::FloatGrid::create(0.0f);
        g->setName("activity_0002");
        g->insertMeta("time_index", openvdb::Int64Metadata(2));
        g->insertMeta("time_seconds", openvdb::DoubleMetadata(4.0));
        writeRawGrid(path, g);
        const std::string m = errorMessage([&] { readVdb(path); });
        CHECK(m.find(path) != std::string::npos);
        CHECK(m.find("grid activity_0002") != std::string::npos);
        CHECK(m.find("dims") != std::string::npos);
        CHECK_THROWS_AS(readVdb(path), FormatError);
    }
    {  // Missing time metadata.
        const std::string path = dir + "/no_time.vdb";
        auto g = openvdb::FloatGrid::create(0.0f);
        g->setName("activity");
        g->insertMeta("dims", openvdb::Vec3IMetadata(openvdb::Vec3i(4, 4, 4)));
        writeRawGrid(path, g);
        const std::string m = errorMessage([&] { readVdb(path); });
        CHECK(m.find("grid activity") != std::string::npos);
        CHECK(m.find("time_index") != std::string::npos);
    }
    {  // Active voxels outside dims.
        const std::string path = dir + "/outside.vdb";
        auto g = openvdb::FloatGrid::create(0.0f);
        g->setName("structural");
        g->insertMeta("dims", openvdb::Vec3IMetadata(openvdb::Vec3i(4, 4, 4)));
        g->tree().setValue(openvdb::Coord(4, 0, 0), 1.0f);
        writeRawGrid(path, g);
        const std::string m = errorMessage([&] { readVdb(path); });
        CHECK(m.find("grid structural") != std::string::npos);
        CHECK(m.find("outside dims") != std::string::npos);
    }
    {  // dims of the wrong metadata type.
        const std::string path = dir + "/dims_type.vdb";
        auto g = openvdb::FloatGrid::create(0.0f);
        g->setName("structural");
        g->insertMeta("dims", openvdb::StringMetadata("4 4 4"));
        writeRawGrid(path, g);
        const std::string m = errorMessage([&] { readVdb(path); });
        CHECK(m.find("grid structural: dims") != std::string::npos);
    }
}

TEST_CASE("vdb: writer input errors leave no output", "[vdb]") {
    const std::string dir = test::scratchDir("vdb_errors_writer");
    const std::string path = dir + "/out.vdb";
    const Scene s = makeScene({7, 5, 3}, obliqueAffine(), 0.5f, 2);
    {
        VdbWriter w(path, Json());
        FloatVolume bad = s.steps[0];
        bad.voxels.pop_back();
        const std::string m = errorMessage([&] { w.addActivityStep(0, 0.0, bad); });
        CHECK(m.find(path) != std::string::npos);
        CHECK(m.find("activity_0000") != std::string::npos);
        w.addActivityStep(3, 6.0, s.steps[0]);
        CHECK_THROWS_AS(w.addActivityStep(3, 6.0, s.steps[1]), FormatError);  // not increasing
        CHECK_THROWS_AS(w.addActivityStep(2, 4.0, s.steps[1]), FormatError);
        CHECK_THROWS_AS(w.addActivityStep(4, std::nan(""), s.steps[1]), FormatError);
        CHECK_THROWS_AS(w.setStructural(s.structural, std::numeric_limits<float>::quiet_NaN()), FormatError);
        FloatVolume singular = s.structural;
        singular.grid.indexToWorld[3][0] = 1.0;  // not an affine
        CHECK_THROWS_AS(w.setStructural(singular, 0.5f), FormatError);
        w.setStructural(s.structural, 0.5f);
        CHECK_THROWS_AS(w.setStructural(s.structural, 0.5f), Error);
    }
    CHECK_FALSE(fs::exists(path));  // nothing is written before write()
    {
        VdbWriter w(path, Json());
        CHECK_THROWS_AS(w.write(), Error);  // nothing to write
    }
    CHECK_FALSE(fs::exists(path));
    {
        const std::string nowhere = dir + "/no/such/dir/out.vdb";
        VdbWriter w(nowhere, Json());
        w.addActivityStep(0, 0.0, s.steps[0]);
        const std::string m = errorMessage([&] { w.write(); });
        CHECK(m.find(nowhere) != std::string::npos);
        CHECK_THROWS_AS(w.write(), IoError);
        CHECK_FALSE(fs::exists(nowhere));
    }
    CHECK(noTemporaries(dir));
}

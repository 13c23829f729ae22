#include "bcv_common.h"

#include <cmath>
#include <cstring>

#include "boldcast/error.h"

namespace boldcast {

uint64_t bcvSectionAlignment(bcv::SectionKind kind) {
    return kind == bcv::SectionKind::Structural || kind == bcv::SectionKind::ActivityVolume ? bcv::kBulkAlign
                                                                                            : bcv::kSectionAlign;
}

const char* bcvKindName(uint32_t kind) {
    switch (static_cast<bcv::SectionKind>(kind)) {
        case bcv::SectionKind::Metadata: return "METADATA";
        case bcv::SectionKind::Structural: return "STRUCTURAL";
        case bcv::SectionKind::StructOctree: return "STRUCT_OCTREE";
        case bcv::SectionKind::ActivityInfo: return "ACTIVITY_INFO";
        case bcv::SectionKind::ActivityVolume: return "ACTIVITY_VOLUME";
        case bcv::SectionKind::ActivityUnion: return "ACTIVITY_UNION";
    }
    return "UNKNOWN";
}

std::string bcvSectionName(const bcv::SectionEntry& e) {
    std::string s = std::string("section ") + bcvKindName(e.kind);
    const auto k = static_cast<bcv::SectionKind>(e.kind);
    if (k == bcv::SectionKind::ActivityInfo || k == bcv::SectionKind::ActivityVolume) s += "[" + toString(e.index) + "]";
    return s;
}

void checkBcvGrid(const Grid& g, const std::string& path, const std::string& what) {
    const std::string dims = toString(g.dims[0]) + "x" + toString(g.dims[1]) + "x" + toString(g.dims[2]);
    for (int a = 0; a < 3; ++a)
        if (g.dims[a] < 1 || g.dims[a] > bcv::kMaxAxis)
            throw FormatError(path, what + ".dims", dims, "each axis must be 1.." + toString(bcv::kMaxAxis) + " voxels");
    if (g.voxelCount() > bcv::kMaxVoxels)
        throw FormatError(path, what + ".dims", dims, "more than 2^31 voxels");
    for (const auto& r : g.indexToWorld)
        for (double v : r)
            if (!std::isfinite(v)) throw FormatError(path, what + ".affine", toString(v), "not finite");
    inverseAffine(g.indexToWorld);  // throws when singular
}

Json gridJson(const Grid& g) {
    Json j = Json::object();
    j.set("dims", Json::arrayOf(g.dims));
    Json rows = Json::array();
    for (const auto& r : g.indexToWorld) rows.push(Json::arrayOf(r));
    j.set("affine", rows);
    return j;
}

Grid gridFromJson(const Json& j, const std::string& path, const std::string& what) {
    Grid g;
    const std::string base = "metadata." + what;
    // Each key is read under its own name, so a message says which field is wrong.
    auto field = [&](const char* key, auto&& read) {
        const Json* v = j.isObject() ? j.find(key) : nullptr;
        if (!v) throw FormatError(path, base + "." + key, "missing", "required");
        try {
            read(*v);
        } catch (const FormatError&) {
            throw;
        } catch (const Error& e) {
            throw FormatError(path, base + "." + key, v->dump(), e.what());
        }
    };
    field("dims", [&](const Json& dims) {
        if (!dims.isArray() || dims.size() != 3) throw Error("must be an array of 3 whole numbers");
        for (size_t a = 0; a < 3; ++a) g.dims[a] = dims[a].asInt();
    });
    field("affine", [&](const Json& rows) {
        if (!rows.isArray() || rows.size() != 4) throw Error("must be 4 rows of 4 numbers");
        for (size_t r = 0; r < 4; ++r) {
            if (!rows[r].isArray() || rows[r].size() != 4) throw Error("must be 4 rows of 4 numbers");
            for (size_t c = 0; c < 4; ++c) g.indexToWorld[r][c] = rows[r][c].asNumber();
        }
    });
    try {
        checkBcvGrid(g, path, base);
    } catch (const FormatError&) {
        throw;
    } catch (const Error& e) {
        throw FormatError(path, base + ".affine", "", e.what());
    }
    return g;
}

std::vector<uint8_t> encodeOctree(const MinMaxOctree& tree) {
    const size_t levels = tree.levels.size();
    size_t headerBytes = sizeof(bcv::OctreeHeader) + levels * sizeof(bcv::OctreeLevel);
    headerBytes = (headerBytes + 63) / 64 * 64;
    size_t total = headerBytes;
    std::vector<bcv::OctreeLevel> lv(levels);
    for (size_t l = 0; l < levels; ++l) {
        for (int a = 0; a < 3; ++a) lv[l].dims[a] = static_cast<uint32_t>(tree.dims[l][a]);
        lv[l].dataOffset = total;
        lv[l].count = tree.levels[l].size();
        total += (tree.levels[l].size() * sizeof(bcv::MinMax16) + 63) / 64 * 64;
    }
    std::vector<uint8_t> out(total, 0);
    bcv::OctreeHeader h{};
    h.brickSize = static_cast<uint32_t>(tree.brickSize);
    h.levelCount = static_cast<uint32_t>(levels);
    std::memcpy(out.data(), &h, sizeof h);
    std::memcpy(out.data() + sizeof h, lv.data(), levels * sizeof(bcv::OctreeLevel));
    for (size_t l = 0; l < levels; ++l)
        std::memcpy(out.data() + lv[l].dataOffset, tree.levels[l].data(), tree.levels[l].size() * sizeof(bcv::MinMax16));
    return out;
}

MinMaxOctree decodeOctree(const uint8_t* data, size_t size, const BrickGrid& bricks, const std::string& path) {
    const std::string field = "section STRUCT_OCTREE";
    if (size < sizeof(bcv::OctreeHeader)) throw FormatError(path, field, toString(size), "too small for its header");
    bcv::OctreeHeader h;
    std::memcpy(&h, data, sizeof h);
    if (static_cast<int>(h.brickSize) != bricks.brickSize)
        throw FormatError(path, field + " brick_size", toString(h.brickSize), "differs from the metadata's " + toString(bricks.brickSize));
    if (h.levelCount < 1 || h.levelCount > bcv::kMaxOctreeLevels)
        throw FormatError(path, field + " level_count", toString(h.levelCount), "must be 1.." + toString(bcv::kMaxOctreeLevels));
    if (sizeof h + h.levelCount * sizeof(bcv::OctreeLevel) > size)
        throw FormatError(path, field, toString(size), "too small for its level table");
    MinMaxOctree t;
    t.brickSize = bricks.brickSize;
    std::array<int64_t, 3> expect = bricks.bricks;
    for (uint32_t l = 0; l < h.levelCount; ++l) {
        bcv::OctreeLevel lv;
        std::memcpy(&lv, data + sizeof h + l * sizeof lv, sizeof lv);
        const std::string lf = field + " level " + toString(l);
        for (int a = 0; a < 3; ++a)
            if (lv.dims[a] != expect[a])
                throw FormatError(path, lf + " dims", toString(lv.dims[a]), "expected " + toString(expect[a]));
        const uint64_t count = static_cast<uint64_t>(expect[0]) * static_cast<uint64_t>(expect[1]) * static_cast<uint64_t>(expect[2]);
        if (lv.count != count) throw FormatError(path, lf + " count", toString(lv.count), "expected " + toString(count));
        if (lv.dataOffset > size || count * sizeof(bcv::MinMax16) > size - lv.dataOffset)
            throw FormatError(path, lf + " data_offset", toString(lv.dataOffset), "points outside the section");
        std::vector<bcv::MinMax16> v(count);
        std::memcpy(v.data(), data + lv.dataOffset, count * sizeof(bcv::MinMax16));
        t.dims.push_back(expect);
        t.levels.push_back(std::move(v));
        for (int a = 0; a < 3; ++a) expect[a] = (expect[a] + 1) / 2;
    }
    const auto& top = t.dims.back();
    if (top[0] != 1 || top[1] != 1 || top[2] != 1)
        throw FormatError(path, field + " level_count", toString(h.levelCount), "the top level is not a single node");
    return t;
}

}  // namespace boldcast

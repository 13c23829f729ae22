// `boldcast verify` invariants and `boldcast info` for .bcv files.
#include <algorithm>
#include <cstring>

#include "bcv_common.h"
#include "boldcast/bcv.h"
#include "boldcast/error.h"

namespace boldcast {

namespace {

template <class Q>
std::vector<bcv::ActivityBound> recomputeBounds(const BcvFile& f, const std::vector<VoxelBox>& fp, const uint8_t* q,
                                                float scale) {
    return activityBounds(fp, reinterpret_cast<const Q*>(q), f.functionalGrid().dims, scale);
}

std::string brickName(const BrickGrid& g, uint64_t b) {
    const int64_t bx = static_cast<int64_t>(b) % g.bricks[0];
    const int64_t by = (static_cast<int64_t>(b) / g.bricks[0]) % g.bricks[1];
    const int64_t bz = static_cast<int64_t>(b) / (g.bricks[0] * g.bricks[1]);
    return "brick (" + toString(bx) + "," + toString(by) + "," + toString(bz) + ")";
}

}  // namespace

void verifyBcvInvariants(const BcvFile& f) {
    const std::string& path = f.path();
    const BrickGrid& g = f.bricks();
    if (f.hasStructural()) {
        const MinMaxOctree& tree = f.structuralOctree();
        const uint8_t* v = f.structuralVoxels();
        const std::vector<bcv::MinMax16> actual = f.structuralType() == BcvStructuralType::UInt8
                                                      ? brickMinMax(v, g)
                                                      : brickMinMax(reinterpret_cast<const uint16_t*>(v), g);
        for (uint64_t b = 0; b < g.count(); ++b) {
            const auto s = tree.levels[0][b], a = actual[b];
            if (s.min > a.min || s.max < a.max)
                throw FormatError(path, "section STRUCT_OCTREE level 0 " + brickName(g, b),
                                  "[" + toString(s.min) + ", " + toString(s.max) + "]",
                                  "does not bound its voxels (with apron) [" + toString(a.min) + ", " + toString(a.max) + "]");
        }
        for (size_t l = 1; l < tree.levels.size(); ++l) {
            const auto& cd = tree.dims[l - 1];
            const auto& pd = tree.dims[l];
            for (int64_t z = 0; z < cd[2]; ++z)
                for (int64_t y = 0; y < cd[1]; ++y)
                    for (int64_t x = 0; x < cd[0]; ++x) {
                        const auto c = tree.levels[l - 1][static_cast<size_t>(x + cd[0] * (y + cd[1] * z))];
                        const auto p = tree.levels[l][static_cast<size_t>(x / 2 + pd[0] * (y / 2 + pd[1] * (z / 2)))];
                        if (p.min > c.min || p.max < c.max)
                            throw FormatError(path, "section STRUCT_OCTREE level " + toString(l),
                                              "node (" + toString(x / 2) + "," + toString(y / 2) + "," + toString(z / 2) + ")",
                                              "does not bound its child (" + toString(x) + "," + toString(y) + "," + toString(z) + ")");
                    }
        }
    }
    if (f.timesteps() == 0) return;
    const std::vector<VoxelBox> fp = activityFootprints(f.brickSpace(), g, f.functionalGrid());
    const bcv::ActivityBound* uni = f.unionBounds();
    std::vector<uint8_t> scratch;
    for (int64_t t = 0; t < f.timesteps(); ++t) {
        const bcv::StepInfo& info = f.stepInfo(t);
        const uint8_t* q = f.stepVolume(t, scratch);
        const auto actual = f.activityType() == BcvActivityType::Int16 ? recomputeBounds<int16_t>(f, fp, q, info.scale)
                                                                       : recomputeBounds<int8_t>(f, fp, q, info.scale);
        const bcv::ActivityBound* stored = f.stepBounds(t);
        const std::string sec = "section ACTIVITY_INFO[" + toString(t) + "]";
        float mx = 0, mn = 0;
        for (uint64_t b = 0; b < g.count(); ++b) {
            if (stored[b].posMax < actual[b].posMax || stored[b].negMin > actual[b].negMin)
                throw FormatError(path, sec + " " + brickName(g, b),
                                  "[" + toString(stored[b].negMin) + ", " + toString(stored[b].posMax) + "]",
                                  "does not bound the activity a sample in the brick can see [" + toString(actual[b].negMin) +
                                      ", " + toString(actual[b].posMax) + "]");
            if (uni[b].posMax < stored[b].posMax || uni[b].negMin > stored[b].negMin)
                throw FormatError(path, "section ACTIVITY_UNION " + brickName(g, b), "", "does not bound step " + toString(t));
            mx = std::max(mx, actual[b].posMax);
            mn = std::min(mn, actual[b].negMin);
        }
        if (info.maxValue < mx || info.minValue > mn)
            throw FormatError(path, sec + " max/min", toString(info.minValue) + ", " + toString(info.maxValue),
                              "does not bound the step's values " + toString(mn) + ", " + toString(mx));
    }
}

Json bcvInfoJson(const BcvFile& f) {
    const Json& m = f.metadata();
    Json j = Json::object();
    j.set("file", f.path());
    j.set("format", "bcv");
    j.set("version", toString(f.major()) + "." + toString(f.minor()));
    j.set("file_size", static_cast<unsigned long long>(f.fileSize()));
    if (f.hasStructural()) {
        Json s = gridJson(f.structuralGrid());
        s.set("dtype", f.structuralType() == BcvStructuralType::UInt8 ? "uint8" : "uint16");
        s.set("scale", f.structuralScale());
        s.set("offset", f.structuralOffset());
        s.set("brick_size", f.bricks().brickSize);
        s.set("brick_count", static_cast<unsigned long long>(f.bricks().count()));
        if (const Json* r = m["structural"].find("value_range")) s.set("value_range", *r);
        j.set("structural", s);
    }
    if (f.timesteps() > 0) {
        Json fu = gridJson(f.functionalGrid());
        fu.set("timesteps", static_cast<long long>(f.timesteps()));
        fu.set("tr_seconds", f.trSeconds());
        j.set("functional", fu);
        Json a = Json::object();
        const Json& ma = m["activity"];
        for (const char* k : {"mode", "units", "default_threshold", "floor_threshold"})
            a.set(k, ma.find(k) ? *ma.find(k) : Json());
        a.set("dtype", f.activityType() == BcvActivityType::Int16 ? "int16" : "int8");
        a.set("compressed", f.activityCodec() != bcv::Codec::None);
        a.set("codec", bcvCodecName(f.activityCodec()));
        for (const char* k : {"range", "stored_bytes", "raw_bytes", "inference"})
            if (const Json* v = ma.find(k)) a.set(k, *v);
        j.set("activity", a);
    }
    Json b = m["bricks"];
    j.set("bricks", b);
    Json secs = Json::array();
    for (const auto& e : f.sections()) {
        Json s = Json::object();
        s.set("kind", bcvKindName(e.kind));
        s.set("index", e.index);
        s.set("offset", static_cast<unsigned long long>(e.offset));
        s.set("size", static_cast<unsigned long long>(e.size));
        s.set("raw_size", static_cast<unsigned long long>(e.rawSize));
        s.set("codec", bcvCodecName(static_cast<bcv::Codec>(e.codec)));
        secs.push(s);
    }
    j.set("sections", secs);
    j.set("provenance", m.find("provenance") ? *m.find("provenance") : Json::object());
    return j;
}

}  // namespace boldcast

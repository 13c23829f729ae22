// The streaming .bcv writer.
#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "boldcast/atomic_file.h"
#include "bcv_common.h"
#include "boldcast/bcv.h"
#include "boldcast/error.h"
#include "codec.h"

namespace boldcast {

const char* bcvCodecName(bcv::Codec c) { return codecName(c); }
bcv::Codec bcvCodecFromName(const std::string& name) { return codecFromName(name); }

struct BcvWriter::Impl {
    std::string path;
    BcvWriteOptions options;
    AtomicFile file;
    std::vector<bcv::SectionEntry> table;

    bool hasStructural = false;
    Grid structGrid;
    BcvStructuralType structType = BcvStructuralType::UInt8;
    double structScale = 1.0, structOffset = 0.0, structMin = 0.0, structMax = 0.0;
    size_t octreeLevels = 0;

    bool begun = false;
    Grid funcGrid;
    int64_t timesteps = 0, written = 0;
    double tr = 0.0;
    BrickGrid bricks;
    std::vector<VoxelBox> footprints;
    std::vector<bcv::ActivityBound> unionBounds;
    float actMin = 0.0f, actMax = 0.0f;
    uint64_t storedBytes = 0, rawBytes = 0;
    bool finished = false;

    Impl(std::string p, BcvWriteOptions o) : path(std::move(p)), options(o), file(path) {
        bcv::FileHeader placeholder{};
        file.write(&placeholder, sizeof placeholder);
    }

    void writeSection(bcv::SectionKind kind, uint32_t index, const uint8_t* data, size_t size, uint64_t rawSize,
                      bcv::Codec codec) {
        file.align(bcvSectionAlignment(kind));
        bcv::SectionEntry e{};
        e.kind = static_cast<uint32_t>(kind);
        e.index = index;
        e.offset = file.position();
        e.size = size;
        e.rawSize = rawSize;
        e.codec = static_cast<uint32_t>(codec);
        e.crc32 = static_cast<uint32_t>(crc32_z(0L, data, size));
        file.write(data, size);
        table.push_back(e);
    }

    int level() const {
        if (options.compressionLevel) return options.compressionLevel;
        return options.codec == bcv::Codec::Lz4 ? 9 : 3;
    }
};

BcvWriter::BcvWriter(std::string path, BcvWriteOptions options)
    : impl_(std::make_unique<Impl>(std::move(path), options)) {
    if (options.brickSize < 2 || options.brickSize > 256)
        throw FormatError(impl_->path, "brick_size", toString(options.brickSize), "must be 2..256");
}

BcvWriter::~BcvWriter() = default;

void BcvWriter::setStructural(const FloatVolume& v) {
    Impl& w = *impl_;
    if (w.hasStructural || w.begun) throw Error(w.path + ": setStructural must come once, before beginActivity");
    checkBcvGrid(v.grid, w.path, "structural");
    if (v.voxels.size() != v.grid.voxelCount())
        throw Error(w.path + ": structural volume has " + toString(v.voxels.size()) + " voxels, its grid " +
                    toString(v.grid.voxelCount()));
    double mn = INFINITY, mx = -INFINITY;
    bool bytes = true;
    for (float f : v.voxels) {
        if (!std::isfinite(f)) throw Error(w.path + ": structural volume has a non-finite voxel (" + toString(f) + ")");
        mn = std::min<double>(mn, f);
        mx = std::max<double>(mx, f);
        bytes = bytes && f >= 0.0f && f <= 255.0f && f == std::floor(f);
    }
    w.hasStructural = true;
    w.structGrid = v.grid;
    w.structMin = mn;
    w.structMax = mx;
    const size_t n = v.voxels.size();
    w.bricks = BrickGrid(v.grid.dims, w.options.brickSize);
    std::vector<bcv::MinMax16> level0;
    if (bytes) {
        w.structType = BcvStructuralType::UInt8;
        w.structScale = 1.0;
        w.structOffset = 0.0;
        std::vector<uint8_t> q(n);
        for (size_t i = 0; i < n; ++i) q[i] = static_cast<uint8_t>(v.voxels[i]);
        w.writeSection(bcv::SectionKind::Structural, 0, q.data(), n, n, bcv::Codec::None);
        level0 = brickMinMax(q.data(), w.bricks);
    } else {
        w.structType = BcvStructuralType::UInt16;
        w.structOffset = mn;
        w.structScale = mx > mn ? (mx - mn) / 65535.0 : 1.0;
        std::vector<uint16_t> q(n);
        for (size_t i = 0; i < n; ++i)
            q[i] = static_cast<uint16_t>(std::clamp(std::lround((v.voxels[i] - mn) / w.structScale), 0L, 65535L));
        w.writeSection(bcv::SectionKind::Structural, 0, reinterpret_cast<const uint8_t*>(q.data()), n * 2, n * 2,
                       bcv::Codec::None);
        level0 = brickMinMax(q.data(), w.bricks);
    }
    const MinMaxOctree tree = buildOctree(w.bricks, std::move(level0));
    const std::vector<uint8_t> bytesOut = encodeOctree(tree);
    w.octreeLevels = tree.levels.size();
    w.writeSection(bcv::SectionKind::StructOctree, 0, bytesOut.data(), bytesOut.size(), bytesOut.size(), bcv::Codec::None);
}

void BcvWriter::beginActivity(const Grid& functional, int64_t timesteps, double trSeconds) {
    Impl& w = *impl_;
    if (w.begun) throw Error(w.path + ": beginActivity called twice");
    checkBcvGrid(functional, w.path, "functional");
    if (timesteps < 1 || timesteps > bcv::kMaxTimesteps)
        throw FormatError(w.path, "timesteps", toString(timesteps), "must be 1.." + toString(bcv::kMaxTimesteps));
    if (!std::isfinite(trSeconds) || trSeconds <= 0) throw FormatError(w.path, "tr_seconds", toString(trSeconds), "must be > 0");
    w.begun = true;
    w.funcGrid = functional;
    w.timesteps = timesteps;
    w.tr = trSeconds;
    if (!w.hasStructural) w.bricks = BrickGrid(functional.dims, w.options.brickSize);
    w.footprints = activityFootprints(w.hasStructural ? w.structGrid : w.funcGrid, w.bricks, functional);
    w.unionBounds.assign(w.bricks.count(), bcv::ActivityBound{0.0f, 0.0f});
}

namespace {

template <class Q>
void quantizeStep(const float* a, size_t n, float scale, std::vector<uint8_t>& out, bcv::StepInfo& info) {
    out.resize(n * sizeof(Q));
    Q* q = reinterpret_cast<Q*>(out.data());
    int qmax = 0, qmin = 0;
    uint32_t nonzero = 0;
    for (size_t i = 0; i < n; ++i) {
        const long v = std::lround(static_cast<double>(a[i]) / scale);
        q[i] = static_cast<Q>(v);
        qmax = std::max<int>(qmax, q[i]);
        qmin = std::min<int>(qmin, q[i]);
        nonzero += q[i] != 0;
    }
    info.maxValue = static_cast<float>(qmax) * scale;
    info.minValue = static_cast<float>(qmin) * scale;
    info.nonzero = nonzero;
}

}  // namespace

struct BcvEncodedStep::Data {
    bcv::StepInfo info{};
    std::vector<bcv::ActivityBound> bounds;
    std::vector<uint8_t> stored;  // compressed, or the raw quantized voxels
    uint64_t rawSize = 0;
    bcv::Codec codec = bcv::Codec::None;
};

BcvEncodedStep::BcvEncodedStep() = default;
BcvEncodedStep::~BcvEncodedStep() = default;
BcvEncodedStep::BcvEncodedStep(BcvEncodedStep&&) noexcept = default;
BcvEncodedStep& BcvEncodedStep::operator=(BcvEncodedStep&&) noexcept = default;

BcvEncodedStep BcvWriter::encodeStep(const float* activity) const {
    const Impl& w = *impl_;
    if (!w.begun) throw Error(w.path + ": encodeStep before beginActivity");
    const size_t n = w.funcGrid.voxelCount();
    double maxAbs = 0.0;
    for (size_t i = 0; i < n; ++i) {
        if (!std::isfinite(activity[i]))
            throw Error(w.path + ": an activity step has a non-finite voxel at index " + toString(i));
        maxAbs = std::max(maxAbs, std::fabs(static_cast<double>(activity[i])));
    }
    const bool wide = w.options.activityType == BcvActivityType::Int16;
    const double qmax = wide ? 32767.0 : 127.0;
    // The scale is a float in the file; derive q from that float so that the bounds below are exactly scale·q.
    const float scale = maxAbs > 0 ? static_cast<float>(maxAbs / qmax) * (1.0f + 1e-6f) : 1.0f;

    BcvEncodedStep e;
    e.data_ = std::make_unique<BcvEncodedStep::Data>();
    BcvEncodedStep::Data& d = *e.data_;
    std::vector<uint8_t> q;
    d.info.brickCount = static_cast<uint32_t>(w.bricks.count());
    d.info.scale = scale;
    if (wide) {
        quantizeStep<int16_t>(activity, n, scale, q, d.info);
        d.bounds = activityBounds(w.footprints, reinterpret_cast<const int16_t*>(q.data()), w.funcGrid.dims, scale);
    } else {
        quantizeStep<int8_t>(activity, n, scale, q, d.info);
        d.bounds = activityBounds(w.footprints, reinterpret_cast<const int8_t*>(q.data()), w.funcGrid.dims, scale);
    }
    d.rawSize = q.size();
    std::vector<uint8_t> z;
    if (w.options.codec != bcv::Codec::None) z = compressBlock(w.options.codec, q.data(), q.size(), w.level());
    if (w.options.codec != bcv::Codec::None && z.size() < q.size()) {
        d.stored = std::move(z);
        d.codec = w.options.codec;
    } else {
        // Incompressible steps (dense noise) are stored raw: zero-copy to read, no larger than the data.
        d.stored = std::move(q);
        d.codec = bcv::Codec::None;
    }
    return e;
}

void BcvWriter::addEncodedStep(BcvEncodedStep step, double timeSeconds) {
    Impl& w = *impl_;
    if (!w.begun) throw Error(w.path + ": addStep before beginActivity");
    if (w.written >= w.timesteps)
        throw Error(w.path + ": more time steps than the " + toString(w.timesteps) + " declared");
    if (!step.data_) throw Error(w.path + ": an empty encoded step");
    BcvEncodedStep::Data& d = *step.data_;
    d.info.timeIndex = static_cast<uint32_t>(w.written);
    d.info.timeSeconds = timeSeconds;
    std::vector<uint8_t> info(sizeof(bcv::StepInfo) + d.bounds.size() * sizeof(bcv::ActivityBound), 0);
    std::memcpy(info.data(), &d.info, sizeof d.info);
    std::memcpy(info.data() + sizeof d.info, d.bounds.data(), d.bounds.size() * sizeof(bcv::ActivityBound));
    for (size_t b = 0; b < d.bounds.size(); ++b) {
        w.unionBounds[b].posMax = std::max(w.unionBounds[b].posMax, d.bounds[b].posMax);
        w.unionBounds[b].negMin = std::min(w.unionBounds[b].negMin, d.bounds[b].negMin);
    }
    w.actMax = std::max(w.actMax, d.info.maxValue);
    w.actMin = std::min(w.actMin, d.info.minValue);
    const uint32_t t = static_cast<uint32_t>(w.written);
    w.writeSection(bcv::SectionKind::ActivityInfo, t, info.data(), info.size(), info.size(), bcv::Codec::None);
    w.writeSection(bcv::SectionKind::ActivityVolume, t, d.stored.data(), d.stored.size(), d.rawSize, d.codec);
    w.storedBytes += d.stored.size();
    w.rawBytes += d.rawSize;
    ++w.written;
}

void BcvWriter::addStep(const float* activity, double timeSeconds) {
    const Impl& w = *impl_;
    // Checked before encoding too, so an extra step fails fast rather than after the work.
    if (w.begun && w.written >= w.timesteps)
        throw Error(w.path + ": more time steps than the " + toString(w.timesteps) + " declared");
    addEncodedStep(encodeStep(activity), timeSeconds);
}

void BcvWriter::finish(const Json& extra) {
    Impl& w = *impl_;
    if (w.finished) throw Error(w.path + ": finish called twice");
    if (!w.hasStructural && !w.begun) throw Error(w.path + ": nothing to write (no structural volume, no activity)");
    if (w.begun && w.written != w.timesteps)
        throw Error(w.path + ": " + toString(w.written) + " of the " + toString(w.timesteps) + " declared time steps were written");
    if (!extra.isNull() && !extra.isObject()) throw Error(w.path + ": extra metadata must be a JSON object");
    if (w.begun)
        w.writeSection(bcv::SectionKind::ActivityUnion, 0, reinterpret_cast<const uint8_t*>(w.unionBounds.data()),
                       w.unionBounds.size() * sizeof(bcv::ActivityBound),
                       w.unionBounds.size() * sizeof(bcv::ActivityBound), bcv::Codec::None);

    Json meta = Json::object();
    meta.set("format", "bcv");
    meta.set("version", toString(bcv::kMajor) + "." + toString(bcv::kMinor));
    if (w.hasStructural) {
        Json s = gridJson(w.structGrid);
        s.set("dtype", w.structType == BcvStructuralType::UInt8 ? "uint8" : "uint16");
        s.set("scale", w.structScale);
        s.set("offset", w.structOffset);
        s.set("value_range", Json::arrayOf(std::vector<double>{w.structMin, w.structMax}));
        meta.set("structural", s);
    }
    if (w.begun) {
        Json f = gridJson(w.funcGrid);
        f.set("timesteps", static_cast<long long>(w.timesteps));
        f.set("tr_seconds", w.tr);
        meta.set("functional", f);
    }
    Json b = Json::object();
    b.set("grid", w.hasStructural ? "structural" : "functional");
    b.set("brick_size", w.bricks.brickSize);
    b.set("dims", Json::arrayOf(w.bricks.bricks));
    b.set("count", static_cast<unsigned long long>(w.bricks.count()));
    if (w.hasStructural) b.set("octree_levels", static_cast<unsigned long long>(w.octreeLevels));
    meta.set("bricks", b);
    if (w.begun) {
        Json a = Json::object();
        a.set("dtype", w.options.activityType == BcvActivityType::Int16 ? "int16" : "int8");
        a.set("codec", codecName(w.options.codec));
        a.set("quantization", "per-step scale: value = scale * q");
        a.set("range", Json::arrayOf(std::vector<double>{w.actMin, w.actMax}));
        a.set("stored_bytes", static_cast<unsigned long long>(w.storedBytes));
        a.set("raw_bytes", static_cast<unsigned long long>(w.rawBytes));
        if (const Json* ea = extra.isObject() ? extra.find("activity") : nullptr) {
            if (!ea->isObject()) throw Error(w.path + ": extra metadata 'activity' must be an object");
            for (const auto& m : ea->members()) {
                // What the writer stored is described by the writer alone.
                if (a.has(m.first))
                    throw Error(w.path + ": extra metadata key 'activity." + m.first + "' is reserved by the writer");
                a.set(m.first, m.second);
            }
        }
        meta.set("activity", a);
    }
    if (extra.isObject())
        for (const auto& m : extra.members()) {
            if (m.first == "activity") continue;
            if (meta.has(m.first)) throw Error(w.path + ": extra metadata key '" + m.first + "' is reserved by the writer");
            meta.set(m.first, m.second);
        }
    const std::string text = meta.dump(2);
    w.writeSection(bcv::SectionKind::Metadata, 0, reinterpret_cast<const uint8_t*>(text.data()), text.size(),
                   text.size(), bcv::Codec::None);

    w.file.align(bcv::kSectionAlign);
    bcv::FileHeader h{};
    std::memcpy(h.magic, bcv::kMagic, 8);
    h.major = bcv::kMajor;
    h.minor = bcv::kMinor;
    h.headerSize = sizeof(bcv::FileHeader);
    h.tableOffset = w.file.position();
    h.sectionCount = static_cast<uint32_t>(w.table.size());
    h.sectionEntrySize = sizeof(bcv::SectionEntry);
    const size_t tableBytes = w.table.size() * sizeof(bcv::SectionEntry);
    h.tableCrc32 = static_cast<uint32_t>(crc32_z(0L, reinterpret_cast<const uint8_t*>(w.table.data()), tableBytes));
    h.fileSize = h.tableOffset + tableBytes;
    h.headerCrc32 = static_cast<uint32_t>(crc32_z(0L, reinterpret_cast<const uint8_t*>(&h), offsetof(bcv::FileHeader, headerCrc32)));
    w.file.write(w.table.data(), tableBytes);
    w.file.patch(0, &h, sizeof h);
    w.file.commit();
    w.finished = true;
}

}  // namespace boldcast

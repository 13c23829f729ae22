// The .bcv reader: mmap, validate header/table/metadata at open, verify each
// bulk section's checksum lazily on first use.
#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numeric>

#include "bcv_common.h"
#include "boldcast/bcv.h"
#include "boldcast/error.h"
#include "codec.h"
#include "mapped_file.h"

namespace boldcast {

namespace {

bool knownKind(uint32_t k) { return k >= 1 && k <= 6; }

double number(const Json& j, const char* key, const std::string& path, const std::string& where) {
    const Json* v = j.find(key);
    if (!v || !v->isNumber()) throw FormatError(path, "metadata." + where + "." + key, v ? v->dump() : "missing", "must be a number");
    return v->asNumber();
}

std::string text(const Json& j, const char* key, const std::string& path, const std::string& where) {
    const Json* v = j.find(key);
    if (!v || !v->isString()) throw FormatError(path, "metadata." + where + "." + key, v ? v->dump() : "missing", "must be a string");
    return v->asString();
}

}  // namespace

BcvFile::~BcvFile() = default;

namespace {

// A whole file, memory-mapped: every range is there.
class MappedBytes : public BcvBytes {
public:
    explicit MappedBytes(std::shared_ptr<const MappedFile> map) : map_(std::move(map)) {}
    uint64_t size() const override { return map_->size(); }
    const uint8_t* bytes(uint64_t offset, uint64_t size) const override {
        if (!has(offset, size)) throw BytesMissing(map_->path(), {offset, size});
        return map_->data() + offset;
    }
    bool has(uint64_t offset, uint64_t size) const override { return offset <= map_->size() && size <= map_->size() - offset; }
    void release(uint64_t, uint64_t) override {}

private:
    std::shared_ptr<const MappedFile> map_;
};

}  // namespace

std::shared_ptr<const BcvFile> BcvFile::open(const std::string& path) {
    return open(std::make_shared<MappedBytes>(MappedFile::open(path)), path);
}

std::shared_ptr<const BcvFile> BcvFile::open(std::shared_ptr<BcvBytes> bytes, const std::string& path) {
    std::shared_ptr<BcvFile> f(new BcvFile());
    f->path_ = path;
    f->size_ = bytes->size();
    f->bytes_ = std::move(bytes);

    if (f->size_ < sizeof(bcv::FileHeader))
        throw FormatError(path, "header", toString(f->size_) + " bytes", "file is too short for the 64-byte .bcv header");
    bcv::FileHeader h;
    const uint8_t* head = f->at(0, sizeof h);
    std::memcpy(&h, head, sizeof h);
    if (std::memcmp(h.magic, bcv::kMagic, 8) != 0)
        throw FormatError(path, "magic", "", "not a .bcv file (the first 8 bytes are not \\x89BCV\\r\\n\\x1a\\n)");
    const uint32_t hcrc = static_cast<uint32_t>(crc32_z(0L, head, offsetof(bcv::FileHeader, headerCrc32)));
    if (hcrc != h.headerCrc32)
        throw FormatError(path, "header_crc32", toString(h.headerCrc32), "header checksum mismatch (computed " + toString(hcrc) + "): the header is corrupt");
    if (h.major != bcv::kMajor)
        throw FormatError(path, "version", toString(h.major) + "." + toString(h.minor),
                          "this boldcast reads version " + toString(bcv::kMajor) + ".x files");
    f->major_ = h.major;
    f->minor_ = h.minor;
    if (h.headerSize != sizeof(bcv::FileHeader))
        throw FormatError(path, "header_size", toString(h.headerSize), "must be 64");
    if (h.sectionEntrySize != sizeof(bcv::SectionEntry))
        throw FormatError(path, "section_entry_size", toString(h.sectionEntrySize), "must be 64");
    if (h.fileSize != f->size_)
        throw FormatError(path, "file_size", toString(h.fileSize),
                          "the file is " + toString(f->size_) + " bytes (truncated, or bytes appended)");
    const uint64_t maxSections = f->size_ / sizeof(bcv::SectionEntry);
    if (h.sectionCount == 0 || h.sectionCount > maxSections)
        throw FormatError(path, "section_count", toString(h.sectionCount), "impossible for a file of this size");
    const uint64_t tableBytes = uint64_t(h.sectionCount) * sizeof(bcv::SectionEntry);
    if (h.tableOffset % bcv::kSectionAlign != 0 || h.tableOffset < sizeof h || h.tableOffset + tableBytes != f->size_)
        throw FormatError(path, "table_offset", toString(h.tableOffset), "the section table must fill the end of the file, 64-byte aligned");
    const uint8_t* table = f->at(h.tableOffset, tableBytes);
    const uint32_t tcrc = static_cast<uint32_t>(crc32_z(0L, table, tableBytes));
    if (tcrc != h.tableCrc32)
        throw FormatError(path, "table_crc32", toString(h.tableCrc32), "section table checksum mismatch (computed " + toString(tcrc) + ")");

    std::vector<bcv::SectionEntry> all(h.sectionCount);
    std::memcpy(all.data(), table, tableBytes);
    for (const auto& e : all) {
        const std::string name = bcvSectionName(e);
        if (!knownKind(e.kind)) {
            if (h.minor > bcv::kMinor) continue;  // a newer writer's section: skip it
            throw FormatError(path, "section kind", toString(e.kind), "unknown in version " + toString(h.major) + "." + toString(h.minor));
        }
        const uint64_t align = bcvSectionAlignment(static_cast<bcv::SectionKind>(e.kind));
        if (e.offset < sizeof h || e.offset % align != 0 || e.offset > h.tableOffset || e.size > h.tableOffset - e.offset)
            throw FormatError(path, name + " offset", toString(e.offset),
                              "must be " + toString(align) + "-byte aligned and lie between the header and the table (size " + toString(e.size) + ")");
        if (e.codec > static_cast<uint32_t>(bcv::Codec::Zstd)) throw FormatError(path, name + " codec", toString(e.codec), "unknown codec");
        // Only activity volumes may be compressed; every other kind is read in place.
        if (e.codec != 0 && e.kind != static_cast<uint32_t>(bcv::SectionKind::ActivityVolume))
            throw FormatError(path, name + " codec", toString(e.codec), "only ACTIVITY_VOLUME sections may be compressed");
        if (e.codec == 0 && e.rawSize != e.size)
            throw FormatError(path, name + " raw_size", toString(e.rawSize), "differs from the stored size " + toString(e.size) + " of an uncompressed section");
        f->sections_.push_back(e);
    }
    std::vector<size_t> order(f->sections_.size());
    std::iota(order.begin(), order.end(), size_t(0));
    std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return f->sections_[a].offset < f->sections_[b].offset; });
    for (size_t i = 1; i < order.size(); ++i) {
        const auto& p = f->sections_[order[i - 1]];
        const auto& c = f->sections_[order[i]];
        if (c.offset < p.offset + p.size)
            throw FormatError(path, bcvSectionName(c), "offset " + toString(c.offset), "overlaps " + bcvSectionName(p));
    }
    f->bytes_->setSections(f->sections_);
    f->verified_ = std::make_unique<std::atomic<bool>[]>(f->sections_.size());
    for (size_t i = 0; i < f->sections_.size(); ++i) f->verified_[i] = false;

    // Metadata: parsed (and so checksummed) now, since everything else depends on it.
    const size_t metaIndex = f->findSection(bcv::SectionKind::Metadata, 0);
    for (size_t i = 0; i < f->sections_.size(); ++i)
        if (i != metaIndex && f->sections_[i].kind == static_cast<uint32_t>(bcv::SectionKind::Metadata))
            throw FormatError(path, "section METADATA", "", "appears more than once");
    const uint8_t* mp = f->verified(metaIndex);
    f->meta_ = Json::parse(std::string(reinterpret_cast<const char*>(mp), f->sections_[metaIndex].size), path + ": section METADATA");
    const Json& m = f->meta_;
    if (!m.isObject()) throw FormatError(path, "section METADATA", "", "is not a JSON object");

    if (const Json* s = m.find("structural")) {
        f->hasStructural_ = true;
        f->structGrid_ = gridFromJson(*s, path, "structural");
        const std::string dt = text(*s, "dtype", path, "structural");
        if (dt == "uint8") f->structType_ = BcvStructuralType::UInt8;
        else if (dt == "uint16") f->structType_ = BcvStructuralType::UInt16;
        else throw FormatError(path, "metadata.structural.dtype", dt, "must be uint8 or uint16");
        f->structScale_ = number(*s, "scale", path, "structural");
        f->structOffset_ = number(*s, "offset", path, "structural");
        if (!(f->structScale_ > 0) || !std::isfinite(f->structScale_) || !std::isfinite(f->structOffset_))
            throw FormatError(path, "metadata.structural.scale", toString(f->structScale_), "must be finite and > 0");
        f->structSection_ = f->findSection(bcv::SectionKind::Structural, 0);
        const uint64_t want = f->structGrid_.voxelCount() * (f->structType_ == BcvStructuralType::UInt8 ? 1u : 2u);
        if (f->sections_[f->structSection_].rawSize != want || f->sections_[f->structSection_].codec != 0)
            throw FormatError(path, "section STRUCTURAL size", toString(f->sections_[f->structSection_].rawSize),
                              "expected " + toString(want) + " uncompressed bytes for the metadata's dims and dtype");
        f->octreeSection_ = f->findSection(bcv::SectionKind::StructOctree, 0);
    }
    const Json* func = m.find("functional");
    if (func) {
        f->funcGrid_ = gridFromJson(*func, path, "functional");
        const double t = number(*func, "timesteps", path, "functional");
        if (t < 1 || t > bcv::kMaxTimesteps || t != std::floor(t))
            throw FormatError(path, "metadata.functional.timesteps", toString(t), "must be a whole number 1.." + toString(bcv::kMaxTimesteps));
        f->timesteps_ = static_cast<int64_t>(t);
        f->tr_ = number(*func, "tr_seconds", path, "functional");
        if (!(f->tr_ > 0) || !std::isfinite(f->tr_)) throw FormatError(path, "metadata.functional.tr_seconds", toString(f->tr_), "must be > 0");
    }
    if (!f->hasStructural_ && !func) throw FormatError(path, "section METADATA", "", "describes neither a structural nor a functional grid");

    const Json* b = m.find("bricks");
    if (!b || !b->isObject()) throw FormatError(path, "metadata.bricks", "missing", "must be an object");
    const double bs = number(*b, "brick_size", path, "bricks");
    if (bs < 2 || bs > 256 || bs != std::floor(bs)) throw FormatError(path, "metadata.bricks.brick_size", toString(bs), "must be 2..256");
    f->bricks_ = BrickGrid(f->brickSpace().dims, static_cast<int>(bs));
    const double count = number(*b, "count", path, "bricks");
    if (count != static_cast<double>(f->bricks_.count()))
        throw FormatError(path, "metadata.bricks.count", toString(count), "expected " + toString(f->bricks_.count()) + " for the grid and brick size");

    if (func) {
        const Json* a = m.find("activity");
        if (!a || !a->isObject()) throw FormatError(path, "metadata.activity", "missing", "must be an object when there is a functional grid");
        const std::string dt = text(*a, "dtype", path, "activity");
        if (dt == "int16") f->actType_ = BcvActivityType::Int16;
        else if (dt == "int8") f->actType_ = BcvActivityType::Int8;
        else throw FormatError(path, "metadata.activity.dtype", dt, "must be int8 or int16");
        f->codec_ = codecFromName(text(*a, "codec", path, "activity"));
        const uint64_t infoBytes = sizeof(bcv::StepInfo) + f->bricks_.count() * sizeof(bcv::ActivityBound);
        const uint64_t volBytes = f->funcGrid_.voxelCount() * (f->actType_ == BcvActivityType::Int16 ? 2u : 1u);
        f->infoSection_.assign(static_cast<size_t>(f->timesteps_), SIZE_MAX);
        f->volumeSection_.assign(static_cast<size_t>(f->timesteps_), SIZE_MAX);
        for (size_t i = 0; i < f->sections_.size(); ++i) {
            const auto& e = f->sections_[i];
            const auto kind = static_cast<bcv::SectionKind>(e.kind);
            if (kind != bcv::SectionKind::ActivityInfo && kind != bcv::SectionKind::ActivityVolume) continue;
            if (e.index >= static_cast<uint64_t>(f->timesteps_))
                throw FormatError(path, bcvSectionName(e), "", "time step beyond the " + toString(f->timesteps_) + " in the metadata");
            auto& slot = kind == bcv::SectionKind::ActivityInfo ? f->infoSection_[e.index] : f->volumeSection_[e.index];
            if (slot != SIZE_MAX) throw FormatError(path, bcvSectionName(e), "", "appears more than once");
            slot = i;
            const uint64_t want = kind == bcv::SectionKind::ActivityInfo ? infoBytes : volBytes;
            if (e.rawSize != want)
                throw FormatError(path, bcvSectionName(e) + " raw_size", toString(e.rawSize), "expected " + toString(want));
        }
        for (int64_t t = 0; t < f->timesteps_; ++t) {
            if (f->infoSection_[t] == SIZE_MAX) throw FormatError(path, "section ACTIVITY_INFO[" + toString(t) + "]", "", "missing");
            if (f->volumeSection_[t] == SIZE_MAX) throw FormatError(path, "section ACTIVITY_VOLUME[" + toString(t) + "]", "", "missing");
        }
        f->unionSection_ = f->findSection(bcv::SectionKind::ActivityUnion, 0);
        if (f->sections_[f->unionSection_].size != f->bricks_.count() * sizeof(bcv::ActivityBound))
            throw FormatError(path, "section ACTIVITY_UNION size", toString(f->sections_[f->unionSection_].size),
                              "expected " + toString(f->bricks_.count() * sizeof(bcv::ActivityBound)));
    }
    return f;
}

size_t BcvFile::findSection(bcv::SectionKind kind, uint32_t index) const {
    for (size_t i = 0; i < sections_.size(); ++i)
        if (sections_[i].kind == static_cast<uint32_t>(kind) && sections_[i].index == index) return i;
    bcv::SectionEntry e{};
    e.kind = static_cast<uint32_t>(kind);
    e.index = index;
    throw FormatError(path_, bcvSectionName(e), "", "missing");
}

const uint8_t* BcvFile::verified(size_t i) const {
    const bcv::SectionEntry& e = sections_[i];
    const uint8_t* p = at(e.offset, e.size);
    if (!verified_[i].load(std::memory_order_acquire)) {
        const uint32_t crc = static_cast<uint32_t>(crc32_z(0L, p, e.size));
        if (crc != e.crc32)
            throw FormatError(path_, bcvSectionName(e), "", "checksum mismatch (stored " + toString(e.crc32) + ", computed " +
                                                              toString(crc) + "): the file is corrupt");
        verified_[i].store(true, std::memory_order_release);
    }
    return p;
}

const uint8_t* BcvFile::structuralVoxels() const {
    if (!hasStructural_) throw Error(path_ + ": has no structural volume");
    return verified(structSection_);
}

const MinMaxOctree& BcvFile::structuralOctree() const {
    if (!hasStructural_) throw Error(path_ + ": has no structural volume");
    std::call_once(octreeOnce_, [&] {
        const uint8_t* p = verified(octreeSection_);
        octree_ = decodeOctree(p, sections_[octreeSection_].size, bricks_, path_);
    });
    if (octree_.levels.empty()) throw FormatError(path_, "section STRUCT_OCTREE", "", "could not be decoded");
    return octree_;
}

const bcv::StepInfo& BcvFile::stepInfo(int64_t t) const {
    if (t < 0 || t >= timesteps_) throw Error(path_ + ": time step " + toString(t) + " outside 0.." + toString(timesteps_ - 1));
    const uint8_t* p = verified(infoSection_[static_cast<size_t>(t)]);
    const auto* info = reinterpret_cast<const bcv::StepInfo*>(p);
    const std::string name = "section ACTIVITY_INFO[" + toString(t) + "]";
    if (info->timeIndex != static_cast<uint32_t>(t)) throw FormatError(path_, name + " time_index", toString(info->timeIndex), "expected " + toString(t));
    if (info->brickCount != bricks_.count()) throw FormatError(path_, name + " brick_count", toString(info->brickCount), "expected " + toString(bricks_.count()));
    if (!(info->scale > 0) || !std::isfinite(info->scale)) throw FormatError(path_, name + " scale", toString(info->scale), "must be finite and > 0");
    return *info;
}

const bcv::ActivityBound* BcvFile::stepBounds(int64_t t) const {
    const uint8_t* info = reinterpret_cast<const uint8_t*>(&stepInfo(t));
    return reinterpret_cast<const bcv::ActivityBound*>(info + sizeof(bcv::StepInfo));
}

const bcv::ActivityBound* BcvFile::unionBounds() const {
    if (timesteps_ == 0) throw Error(path_ + ": has no activity");
    return reinterpret_cast<const bcv::ActivityBound*>(verified(unionSection_));
}

const uint8_t* BcvFile::stepVolume(int64_t t, std::vector<uint8_t>& scratch) const {
    if (t < 0 || t >= timesteps_) throw Error(path_ + ": time step " + toString(t) + " outside 0.." + toString(timesteps_ - 1));
    const bcv::SectionEntry& e = sections_[volumeSection_[static_cast<size_t>(t)]];
    const uint8_t* p = verified(volumeSection_[static_cast<size_t>(t)]);
    if (e.codec == 0) return p;
    scratch.resize(e.rawSize);
    decompressBlock(static_cast<bcv::Codec>(e.codec), p, e.size, scratch.data(), e.rawSize, path_, bcvSectionName(e));
    return scratch.data();
}

FloatVolume BcvFile::stepActivity(int64_t t) const {
    const float scale = stepInfo(t).scale;
    std::vector<uint8_t> scratch;
    const uint8_t* q = stepVolume(t, scratch);
    FloatVolume v(funcGrid_);
    const size_t n = v.voxels.size();
    if (actType_ == BcvActivityType::Int16) {
        for (size_t i = 0; i < n; ++i) {
            int16_t s;
            std::memcpy(&s, q + 2 * i, 2);
            v.voxels[i] = static_cast<float>(s) * scale;
        }
    } else {
        for (size_t i = 0; i < n; ++i) v.voxels[i] = static_cast<float>(static_cast<int8_t>(q[i])) * scale;
    }
    return v;
}

FloatVolume BcvFile::structuralVolume() const {
    const uint8_t* q = structuralVoxels();
    FloatVolume v(structGrid_);
    const size_t n = v.voxels.size();
    for (size_t i = 0; i < n; ++i) {
        double x;
        if (structType_ == BcvStructuralType::UInt8) {
            x = q[i];
        } else {
            uint16_t s;
            std::memcpy(&s, q + 2 * i, 2);
            x = s;
        }
        v.voxels[i] = static_cast<float>(structOffset_ + structScale_ * x);
    }
    return v;
}

void BcvFile::verifyChecksums() const {
    for (size_t i = 0; i < sections_.size(); ++i) verified(i);
    const uint8_t* data = at(0, size_);  // every byte, padding included
    bcv::FileHeader h;
    std::memcpy(&h, data, sizeof h);
    for (uint8_t r : h.reserved)
        if (r) throw FormatError(path_, "header reserved bytes", "", "must be zero");
    if (h.flags) throw FormatError(path_, "header flags", toString(h.flags), "must be zero in version 1.0");
    // Every byte outside the header, the sections and the table must be zero padding.
    std::vector<std::pair<uint64_t, uint64_t>> spans;
    std::vector<bcv::SectionEntry> all(h.sectionCount);
    std::memcpy(all.data(), data + h.tableOffset, all.size() * sizeof(bcv::SectionEntry));
    for (const auto& e : all) spans.push_back({e.offset, e.offset + e.size});
    for (const auto& e : all)
        for (uint8_t r : e.reserved)
            if (r) throw FormatError(path_, bcvSectionName(e) + " reserved bytes", "", "must be zero");
    std::sort(spans.begin(), spans.end());
    uint64_t at = sizeof h;
    spans.push_back({h.tableOffset, h.tableOffset});
    for (const auto& s : spans) {
        for (uint64_t i = at; i < s.first; ++i)
            if (data[i] != 0) throw FormatError(path_, "padding", "offset " + toString(i), "a byte between sections is not zero");
        at = std::max(at, s.second);
    }
}

std::vector<ByteRange> BcvFile::staticRanges() const {
    std::vector<ByteRange> out;
    const auto add = [&](size_t i) { out.push_back({sections_[i].offset, sections_[i].size}); };
    if (hasStructural_) {
        add(structSection_);
        add(octreeSection_);
    }
    if (timesteps_ > 0) add(unionSection_);
    return out;
}

std::vector<ByteRange> BcvFile::stepRanges(int64_t t) const {
    if (t < 0 || t >= timesteps_) throw Error(path_ + ": time step " + toString(t) + " outside 0.." + toString(timesteps_ - 1));
    std::vector<ByteRange> out;
    for (size_t i : {infoSection_[static_cast<size_t>(t)], volumeSection_[static_cast<size_t>(t)]})
        out.push_back({sections_[i].offset, sections_[i].size});
    return out;
}

bool BcvFile::stepLoaded(int64_t t) const {
    for (const ByteRange& r : stepRanges(t))
        if (!bytes_->has(r.offset, r.size)) return false;
    return true;
}

void BcvFile::releaseStep(int64_t t) const {
    for (size_t i : {infoSection_.at(static_cast<size_t>(t)), volumeSection_.at(static_cast<size_t>(t))}) {
        bytes_->release(sections_[i].offset, sections_[i].size);
        verified_[i].store(false, std::memory_order_release);
    }
}

// BcvRanges: chunks by offset, none overlapping another.

const std::vector<uint8_t>* BcvRanges::find(uint64_t offset, uint64_t size, uint64_t& start) const {
    auto it = std::upper_bound(chunks_.begin(), chunks_.end(), offset, [](uint64_t o, const auto& c) { return o < c.first; });
    if (it == chunks_.begin()) return nullptr;
    --it;
    if (offset + size > it->first + it->second.size()) return nullptr;
    start = it->first;
    return &it->second;
}

const uint8_t* BcvRanges::bytes(uint64_t offset, uint64_t size) const {
    uint64_t start = 0;
    const std::vector<uint8_t>* c = offset <= size_ && size <= size_ - offset ? find(offset, size, start) : nullptr;
    if (!c) throw BytesMissing("bytes", {offset, size});
    return c->data() + (offset - start);
}

bool BcvRanges::has(uint64_t offset, uint64_t size) const {
    uint64_t start = 0;
    return offset <= size_ && size <= size_ - offset && find(offset, size, start) != nullptr;
}

void BcvRanges::store(uint64_t offset, const uint8_t* data, uint64_t size) {
    uint64_t start = 0;
    // Bytes already held stay where they are: views of them may be in use.
    if (size == 0 || find(offset, size, start)) return;
    // What the new piece overlaps is replaced by it, with the old bytes beyond its ends kept.
    uint64_t lo = offset, hi = offset + size;
    std::vector<uint8_t> merged;
    auto first = std::upper_bound(chunks_.begin(), chunks_.end(), offset, [](uint64_t o, const auto& c) { return o < c.first; });
    if (first != chunks_.begin() && std::prev(first)->first + std::prev(first)->second.size() > offset) --first;
    auto last = first;
    while (last != chunks_.end() && last->first < hi) ++last;
    if (first != last) {
        lo = std::min(lo, first->first);
        hi = std::max(hi, std::prev(last)->first + std::prev(last)->second.size());
    }
    merged.resize(hi - lo);
    for (auto it = first; it != last; ++it) {
        std::memcpy(merged.data() + (it->first - lo), it->second.data(), it->second.size());
        held_ -= it->second.size();
    }
    std::memcpy(merged.data() + (offset - lo), data, size);
    held_ += merged.size();
    const auto at = chunks_.erase(first, last);
    chunks_.insert(at, {lo, std::move(merged)});
}

void BcvRanges::supply(uint64_t offset, const uint8_t* data, uint64_t size) {
    if (offset > size_ || size > size_ - offset)
        throw Error("bytes " + std::to_string(offset) + ".." + std::to_string(offset + size) + " lie outside the file of " +
                    std::to_string(size_) + " bytes");
    if (sections_.empty()) return store(offset, data, size);
    // One chunk per section (and per gap between them), so that a section can be released alone.
    uint64_t at = offset;
    const uint64_t end = offset + size;
    auto s = std::upper_bound(sections_.begin(), sections_.end(), at, [](uint64_t o, const ByteRange& r) { return o < r.offset; });
    if (s != sections_.begin() && std::prev(s)->offset + std::prev(s)->size > at) --s;
    while (at < end) {
        uint64_t stop = end;
        if (s != sections_.end()) {
            if (s->offset > at) stop = std::min(end, s->offset);  // the gap before the section
            else stop = std::min(end, s->offset + s->size), ++s;
        }
        store(at, data + (at - offset), stop - at);
        at = stop;
    }
}

void BcvRanges::setSections(const std::vector<bcv::SectionEntry>& sections) {
    sections_.clear();
    for (const auto& e : sections)
        if (e.size > 0) sections_.push_back({e.offset, e.size});
    std::sort(sections_.begin(), sections_.end(), [](const ByteRange& a, const ByteRange& b) { return a.offset < b.offset; });
}

void BcvRanges::release(uint64_t offset, uint64_t size) {
    const uint64_t end = offset + size;
    for (auto it = chunks_.begin(); it != chunks_.end();) {
        if (it->first >= offset && it->first + it->second.size() <= end) {
            held_ -= it->second.size();
            it = chunks_.erase(it);
        } else {
            ++it;
        }
    }
}

}  // namespace boldcast

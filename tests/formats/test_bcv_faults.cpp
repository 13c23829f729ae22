// Damaged and hostile .bcv files: every header byte flipped, truncation at many
// points, random bytes flipped in every section (always detected, by open, by
// the section's first use or by verifyChecksums, and always named), table
// entries rewritten to point outside the file or over another section (with
// the table and header CRCs fixed so only the structural checks can see it),
// absurd metadata, other versions, a newer minor's unknown section, and
// non-zero padding.
#include <catch2/catch.hpp>

#include <zlib.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "boldcast/affine.h"
#include "boldcast/bcv.h"
#include "boldcast/bcv_layout.h"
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

uint64_t le(const Bytes& b, uint64_t off, unsigned n) {
    REQUIRE(off + n <= b.size());
    uint64_t v = 0;
    for (unsigned i = n; i-- > 0;) v = (v << 8) | b[off + i];
    return v;
}
void putLe(Bytes& b, uint64_t off, unsigned n, uint64_t v) {
    REQUIRE(off + n <= b.size());
    for (unsigned i = 0; i < n; ++i) b[off + i] = static_cast<uint8_t>(v >> (8 * i));
}
uint32_t u32(const Bytes& b, uint64_t off) { return static_cast<uint32_t>(le(b, off, 4)); }
uint64_t u64(const Bytes& b, uint64_t off) { return le(b, off, 8); }
void put16(Bytes& b, uint64_t off, uint16_t v) { putLe(b, off, 2, v); }
void put32(Bytes& b, uint64_t off, uint32_t v) { putLe(b, off, 4, v); }
void put64(Bytes& b, uint64_t off, uint64_t v) { putLe(b, off, 8, v); }

uint32_t crcOf(const uint8_t* p, uint64_t n) { return static_cast<uint32_t>(crc32_z(0L, p, static_cast<z_size_t>(n))); }
uint32_t crcOf(const Bytes& b, uint64_t off, uint64_t n) {
    REQUIRE(off + n <= b.size());
    return crcOf(b.data() + off, n);
}

// Header fields by offset (bcv_layout.h).
constexpr uint64_t kTableOffsetAt = 24, kSectionCountAt = 32, kTableCrcAt = 40, kHeaderCrcAt = 60;

void fixHeaderCrc(Bytes& b) { put32(b, kHeaderCrcAt, crcOf(b, 0, 60)); }
void fixTableCrc(Bytes& b) {
    const uint64_t table = u64(b, kTableOffsetAt);
    put32(b, kTableCrcAt, crcOf(b, table, 64 * uint64_t(u32(b, kSectionCountAt))));
    fixHeaderCrc(b);
}

struct Entry {
    uint64_t at = 0;  // the entry's own offset in the table
    uint32_t kind = 0, index = 0;
    uint64_t offset = 0, size = 0, rawSize = 0;
    uint32_t codec = 0, crc = 0;
};

std::vector<Entry> entries(const Bytes& b) {
    const uint64_t table = u64(b, kTableOffsetAt);
    std::vector<Entry> out;
    for (uint32_t i = 0; i < u32(b, kSectionCountAt); ++i) {
        Entry e;
        e.at = table + 64 * uint64_t(i);
        e.kind = u32(b, e.at);
        e.index = u32(b, e.at + 4);
        e.offset = u64(b, e.at + 8);
        e.size = u64(b, e.at + 16);
        e.rawSize = u64(b, e.at + 24);
        e.codec = u32(b, e.at + 32);
        e.crc = u32(b, e.at + 36);
        out.push_back(e);
    }
    return out;
}

Entry find(const std::vector<Entry>& es, uint32_t kind, uint32_t index = 0) {
    for (const auto& e : es)
        if (e.kind == kind && e.index == index) return e;
    FAIL("no section of kind " << kind << " index " << index);
    return {};
}

constexpr uint32_t kMeta = 1, kStruct = 2, kOctree = 3, kInfo = 4, kVolume = 5, kUnion = 6;

std::string nameOf(const Entry& e) {
    static const char* names[] = {"?", "METADATA", "STRUCTURAL", "STRUCT_OCTREE", "ACTIVITY_INFO", "ACTIVITY_VOLUME", "ACTIVITY_UNION"};
    std::string s = e.kind <= 6 ? names[e.kind] : "UNKNOWN";
    if (e.kind == kInfo || e.kind == kVolume) s += "[" + std::to_string(e.index) + "]";
    return s;
}

// A section's stored bytes and its entry fields, for re-laying a file.
struct Section {
    uint32_t kind = 0, index = 0, codec = 0;
    uint64_t rawSize = 0;
    Bytes data;
};

std::vector<Section> sectionsOf(const Bytes& b) {
    std::vector<Entry> es = entries(b);
    std::sort(es.begin(), es.end(), [](const Entry& x, const Entry& y) { return x.offset < y.offset; });
    std::vector<Section> out;
    for (const auto& e : es) {
        Section s;
        s.kind = e.kind;
        s.index = e.index;
        s.codec = e.codec;
        s.rawSize = e.rawSize;
        s.data.assign(b.begin() + static_cast<std::ptrdiff_t>(e.offset), b.begin() + static_cast<std::ptrdiff_t>(e.offset + e.size));
        out.push_back(std::move(s));
    }
    return out;
}

// Lays sections out as the writer does (64-byte aligned, bulk kinds 4096),
// then the table and the header, every CRC computed.
Bytes layOut(const std::vector<Section>& sections, uint16_t major, uint16_t minor) {
    Bytes b(64, 0);
    Bytes table;
    for (const auto& s : sections) {
        const uint64_t align = s.kind == kStruct || s.kind == kVolume ? 4096 : 64;
        b.resize((b.size() + align - 1) / align * align, 0);
        Bytes e(64, 0);
        put32(e, 0, s.kind);
        put32(e, 4, s.index);
        put64(e, 8, b.size());
        put64(e, 16, s.data.size());
        put64(e, 24, s.rawSize);
        put32(e, 32, s.codec);
        put32(e, 36, crcOf(s.data.data(), s.data.size()));
        table.insert(table.end(), e.begin(), e.end());
        b.insert(b.end(), s.data.begin(), s.data.end());
    }
    b.resize((b.size() + 63) / 64 * 64, 0);
    const uint64_t tableOffset = b.size();
    b.insert(b.end(), table.begin(), table.end());
    const uint8_t magic[8] = {0x89, 'B', 'C', 'V', '\r', '\n', 0x1a, '\n'};
    std::memcpy(b.data(), magic, 8);
    put16(b, 8, major);
    put16(b, 10, minor);
    put32(b, 12, 64);
    put64(b, 16, b.size());
    put64(b, 24, tableOffset);
    put32(b, 32, static_cast<uint32_t>(sections.size()));
    put32(b, 36, 64);
    fixTableCrc(b);
    return b;
}

Json metadataOf(const Bytes& b) {
    const Entry m = find(entries(b), kMeta);
    return Json::parse(std::string(reinterpret_cast<const char*>(b.data() + m.offset), m.size));
}

// The file with its METADATA replaced by `meta` (re-laid, every CRC fixed).
Bytes withMetadata(const Bytes& b, const Json& meta) {
    std::vector<Section> s = sectionsOf(b);
    const std::string text = meta.dump(2);
    for (auto& x : s)
        if (x.kind == kMeta) {
            x.data.assign(text.begin(), text.end());
            x.rawSize = x.data.size();
        }
    return layOut(s, 1, 0);
}

// meta[outer][key] = value
Json edited(Json meta, const std::string& outer, const std::string& key, Json value) {
    Json o = meta[outer];
    o.set(key, std::move(value));
    meta.set(outer, o);
    return meta;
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

std::string openError(const std::string& path) {
    return errorOf([&] { BcvFile::open(path); });
}

// ---------------------------------------------------------------- the file under test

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
        for (int q = 0; q < 3; ++q) t -= m[r][q] * (static_cast<double>(dims[q]) - 1) / 2;
        m[r][3] = t;
    }
    return m;
}

constexpr int64_t kSteps = 4;

// Structural (uint16) + 4 steps, zstd; the steps are smooth so that they compress.
std::string writeBase(const std::string& dir) {
    const std::string path = dir + "/base.bcv";
    Grid s;
    s.dims = {20, 18, 12};
    s.indexToWorld = obliqueAffine({1, 2, 3}, 0.7, {-0.9, 1.1, 1.4}, s.dims, {2, -10, 15});
    Grid f;
    f.dims = {10, 9, 6};
    f.indexToWorld = obliqueAffine({-2, 1, 0.5}, 0.4, {2.5, -3.0, 3.5}, f.dims, {3, -9.5, 14});
    FloatVolume sv(s);
    for (size_t i = 0; i < sv.voxels.size(); ++i) sv.voxels[i] = 100.0f + 50.0f * std::sin(0.1f * static_cast<float>(i)) + 0.5f;
    BcvWriteOptions o;
    o.codec = bcv::Codec::Zstd;
    o.brickSize = 8;
    BcvWriter w(path, o);
    w.setStructural(sv);
    w.beginActivity(f, kSteps, 2.0);
    std::vector<float> a(f.voxelCount());
    for (int64_t t = 0; t < kSteps; ++t) {
        for (size_t i = 0; i < a.size(); ++i) {
            const double v = std::sin(0.05 * static_cast<double>(i) + static_cast<double>(t)) * 4.0;
            a[i] = std::fabs(v) > 1.0 ? static_cast<float>(v) : 0.0f;
        }
        w.addStep(a.data(), 2.0 * static_cast<double>(t));
    }
    Json extra = Json::object();
    Json prov = Json::object();
    prov.set("tool", "fault test");
    extra.set("provenance", prov);
    w.finish(extra);
    return path;
}

// The first use of a section: what reads (and so verifies) it.
void firstUse(const BcvFile& f, const Entry& e) {
    std::vector<uint8_t> scratch;
    switch (e.kind) {
        case kMeta: break;  // parsed at open
        case kStruct: f.structuralVoxels(); break;
        case kOctree: f.structuralOctree(); break;
        case kInfo: f.stepInfo(e.index); break;
        case kVolume: f.stepVolume(e.index, scratch); break;
        case kUnion: f.unionBounds(); break;
        default: break;
    }
}

// The error that detects a damaged section: at open, at its first use, or by verifyChecksums.
std::string detect(const std::string& path, const Entry& e) {
    std::shared_ptr<const BcvFile> f;
    const std::string atOpen = errorOf([&] { f = BcvFile::open(path); });
    if (!atOpen.empty()) return atOpen;
    const std::string atUse = errorOf([&] { firstUse(*f, e); });
    if (!atUse.empty()) return atUse;
    return errorOf([&] { f->verifyChecksums(); });
}

}  // namespace

TEST_CASE("bcv faults: the helpers re-lay a file exactly as the writer did", "[bcv]") {
    const std::string dir = test::scratchDir("bcv-faults-relay");
    const Bytes b = readFileBytes(writeBase(dir));
    CHECK(layOut(sectionsOf(b), 1, 0) == b);
    CHECK(withMetadata(b, metadataOf(b)) == b);
}

TEST_CASE("bcv faults: every header byte flipped is refused at open", "[bcv]") {
    const std::string dir = test::scratchDir("bcv-faults-header");
    const Bytes good = readFileBytes(writeBase(dir));
    REQUIRE_NOTHROW(BcvFile::open(dir + "/base.bcv"));
    const std::string path = dir + "/bad.bcv";
    for (uint64_t i = 0; i < 64; ++i) {
        CAPTURE(i);
        Bytes b = good;
        b[i] ^= 0xFF;
        writeFileBytes(path, b);
        const std::string msg = openError(path);
        CHECK_FALSE(msg.empty());
        CHECK(contains(msg, i < 8 ? "magic" : "header_crc32"));
    }
}

TEST_CASE("bcv faults: header fields changed with the header CRC fixed", "[bcv]") {
    const std::string dir = test::scratchDir("bcv-faults-header-fields");
    const Bytes good = readFileBytes(writeBase(dir));
    const std::string path = dir + "/bad.bcv";
    // Every byte 8..59 flipped and the CRC fixed: the field checks take over.
    for (uint64_t i = 8; i < 60; ++i) {
        CAPTURE(i);
        Bytes b = good;
        b[i] ^= 0xFF;
        fixHeaderCrc(b);
        writeFileBytes(path, b);
        const std::string msg = openError(path);
        if (i < 10) {
            CHECK(contains(msg, "version"));
        } else if (i < 12) {
            CHECK(msg.empty());  // a newer minor version: readable
        } else if (i < 44) {
            CHECK_FALSE(msg.empty());
        } else {
            // flags and reserved: not used by a 1.0 reader, but verify refuses them.
            REQUIRE(msg.empty());
            const std::string v = errorOf([&] { BcvFile::open(path)->verifyChecksums(); });
            CHECK(contains(v, i < 48 ? "flags" : "reserved"));
        }
    }
    struct Field {
        uint64_t at;
        unsigned size;
        uint64_t value;
        const char* name;
    };
    const uint64_t size = good.size(), table = u64(good, kTableOffsetAt);
    const std::vector<Field> fields = {
        {8, 2, 2, "version"},        {8, 2, 0, "version"},           {12, 4, 128, "header_size"},
        {16, 8, size - 1, "file_size"}, {16, 8, size + 64, "file_size"}, {24, 8, table + 64, "table_offset"},
        {24, 8, table - 64, "table_offset"}, {24, 8, table + 1, "table_offset"}, {32, 4, 0, "section_count"},
        {32, 4, 1u << 30, "section_count"},  {36, 4, 32, "section_entry_size"}, {40, 4, 12345, "table_crc32"},
    };
    for (const Field& fd : fields) {
        CAPTURE(fd.at, fd.value, fd.name);
        Bytes b = good;
        putLe(b, fd.at, fd.size, fd.value);
        fixHeaderCrc(b);
        writeFileBytes(path, b);
        CHECK(contains(openError(path), fd.name));
    }
}

TEST_CASE("bcv faults: truncated files are refused at open", "[bcv]") {
    const std::string dir = test::scratchDir("bcv-faults-truncated");
    const Bytes good = readFileBytes(writeBase(dir));
    const uint64_t n = good.size();
    std::set<uint64_t> cuts = {0, 1, 63, 64, n - 1, n - 64, u64(good, kTableOffsetAt)};
    for (uint64_t k = 4096; k < n; k += 4096) {
        cuts.insert(k);
        cuts.insert(k - 1);
    }
    std::mt19937 rng(2024);
    while (cuts.size() < 60 + n / 4096 * 2) cuts.insert(rng() % n);
    const std::string path = dir + "/cut.bcv";
    for (uint64_t cut : cuts) {
        CAPTURE(cut);
        writeFileBytes(path, Bytes(good.begin(), good.begin() + static_cast<std::ptrdiff_t>(cut)));
        CHECK_FALSE(openError(path).empty());
    }
    // Bytes appended are refused too.
    Bytes longer = good;
    longer.resize(n + 4096, 0);
    writeFileBytes(path, longer);
    CHECK(contains(openError(path), "file_size"));
}

TEST_CASE("bcv faults: a flipped byte in any section is detected and the section named", "[bcv]") {
    const std::string dir = test::scratchDir("bcv-faults-sections");
    const std::string goodPath = writeBase(dir);
    const Bytes good = readFileBytes(goodPath);
    const std::vector<Entry> es = entries(good);
    REQUIRE(es.size() == 4 + 2 * kSteps);
    const std::string path = dir + "/bad.bcv";
    std::mt19937 rng(12345);
    for (const Entry& e : es) {
        const std::string name = nameOf(e);
        CAPTURE(name);
        REQUIRE(e.size > 0);
        for (int trial = 0; trial < 21; ++trial) {
            Bytes b = good;
            if (trial < 20) {
                const uint64_t at = e.offset + rng() % e.size;
                b[at] ^= static_cast<uint8_t>(1 + rng() % 255);
            } else {
                for (int k = 0; k < 20; ++k) b[e.offset + rng() % e.size] ^= static_cast<uint8_t>(1 + rng() % 255);
                if (b == good) continue;
            }
            writeFileBytes(path, b);
            const std::string msg = detect(path, e);
            CAPTURE(trial, msg);
            REQUIRE_FALSE(msg.empty());
            CHECK(contains(msg, name));
            if (e.kind != kMeta) {
                // Only that section is unreadable, every time it is asked for;
                // verifyChecksums names it too.
                auto f = BcvFile::open(path);
                CHECK(contains(errorOf([&] { firstUse(*f, e); }), name));
                CHECK(contains(errorOf([&] { firstUse(*f, e); }), name));
                CHECK(contains(errorOf([&] { f->verifyChecksums(); }), name));
                for (const Entry& other : es)
                    if (other.offset != e.offset) CHECK_NOTHROW(firstUse(*f, other));
                CHECK_FALSE(errorOf([&] { verifyBcvInvariants(*BcvFile::open(path)); }).empty());
            }
        }
    }
    // The section table.
    const uint64_t table = u64(good, kTableOffsetAt);
    for (int trial = 0; trial < 20; ++trial) {
        Bytes b = good;
        b[table + rng() % (good.size() - table)] ^= static_cast<uint8_t>(1 + rng() % 255);
        writeFileBytes(path, b);
        const std::string msg = openError(path);
        CAPTURE(trial, msg);
        CHECK(contains(msg, "table_crc32"));
        CHECK(contains(msg, "section table"));
    }
}

TEST_CASE("bcv faults: table entries outside the file or over another section", "[bcv]") {
    const std::string dir = test::scratchDir("bcv-faults-entries");
    const Bytes good = readFileBytes(writeBase(dir));
    const std::vector<Entry> es = entries(good);
    const std::string path = dir + "/bad.bcv";
    const uint64_t size = good.size();
    const Entry st = find(es, kStruct);
    const Entry oc = find(es, kOctree);
    const Entry v1 = find(es, kVolume, 1);
    const Entry v2 = find(es, kVolume, 2);
    const Entry me = find(es, kMeta);
    const Entry un = find(es, kUnion);
    const Entry i1 = find(es, kInfo, 1);
    const Entry i2 = find(es, kInfo, 2);

    struct Edit {
        const char* what;
        uint64_t at;  // byte offset in the file
        unsigned size;
        uint64_t value;
        std::vector<std::string> names;  // all must be in the message
    };
    const uint64_t beyond = (size + 4095) / 4096 * 4096 + 4096;
    const std::vector<Edit> edits = {
        {"volume beyond the end", v1.at + 8, 8, beyond, {"ACTIVITY_VOLUME[1]"}},
        {"volume size past the table", v1.at + 16, 8, size, {"ACTIVITY_VOLUME[1]"}},
        {"volume size overflowing", v1.at + 16, 8, ~uint64_t(0) - 8, {"ACTIVITY_VOLUME[1]"}},
        {"volume over the previous volume", v2.at + 8, 8, v1.offset, {"ACTIVITY_VOLUME[1]", "ACTIVITY_VOLUME[2]", "overlaps"}},
        {"octree inside the structural", oc.at + 8, 8, st.offset + 64, {"STRUCT_OCTREE", "STRUCTURAL", "overlaps"}},
        {"structural not 4096-aligned", st.at + 8, 8, st.offset + 64, {"STRUCTURAL"}},
        {"metadata into the table", me.at + 8, 8, u64(good, kTableOffsetAt), {"METADATA"}},
        {"union over the header", un.at + 8, 8, 0, {"ACTIVITY_UNION"}},
        {"info over the info before", i2.at + 8, 8, i1.offset + 64, {"ACTIVITY_INFO[2]", "overlaps"}},
        {"unknown codec", v1.at + 32, 4, 7, {"ACTIVITY_VOLUME[1]", "codec"}},
        {"uncompressed with raw_size != size", un.at + 24, 8, un.size + 8, {"ACTIVITY_UNION"}},
        {"volume raw_size wrong", v1.at + 24, 8, v1.rawSize - 2, {"ACTIVITY_VOLUME[1]"}},
        {"structural size wrong", st.at + 16, 8, st.size - 2, {"STRUCTURAL"}},
        {"structural compressed", st.at + 32, 4, 2, {"STRUCTURAL"}},
        {"duplicate step index", i1.at + 4, 4, 2, {"ACTIVITY_INFO[2]"}},
        {"step index beyond the run", v2.at + 4, 4, 9, {"ACTIVITY_VOLUME[9]"}},
        {"unknown kind in a 1.0 file", un.at, 4, 42, {"kind"}},
        {"union kind changed away", un.at, 4, kMeta, {"METADATA"}},
    };
    for (const Edit& ed : edits) {
        CAPTURE(ed.what);
        Bytes b = good;
        putLe(b, ed.at, ed.size, ed.value);
        fixTableCrc(b);
        writeFileBytes(path, b);
        const std::string msg = openError(path);
        CAPTURE(msg);
        CHECK_FALSE(msg.empty());
        for (const auto& n : ed.names) CHECK(contains(msg, n));
    }
}

TEST_CASE("bcv faults: a per-step section whose entry contradicts its kind", "[bcv]") {
    // ACTIVITY_INFO is read in place as StepInfo + brick_count bounds: an entry that
    // claims it is compressed and only 16 bytes long (CRC over those 16 bytes, table
    // and header CRCs fixed) must not be read 64 + 8·brick_count bytes deep.
    const std::string dir = test::scratchDir("bcv-faults-kind-codec");
    const Bytes good = readFileBytes(writeBase(dir));
    const Entry i1 = find(entries(good), kInfo, 1);
    Bytes b = good;
    put64(b, i1.at + 16, 16);                    // size
    put32(b, i1.at + 32, 1);                     // codec lz4
    put32(b, i1.at + 36, crcOf(b, i1.offset, 16));
    fixTableCrc(b);
    const std::string path = dir + "/bad.bcv";
    writeFileBytes(path, b);
    std::shared_ptr<const BcvFile> f;
    std::string msg = errorOf([&] { f = BcvFile::open(path); });
    if (msg.empty()) msg = errorOf([&] { f->stepInfo(1); });
    CAPTURE(msg);
    CHECK(contains(msg, "ACTIVITY_INFO[1]"));
}

TEST_CASE("bcv faults: absurd metadata is refused at open, naming the field", "[bcv]") {
    const std::string dir = test::scratchDir("bcv-faults-metadata");
    const Bytes good = readFileBytes(writeBase(dir));
    const Json meta = metadataOf(good);
    const std::string path = dir + "/bad.bcv";
    auto refuse = [&](const Json& m, const std::string& field) {
        writeFileBytes(path, withMetadata(good, m));
        const std::string msg = openError(path);
        CAPTURE(field, msg);
        CHECK(contains(msg, field));
    };
    SECTION("dims") {
        refuse(edited(meta, "structural", "dims", Json::arrayOf(std::vector<int>{100000, 18, 12})), "dims");
        refuse(edited(meta, "functional", "dims", Json::arrayOf(std::vector<int>{10, 100000, 6})), "dims");
        refuse(edited(meta, "structural", "dims", Json::arrayOf(std::vector<int>{2048, 2048, 2048})), "dims");
        refuse(edited(meta, "structural", "dims", Json::arrayOf(std::vector<int>{0, 18, 12})), "dims");
        refuse(edited(meta, "functional", "dims", Json::arrayOf(std::vector<int>{10, 9, -6})), "dims");
        refuse(edited(meta, "structural", "dims", Json::arrayOf(std::vector<int>{20, 18})), "dims");
        // Plausible dims that do not match the stored sections.
        refuse(edited(meta, "structural", "dims", Json::arrayOf(std::vector<int>{20, 18, 13})), "STRUCTURAL");
        refuse(edited(meta, "functional", "dims", Json::arrayOf(std::vector<int>{10, 9, 7})), "ACTIVITY_");
    }
    SECTION("other fields") {
        Json sing = Json::array();
        for (int r = 0; r < 4; ++r) sing.push(Json::arrayOf(std::vector<double>{0, 0, 0, r == 3 ? 1.0 : 0.0}));
        refuse(edited(meta, "structural", "affine", sing), "affine");
        refuse(edited(meta, "functional", "timesteps", 1e9), "timesteps");
        refuse(edited(meta, "functional", "timesteps", 3), "ACTIVITY_");
        refuse(edited(meta, "functional", "timesteps", 2.5), "timesteps");
        refuse(edited(meta, "functional", "tr_seconds", -2.0), "tr_seconds");
        refuse(edited(meta, "structural", "dtype", "float32"), "dtype");
        refuse(edited(meta, "structural", "dtype", "uint8"), "STRUCTURAL");
        refuse(edited(meta, "structural", "scale", 0.0), "scale");
        refuse(edited(meta, "activity", "dtype", "int32"), "dtype");
        refuse(edited(meta, "activity", "codec", "brotli"), "brotli");
        refuse(edited(meta, "bricks", "brick_size", 1), "brick_size");
        refuse(edited(meta, "bricks", "brick_size", 16), "bricks");
        refuse(edited(meta, "bricks", "count", 7), "count");
    }
    SECTION("not an object, not JSON, no grids") {
        std::vector<Section> s = sectionsOf(good);
        for (const std::string text : {"[1, 2, 3]", "{\"format\": \"bcv\",}", "", "{\"format\": \"bcv\"}"}) {
            CAPTURE(text);
            for (auto& x : s)
                if (x.kind == kMeta) {
                    x.data.assign(text.begin(), text.end());
                    x.rawSize = x.data.size();
                }
            writeFileBytes(path, layOut(s, 1, 0));
            CHECK(contains(openError(path), "METADATA"));
        }
    }
}

TEST_CASE("bcv faults: a malformed metadata grid names the grid field", "[bcv]") {
    // Every message names the file, the field and the value (boldcast/error.h).
    const std::string dir = test::scratchDir("bcv-faults-metadata-types");
    const Bytes good = readFileBytes(writeBase(dir));
    const Json meta = metadataOf(good);
    const std::string path = dir + "/bad.bcv";
    auto refuse = [&](const Json& m, const std::string& field) {
        writeFileBytes(path, withMetadata(good, m));
        const std::string msg = openError(path);
        CAPTURE(field, msg);
        CHECK_FALSE(msg.empty());
        CHECK(contains(msg, field));
    };
    refuse(edited(meta, "structural", "dims", Json::arrayOf(std::vector<double>{7.5, 18, 12})), "dims");
    refuse(edited(meta, "structural", "dims", Json::arrayOf(std::vector<double>{1e300, 18, 12})), "dims");
    refuse(edited(meta, "structural", "dims", "20x18x12"), "dims");
    Json rows = meta["structural"]["affine"];
    Json bad = Json::array();
    for (size_t r = 0; r < 4; ++r) bad.push(r == 1 ? Json::arrayOf(std::vector<std::string>{"a", "b", "c", "d"}) : rows[r]);
    refuse(edited(meta, "structural", "affine", bad), "affine");
}

TEST_CASE("bcv faults: wrong magic and other major versions", "[bcv]") {
    const std::string dir = test::scratchDir("bcv-faults-version");
    const Bytes good = readFileBytes(writeBase(dir));
    const std::string path = dir + "/bad.bcv";
    {
        Bytes b = good;
        b[1] = 'X';
        fixHeaderCrc(b);
        writeFileBytes(path, b);
        CHECK(contains(openError(path), "magic"));
    }
    {
        std::string nifti(348, '\0');
        nifti[0] = 0x5c;
        nifti[1] = 0x01;
        writeFileBytes(path, Bytes(nifti.begin(), nifti.end()));
        CHECK(contains(openError(path), "magic"));
        writeFileBytes(path, Bytes());
        CHECK_FALSE(openError(path).empty());
        writeFileBytes(path, Bytes(good.begin(), good.begin() + 8));
        CHECK_FALSE(openError(path).empty());
    }
    for (uint16_t major : {uint16_t(0), uint16_t(2), uint16_t(0xFFFF)}) {
        CAPTURE(major);
        Bytes b = good;
        put16(b, 8, major);
        fixHeaderCrc(b);
        writeFileBytes(path, b);
        CHECK(contains(openError(path), "version"));
    }
    CHECK(contains(openError(dir + "/missing.bcv"), "missing.bcv"));
}

TEST_CASE("bcv faults: a newer minor version's unknown section is skipped", "[bcv]") {
    const std::string dir = test::scratchDir("bcv-faults-minor");
    const std::string goodPath = writeBase(dir);
    const Bytes good = readFileBytes(goodPath);
    auto ref = BcvFile::open(goodPath);
    std::vector<Section> s = sectionsOf(good);
    Section unknown;
    unknown.kind = 99;
    unknown.index = 5;
    for (int i = 0; i < 300; ++i) unknown.data.push_back(static_cast<uint8_t>(i * 7 + 1));
    unknown.rawSize = unknown.data.size();
    const std::string path = dir + "/newer.bcv";

    for (int placement = 0; placement < 2; ++placement) {
        CAPTURE(placement);
        std::vector<Section> withUnknown = s;
        // Appended just before the table, or between the octree and the first step.
        if (placement == 0) withUnknown.push_back(unknown);
        else withUnknown.insert(withUnknown.begin() + 2, unknown);

        writeFileBytes(path, layOut(withUnknown, 1, 1));
        std::shared_ptr<const BcvFile> f;
        REQUIRE_NOTHROW(f = BcvFile::open(path));
        CHECK(f->major() == 1);
        CHECK(f->minor() == 1);
        CHECK(f->sections().size() == s.size());
        CHECK(f->structuralVolume().voxels == ref->structuralVolume().voxels);
        for (int64_t t = 0; t < kSteps; ++t) CHECK(f->stepActivity(t).voxels == ref->stepActivity(t).voxels);
        CHECK(f->metadata() == ref->metadata());
        CHECK_NOTHROW(f->verifyChecksums());
        CHECK_NOTHROW(verifyBcvInvariants(*f));
        CHECK_NOTHROW(bcvInfoJson(*f));

        // The same file claiming 1.0 is refused: 1.0 has no kind 99.
        writeFileBytes(path, layOut(withUnknown, 1, 0));
        CHECK(contains(openError(path), "kind"));
    }
}

TEST_CASE("bcv faults: non-zero padding and reserved bytes are caught by verifyChecksums", "[bcv]") {
    const std::string dir = test::scratchDir("bcv-faults-padding");
    const Bytes good = readFileBytes(writeBase(dir));
    std::vector<Entry> es = entries(good);
    const uint64_t table = u64(good, kTableOffsetAt);
    std::sort(es.begin(), es.end(), [](const Entry& x, const Entry& y) { return x.offset < y.offset; });
    std::vector<std::pair<uint64_t, uint64_t>> gaps;
    uint64_t at = 64;
    for (const auto& e : es) {
        if (e.offset > at) gaps.push_back({at, e.offset});
        at = e.offset + e.size;
    }
    if (table > at) gaps.push_back({at, table});
    REQUIRE(gaps.size() >= 3);
    const std::string path = dir + "/bad.bcv";
    std::mt19937 rng(5);
    int flipped = 0;
    for (const auto& g : gaps)
        for (uint64_t pos : {g.first, g.second - 1, g.first + rng() % (g.second - g.first)}) {
            CAPTURE(pos);
            Bytes b = good;
            b[pos] = 0x01;
            writeFileBytes(path, b);
            std::shared_ptr<const BcvFile> f;
            REQUIRE_NOTHROW(f = BcvFile::open(path));
            const std::string msg = errorOf([&] { f->verifyChecksums(); });
            CHECK(contains(msg, "padding"));
            CHECK(contains(msg, std::to_string(pos)));
            ++flipped;
        }
    CHECK(flipped >= 9);
    // A table entry's reserved bytes (table and header CRCs fixed).
    for (const auto& e : es) {
        CAPTURE(nameOf(e));
        Bytes b = good;
        b[e.at + 40 + rng() % 24] = 0x5A;
        fixTableCrc(b);
        writeFileBytes(path, b);
        const std::string msg = errorOf([&] { BcvFile::open(path)->verifyChecksums(); });
        CHECK(contains(msg, "reserved"));
        CHECK(contains(msg, nameOf(e)));
    }
}

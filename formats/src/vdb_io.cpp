// OpenVDB writer and reader (see vdb_io.h for the file layout and the rules on
// which voxels are stored).
#include "boldcast/vdb_io.h"

#include <openvdb/io/Archive.h>
#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/Prune.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <mutex>
#include <set>
#include <utility>

#include "boldcast/atomic_file.h"
#include "boldcast/error.h"
#include "boldcast/version.h"

namespace boldcast {
namespace {

namespace fs = std::filesystem;

constexpr const char* kStructuralName = "structural";
constexpr const char* kSequenceActivityName = "activity";
constexpr const char* kDimsMeta = "dims";
constexpr const char* kAffineMeta = "boldcast_index_to_world";
constexpr const char* kTimeIndexMeta = "time_index";
constexpr const char* kTimeSecondsMeta = "time_seconds";
constexpr const char* kProvenanceMeta = "boldcast_provenance";
constexpr const char* kVersionMeta = "boldcast_version";

void ensureInitialized() {
    static std::once_flag once;
    std::call_once(once, [] { openvdb::initialize(); });
}

// ---------------------------------------------------------------- transforms

// Our Mat4 is row-major for column vectors (world = M * (i, j, k, 1)); OpenVDB
// multiplies row vectors (p' = p * M), so its matrix is the transpose.
openvdb::math::Mat4d toVdbMatrix(const Mat4& a) {
    openvdb::math::Mat4d m;
    for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) m(c, r) = a[static_cast<size_t>(r)][static_cast<size_t>(c)];
    return m;
}

Mat4 fromVdbMatrix(const openvdb::math::Mat4d& m) {
    Mat4 a{};
    for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) a[static_cast<size_t>(r)][static_cast<size_t>(c)] = m(c, r);
    return a;
}

Json matrixJson(const Mat4& a) {
    Json rows = Json::array();
    for (const auto& row : a) rows.push(Json::arrayOf(row));
    return rows;
}

std::string affineText(const Mat4& a) {
    std::string s;
    for (size_t r = 0; r < 4; ++r)
        for (size_t c = 0; c < 4; ++c) s += (s.empty() ? "" : " ") + toString(a[r][c]);
    return s;
}

openvdb::math::Transform::Ptr makeTransform(const Mat4& a, const std::string& file, const std::string& grid) {
    for (const auto& row : a)
        for (double v : row)
            if (!std::isfinite(v))
                throw FormatError(file, "grid " + grid + ": index_to_world", affineText(a), "must be finite");
    if (a[3][0] != 0.0 || a[3][1] != 0.0 || a[3][2] != 0.0 || a[3][3] != 1.0)
        throw FormatError(file, "grid " + grid + ": index_to_world", affineText(a), "last row must be 0 0 0 1");
    try {
        // createLinearTransform simplifies a diagonal matrix to a scale+translate
        // map, which can round the last bits of the scales; the exact matrix also
        // goes into the grid's metadata (kAffineMeta).
        return openvdb::math::Transform::createLinearTransform(toVdbMatrix(a));
    } catch (const openvdb::Exception& e) {
        throw FormatError(file, "grid " + grid + ": index_to_world", affineText(a),
                          std::string("not a usable transform: ") + e.what());
    }
}

// ---------------------------------------------------------------- building grids

template <class Active>
openvdb::FloatGrid::Ptr buildGrid(const FloatVolume& v, const std::string& gridName, const std::string& file,
                                  Active active) {
    const auto& d = v.grid.dims;
    for (size_t a = 0; a < 3; ++a)
        if (d[a] < 1 || d[a] > std::numeric_limits<int32_t>::max())
            throw FormatError(file, "grid " + gridName + ": dims[" + toString(a) + "]", toString(d[a]),
                              "must be 1..2147483647 (OpenVDB coordinates are 32-bit)");
    if (v.voxels.size() != v.grid.voxelCount())
        throw FormatError(file, "grid " + gridName + ": voxels", toString(v.voxels.size()),
                          "the grid " + toString(d[0]) + "x" + toString(d[1]) + "x" + toString(d[2]) + " needs " +
                              toString(v.grid.voxelCount()));

    openvdb::FloatGrid::Ptr g = openvdb::FloatGrid::create(0.0f);
    g->setName(gridName);
    // Fog volume: background 0, values are a density-like scalar (negative allowed).
    g->setGridClass(openvdb::GRID_FOG_VOLUME);
    g->setTransform(makeTransform(v.grid.indexToWorld, file, gridName));
    {
        auto acc = g->getAccessor();
        const float* p = v.voxels.data();
        for (int64_t k = 0; k < d[2]; ++k)
            for (int64_t j = 0; j < d[1]; ++j)
                for (int64_t i = 0; i < d[0]; ++i, ++p) {
                    const float x = *p;
                    if (std::isnan(x) || !active(x)) continue;
                    // +0.0 for -0.0: pruning merges equal values, and -0.0 == +0.0.
                    acc.setValueOn(openvdb::Coord(static_cast<int32_t>(i), static_cast<int32_t>(j),
                                                  static_cast<int32_t>(k)),
                                   x == 0.0f ? 0.0f : x);
                }
    }
    openvdb::tools::pruneInactive(g->tree());
    openvdb::tools::prune(g->tree());
    g->insertMeta(kDimsMeta, openvdb::Vec3IMetadata(openvdb::Vec3i(static_cast<int32_t>(d[0]),
                                                                   static_cast<int32_t>(d[1]),
                                                                   static_cast<int32_t>(d[2]))));
    g->insertMeta(kAffineMeta, openvdb::Mat4DMetadata(toVdbMatrix(v.grid.indexToWorld)));
    return g;
}

openvdb::FloatGrid::Ptr buildStructural(const FloatVolume& v, float activeAbove, const std::string& file) {
    if (std::isnan(activeAbove)) throw FormatError(file, "grid structural: activeAbove", "nan", "must be a number");
    return buildGrid(v, kStructuralName, file, [activeAbove](float x) { return x > activeAbove; });
}

openvdb::FloatGrid::Ptr buildActivity(const FloatVolume& v, const std::string& gridName, int64_t timeIndex,
                                      double timeSeconds, const std::string& file) {
    if (!std::isfinite(timeSeconds))
        throw FormatError(file, "grid " + gridName + ": time_seconds", toString(timeSeconds), "must be finite");
    openvdb::FloatGrid::Ptr g = buildGrid(v, gridName, file, [](float x) { return x != 0.0f; });
    g->insertMeta(kTimeIndexMeta, openvdb::Int64Metadata(timeIndex));
    g->insertMeta(kTimeSecondsMeta, openvdb::DoubleMetadata(timeSeconds));
    return g;
}

void checkNextTimeIndex(int64_t timeIndex, int64_t last, const std::string& file) {
    if (timeIndex < 0) throw FormatError(file, "time index", toString(timeIndex), "must be >= 0");
    if (timeIndex <= last)
        throw FormatError(file, "time index", toString(timeIndex),
                          "time indexes must be strictly increasing (previous " + toString(last) + ")");
}

openvdb::MetaMap fileMetadata(const Json& provenance) {
    openvdb::MetaMap meta;
    meta.insertMeta(kProvenanceMeta, openvdb::StringMetadata(provenance.dump()));
    meta.insertMeta(kVersionMeta, openvdb::StringMetadata(kVersion));
    return meta;
}

// ---------------------------------------------------------------- writing files

// io::File writes through its own std::ofstream and does not report write
// errors; Archive's protected stream writer lets us own (and check) the stream
// while writing the same seekable layout (with grid offsets) io::File writes.
class SeekableStreamArchive : public openvdb::io::Archive {
public:
    void writeTo(std::ostream& os, const openvdb::GridCPtrVec& grids, const openvdb::MetaMap& meta) const {
        openvdb::io::Archive::write(os, grids, /*seekable=*/true, meta);
    }
};

// Header: int64 magic, uint32 file version, uint32 library major, uint32 minor,
// char hasGridOffsets, then the UUID as 36 ASCII characters (file version >= 222).
constexpr std::streamoff kUuidOffset = 8 + 4 + 4 + 4 + 1;
constexpr size_t kUuidLength = 36;

bool looksLikeUuid(const char* s) {
    for (size_t i = 0; i < kUuidLength; ++i) {
        const char c = s[i];
        if (i == 8 || i == 13 || i == 18 || i == 23) {
            if (c != '-') return false;
        } else if (!std::isxdigit(static_cast<unsigned char>(c))) {
            return false;
        }
    }
    return true;
}

// OpenVDB stamps every header with a fresh random UUID (seeded from the clock),
// so two writes of the same grids differ. Replace it with one derived from the
// rest of the file (identical content, identical UUID; a version-8 UUID).
void stampContentUuid(std::fstream& f, const std::string& file) {
    f.seekg(0);
    char head[kUuidOffset + kUuidLength];
    f.read(head, sizeof head);
    int64_t magic = 0;
    std::memcpy(&magic, head, sizeof magic);
    uint32_t fileVersion = 0;
    std::memcpy(&fileVersion, head + 8, sizeof fileVersion);
    if (!f || magic != openvdb::OPENVDB_MAGIC || fileVersion < openvdb::OPENVDB_FILE_VERSION_NODE_MASK_COMPRESSION ||
        !looksLikeUuid(head + kUuidOffset))
        throw Error(file + ": unexpected OpenVDB header layout (file version " + toString(fileVersion) +
                    "): cannot make the output deterministic");

    // Two FNV-1a 64-bit hashes with different offset bases over the remaining bytes.
    uint64_t h1 = 0xcbf29ce484222325ull, h2 = 0x84222325cbf29ce4ull;
    constexpr uint64_t prime = 0x100000001b3ull;
    std::vector<char> buf(1u << 20);
    for (;;) {
        f.read(buf.data(), static_cast<std::streamsize>(buf.size()));
        const std::streamsize n = f.gcount();
        for (std::streamsize i = 0; i < n; ++i) {
            const auto b = static_cast<uint8_t>(buf[static_cast<size_t>(i)]);
            h1 = (h1 ^ b) * prime;
            h2 = (h2 ^ static_cast<uint8_t>(b + 0x5a)) * prime;
        }
        if (n < static_cast<std::streamsize>(buf.size())) break;
    }
    if (f.bad()) throw IoError(file, std::string("cannot read back: ") + std::strerror(errno));
    f.clear();

    uint8_t bytes[16];
    for (int i = 0; i < 8; ++i) {
        bytes[i] = static_cast<uint8_t>(h1 >> (8 * i));
        bytes[8 + i] = static_cast<uint8_t>(h2 >> (8 * i));
    }
    bytes[6] = static_cast<uint8_t>((bytes[6] & 0x0f) | 0x80);  // version 8 (custom)
    bytes[8] = static_cast<uint8_t>((bytes[8] & 0x3f) | 0x80);  // RFC 4122 variant
    char uuid[kUuidLength + 1];
    std::snprintf(uuid, sizeof uuid, "%02x%02x%02x%02x-%02x%02x-%02x%02x-%02x%02x-%02x%02x%02x%02x%02x%02x",
                  bytes[0], bytes[1], bytes[2], bytes[3], bytes[4], bytes[5], bytes[6], bytes[7], bytes[8], bytes[9],
                  bytes[10], bytes[11], bytes[12], bytes[13], bytes[14], bytes[15]);
    f.seekp(kUuidOffset);
    f.write(uuid, static_cast<std::streamsize>(kUuidLength));
}

// Writes the grids to `path` through an AtomicFile. The archive is written to a
// stream on the temporary's name because the content UUID is stamped by reading
// that stream back.
void writeVdbFile(const std::string& path, const openvdb::GridCPtrVec& grids, const openvdb::MetaMap& meta) {
    AtomicFile file(path);
    {
        std::fstream os(file.handOver(), std::ios::in | std::ios::out | std::ios::binary | std::ios::trunc);
        if (!os) throw IoError(path, std::string("cannot open for writing: ") + std::strerror(errno));
        try {
            SeekableStreamArchive().writeTo(os, grids, meta);
        } catch (const openvdb::Exception& e) {
            throw Error(path + ": OpenVDB: " + e.what());
        }
        os.flush();
        if (!os) throw IoError(path, std::string("write failed: ") + std::strerror(errno));
        stampContentUuid(os, path);
        os.flush();
        if (!os) throw IoError(path, std::string("write failed: ") + std::strerror(errno));
        os.close();
        if (os.fail()) throw IoError(path, std::string("write failed: ") + std::strerror(errno));
    }
    file.commit();
}

// ---------------------------------------------------------------- reading

// A missing, unreadable or non-VDB file gets a clear error before OpenVDB sees it.
void checkVdbFile(const std::string& path) {
    std::error_code ec;
    const fs::file_status st = fs::status(path, ec);
    if (ec || !fs::exists(st)) throw IoError(path, "no such file");
    if (fs::is_directory(st)) throw IoError(path, "is a directory, not a .vdb file");
    std::ifstream in(path, std::ios::binary);
    if (!in) throw IoError(path, std::string("cannot open: ") + std::strerror(errno));
    int64_t magic = 0;
    in.read(reinterpret_cast<char*>(&magic), sizeof magic);
    if (in.gcount() != static_cast<std::streamsize>(sizeof magic) || magic != openvdb::OPENVDB_MAGIC)
        throw FormatError(path, "magic", "", "not an OpenVDB file");
}

template <class F>
auto wrapOpenVdb(const std::string& path, F&& f) -> decltype(f()) {
    try {
        return f();
    } catch (const Error&) {
        throw;
    } catch (const openvdb::Exception& e) {
        throw Error(path + ": OpenVDB: " + e.what());
    } catch (const std::bad_alloc&) {
        throw Error(path + ": out of memory while reading (corrupt sizes?)");
    } catch (const std::exception& e) {
        throw Error(path + ": " + e.what());
    }
}

bool agrees(const Mat4& a, const Mat4& b) {
    for (size_t r = 0; r < 4; ++r)
        for (size_t c = 0; c < 4; ++c)
            if (!(std::fabs(a[r][c] - b[r][c]) <= 1e-9 * std::max(1.0, std::fabs(b[r][c])))) return false;
    return true;
}

// The grid's index->world affine: the transform is authoritative; our exact copy
// in the metadata restores the bits OpenVDB's map simplification rounds off,
// as long as the two agree (another tool may have moved the grid).
Mat4 gridAffine(const openvdb::GridBase& g, const std::string& file, const std::string& name) {
    const openvdb::math::Transform& t = g.transform();
    if (!t.isLinear())
        throw FormatError(file, "grid " + name + ": transform", t.mapType(), "not a linear (affine) transform");
    const Mat4 fromTransform = fromVdbMatrix(t.baseMap()->getAffineMap()->getMat4());
    if (auto exact = g.getMetadata<openvdb::Mat4DMetadata>(kAffineMeta)) {
        const Mat4 stored = fromVdbMatrix(exact->value());
        if (agrees(stored, fromTransform)) return stored;
    }
    return fromTransform;
}

FloatVolume densify(const openvdb::FloatGrid& g, const std::string& file, const std::string& name) {
    const std::string where = "grid " + name + ": ";
    auto dims = g.getMetadata<openvdb::Vec3IMetadata>(kDimsMeta);
    if (!dims) {
        if (auto other = g[kDimsMeta])
            throw FormatError(file, where + kDimsMeta, other->str(), "expected vec3i metadata, found " + other->typeName());
        throw FormatError(file, where + kDimsMeta, "", "missing (cannot tell the grid's extent)");
    }
    Grid grid;
    for (int a = 0; a < 3; ++a) {
        const int32_t n = dims->value()[a];
        if (n < 1) throw FormatError(file, where + kDimsMeta, dims->str(), "must be positive");
        grid.dims[static_cast<size_t>(a)] = n;
    }
    if (static_cast<double>(grid.dims[0]) * static_cast<double>(grid.dims[1]) * static_cast<double>(grid.dims[2]) >
        static_cast<double>(1ull << 36))
        throw FormatError(file, where + kDimsMeta, dims->str(), "too many voxels");
    grid.indexToWorld = gridAffine(g, file, name);

    FloatVolume v(grid, g.background());
    const openvdb::CoordBBox extent(openvdb::Coord(0, 0, 0),
                                    openvdb::Coord(static_cast<int32_t>(grid.dims[0] - 1),
                                                   static_cast<int32_t>(grid.dims[1] - 1),
                                                   static_cast<int32_t>(grid.dims[2] - 1)));
    for (auto it = g.cbeginValueOn(); it; ++it) {
        openvdb::CoordBBox box;
        it.getBoundingBox(box);
        if (!extent.isInside(box))
            throw FormatError(file, where + "active voxels", toString(box),
                              "outside dims " + dims->str());
        const float x = *it;
        for (int32_t k = box.min().z(); k <= box.max().z(); ++k)
            for (int32_t j = box.min().y(); j <= box.max().y(); ++j)
                for (int32_t i = box.min().x(); i <= box.max().x(); ++i) v.at(i, j, k) = x;
    }
    return v;
}

int64_t intMeta(const openvdb::GridBase& g, const char* key, const std::string& file, const std::string& name) {
    if (auto m = g.getMetadata<openvdb::Int64Metadata>(key)) return m->value();
    if (auto m = g.getMetadata<openvdb::Int32Metadata>(key)) return m->value();
    if (auto other = g[key])
        throw FormatError(file, "grid " + name + ": " + key, other->str(), "expected int64 metadata, found " + other->typeName());
    throw FormatError(file, "grid " + name + ": " + key, "", "missing");
}

double doubleMeta(const openvdb::GridBase& g, const char* key, const std::string& file, const std::string& name) {
    if (auto m = g.getMetadata<openvdb::DoubleMetadata>(key)) return m->value();
    if (auto m = g.getMetadata<openvdb::FloatMetadata>(key)) return m->value();
    if (auto other = g[key])
        throw FormatError(file, "grid " + name + ": " + key, other->str(), "expected double metadata, found " + other->typeName());
    throw FormatError(file, "grid " + name + ": " + key, "", "missing");
}

bool isActivityName(const std::string& name) {
    if (name == kSequenceActivityName) return true;
    const std::string prefix = std::string(kSequenceActivityName) + "_";
    if (name.size() <= prefix.size() || name.compare(0, prefix.size(), prefix) != 0) return false;
    return std::all_of(name.begin() + static_cast<std::ptrdiff_t>(prefix.size()), name.end(),
                       [](char c) { return c >= '0' && c <= '9'; });
}

// ---------------------------------------------------------------- info

template <class T>
Json vecJson(const T& v, int n) {
    Json a = Json::array();
    for (int i = 0; i < n; ++i) a.push(Json(static_cast<double>(v[i])));
    return a;
}

template <class M>
Json matJson(const M& m, int n) {
    Json rows = Json::array();
    for (int r = 0; r < n; ++r) {
        Json row = Json::array();
        for (int c = 0; c < n; ++c) row.push(Json(static_cast<double>(m(r, c))));
        rows.push(row);
    }
    return rows;
}

// Matrices appear as stored (OpenVDB's row-vector convention).
Json metadataValueJson(const openvdb::Metadata& m) {
    using namespace openvdb;
    if (auto p = dynamic_cast<const StringMetadata*>(&m)) return Json(p->value());
    if (auto p = dynamic_cast<const BoolMetadata*>(&m)) return Json(p->value());
    if (auto p = dynamic_cast<const Int32Metadata*>(&m)) return Json(p->value());
    if (auto p = dynamic_cast<const Int64Metadata*>(&m)) return Json(static_cast<long long>(p->value()));
    if (auto p = dynamic_cast<const FloatMetadata*>(&m)) return Json(static_cast<double>(p->value()));
    if (auto p = dynamic_cast<const DoubleMetadata*>(&m)) return Json(p->value());
    if (auto p = dynamic_cast<const Vec2IMetadata*>(&m)) return vecJson(p->value(), 2);
    if (auto p = dynamic_cast<const Vec2SMetadata*>(&m)) return vecJson(p->value(), 2);
    if (auto p = dynamic_cast<const Vec2DMetadata*>(&m)) return vecJson(p->value(), 2);
    if (auto p = dynamic_cast<const Vec3IMetadata*>(&m)) return vecJson(p->value(), 3);
    if (auto p = dynamic_cast<const Vec3SMetadata*>(&m)) return vecJson(p->value(), 3);
    if (auto p = dynamic_cast<const Vec3DMetadata*>(&m)) return vecJson(p->value(), 3);
    if (auto p = dynamic_cast<const Vec4IMetadata*>(&m)) return vecJson(p->value(), 4);
    if (auto p = dynamic_cast<const Vec4SMetadata*>(&m)) return vecJson(p->value(), 4);
    if (auto p = dynamic_cast<const Vec4DMetadata*>(&m)) return vecJson(p->value(), 4);
    if (auto p = dynamic_cast<const Mat4SMetadata*>(&m)) return matJson(p->value(), 4);
    if (auto p = dynamic_cast<const Mat4DMetadata*>(&m)) return matJson(p->value(), 4);
    return Json(m.str());
}

Json metaMapJson(const openvdb::MetaMap& meta) {
    Json o = Json::object();
    for (auto it = meta.beginMeta(); it != meta.endMeta(); ++it)
        if (it->second) o.set(it->first, metadataValueJson(*it->second));
    return o;
}

Json bboxJson(const openvdb::CoordBBox& b) {
    if (b.empty()) return Json();
    Json o = Json::object();
    o.set("min", Json::arrayOf(std::array<long long, 3>{b.min().x(), b.min().y(), b.min().z()}));
    o.set("max", Json::arrayOf(std::array<long long, 3>{b.max().x(), b.max().y(), b.max().z()}));
    return o;
}

}  // namespace

// ---------------------------------------------------------------- names

std::string vdbActivityGridName(int64_t timeIndex) {
    char buf[40];
    std::snprintf(buf, sizeof buf, "activity_%04lld", static_cast<long long>(timeIndex));
    return buf;
}

std::string vdbSequenceFileName(int64_t timeIndex) {
    char buf[48];
    std::snprintf(buf, sizeof buf, "activity_%04lld.vdb", static_cast<long long>(timeIndex) + 1);
    return buf;
}

// ---------------------------------------------------------------- VdbWriter

struct VdbWriter::Impl {
    std::string path;
    Json provenance;
    openvdb::FloatGrid::Ptr structural;
    std::vector<openvdb::FloatGrid::Ptr> activity;
    int64_t lastTimeIndex = -1;
};

VdbWriter::VdbWriter(std::string path, Json provenance) : impl_(std::make_unique<Impl>()) {
    ensureInitialized();
    impl_->path = std::move(path);
    impl_->provenance = std::move(provenance);
}
VdbWriter::~VdbWriter() = default;
VdbWriter::VdbWriter(VdbWriter&&) noexcept = default;
VdbWriter& VdbWriter::operator=(VdbWriter&&) noexcept = default;

const std::string& VdbWriter::path() const { return impl_->path; }

void VdbWriter::setStructural(const FloatVolume& volume, float activeAbove) {
    if (impl_->structural) throw Error(impl_->path + ": the structural grid was already set");
    impl_->structural = wrapOpenVdb(impl_->path, [&] { return buildStructural(volume, activeAbove, impl_->path); });
}

void VdbWriter::addActivityStep(int64_t timeIndex, double timeSeconds, const FloatVolume& volume) {
    checkNextTimeIndex(timeIndex, impl_->lastTimeIndex, impl_->path);
    impl_->activity.push_back(wrapOpenVdb(impl_->path, [&] {
        return buildActivity(volume, vdbActivityGridName(timeIndex), timeIndex, timeSeconds, impl_->path);
    }));
    impl_->lastTimeIndex = timeIndex;
}

void VdbWriter::write() const {
    openvdb::GridCPtrVec grids;
    if (impl_->structural) grids.push_back(impl_->structural);
    for (const auto& g : impl_->activity) grids.push_back(g);
    if (grids.empty()) throw Error(impl_->path + ": nothing to write (no structural grid and no activity steps)");
    wrapOpenVdb(impl_->path, [&] { writeVdbFile(impl_->path, grids, fileMetadata(impl_->provenance)); });
}

// ---------------------------------------------------------------- VdbSequenceWriter

VdbSequenceWriter::VdbSequenceWriter(std::string directory, Json provenance)
    : directory_(std::move(directory)), provenance_(std::move(provenance)) {
    ensureInitialized();
    std::error_code ec;
    fs::create_directories(directory_, ec);
    if (ec) throw IoError(directory_, "cannot create the directory: " + ec.message());
    if (!fs::is_directory(directory_)) throw IoError(directory_, "not a directory");
}

std::string VdbSequenceWriter::writeStructural(const FloatVolume& volume, float activeAbove) {
    const std::string path = (fs::path(directory_) / "structural.vdb").string();
    if (wroteStructural_) throw Error(path + ": the structural grid was already written");
    wrapOpenVdb(path, [&] {
        openvdb::GridCPtrVec grids{buildStructural(volume, activeAbove, path)};
        writeVdbFile(path, grids, fileMetadata(provenance_));
    });
    wroteStructural_ = true;
    return path;
}

std::string VdbSequenceWriter::writeStep(int64_t timeIndex, double timeSeconds, const FloatVolume& volume) {
    checkNextTimeIndex(timeIndex, lastTimeIndex_, directory_);
    const std::string path = (fs::path(directory_) / vdbSequenceFileName(timeIndex)).string();
    wrapOpenVdb(path, [&] {
        openvdb::GridCPtrVec grids{buildActivity(volume, kSequenceActivityName, timeIndex, timeSeconds, path)};
        writeVdbFile(path, grids, fileMetadata(provenance_));
    });
    lastTimeIndex_ = timeIndex;
    return path;
}

// ---------------------------------------------------------------- readVdb

VdbContent readVdb(const std::string& path) {
    ensureInitialized();
    checkVdbFile(path);
    return wrapOpenVdb(path, [&] {
        openvdb::io::File file(path);
        file.open(/*delayLoad=*/false);
        VdbContent out;
        const openvdb::MetaMap::Ptr meta = file.getMetadata();
        if (meta) {
            if (auto prov = meta->getMetadata<openvdb::StringMetadata>(kProvenanceMeta))
                out.provenance = Json::parse(prov->value(), path + ": " + kProvenanceMeta);
        }
        bool any = false;
        std::set<int64_t> seen;
        for (auto it = file.beginName(); it != file.endName(); ++it) {
            const std::string unique = *it;
            openvdb::GridBase::Ptr base = file.readGrid(unique);
            const std::string name = base->getName();
            const bool structural = name == kStructuralName;
            if (!structural && !isActivityName(name)) continue;
            any = true;
            auto grid = openvdb::GridBase::grid<openvdb::FloatGrid>(base);
            if (!grid) throw FormatError(path, "grid " + name, base->type(), "expected a float grid (FloatGrid)");
            if (structural) {
                if (out.hasStructural) throw FormatError(path, "grid " + name, "", "appears more than once");
                out.structural = densify(*grid, path, name);
                out.hasStructural = true;
            } else {
                VdbActivityStep step;
                step.timeIndex = intMeta(*grid, kTimeIndexMeta, path, name);
                step.timeSeconds = doubleMeta(*grid, kTimeSecondsMeta, path, name);
                if (!seen.insert(step.timeIndex).second)
                    throw FormatError(path, "grid " + name + ": " + kTimeIndexMeta, toString(step.timeIndex),
                                      "another activity grid has the same time index");
                step.volume = densify(*grid, path, name);
                out.activity.push_back(std::move(step));
            }
        }
        file.close();
        if (!any)
            throw FormatError(path, "grids", "", "no boldcast grids (\"structural\", \"activity\" or \"activity_NNNN\")");
        std::sort(out.activity.begin(), out.activity.end(),
                  [](const VdbActivityStep& a, const VdbActivityStep& b) { return a.timeIndex < b.timeIndex; });
        return out;
    });
}

// ---------------------------------------------------------------- vdbInfoJson

Json vdbInfoJson(const std::string& path) {
    ensureInitialized();
    checkVdbFile(path);
    return wrapOpenVdb(path, [&] {
        openvdb::io::File file(path);
        file.open(/*delayLoad=*/false);
        Json info = Json::object();
        info.set("file", path);
        info.set("format", "OpenVDB");
        info.set("file_version", static_cast<unsigned long>(file.fileVersion()));
        info.set("library_version", toString(file.libraryVersion().first) + "." + toString(file.libraryVersion().second));
        info.set("uuid", file.getUniqueTag());
        const openvdb::MetaMap::Ptr meta = file.getMetadata();
        Json provenance;
        if (meta) {
            info.set("metadata", metaMapJson(*meta));
            if (auto prov = meta->getMetadata<openvdb::StringMetadata>(kProvenanceMeta)) {
                try {
                    provenance = Json::parse(prov->value(), path + ": " + kProvenanceMeta);
                } catch (const Error&) {
                    provenance = Json(prov->value());  // shown as text when it is not JSON
                }
            }
        } else {
            info.set("metadata", Json::object());
        }
        info.set("provenance", provenance);

        Json grids = Json::array();
        for (auto it = file.beginName(); it != file.endName(); ++it) {
            openvdb::GridBase::Ptr g = file.readGrid(*it);
            Json gj = Json::object();
            gj.set("name", g->getName());
            gj.set("type", g->type());
            gj.set("value_type", g->valueType());
            gj.set("class", openvdb::GridBase::gridClassToString(g->getGridClass()));
            gj.set("active_voxel_count", static_cast<unsigned long long>(g->activeVoxelCount()));
            const openvdb::math::Transform& t = g->transform();
            gj.set("map_type", t.mapType());
            gj.set("transform", t.isLinear() ? matrixJson(fromVdbMatrix(t.baseMap()->getAffineMap()->getMat4())) : Json());
            gj.set("voxel_size", vecJson(t.voxelSize(), 3));
            gj.set("bbox", bboxJson(g->evalActiveVoxelBoundingBox()));
            gj.set("metadata", metaMapJson(*g));
            grids.push(gj);
        }
        file.close();
        info.set("grids", grids);
        return info;
    });
}

}  // namespace boldcast

// The NIfTI-1 / NIfTI-2 / Analyze 7.5 reader.
//
// Every size that comes from a header is checked against what the input can
// actually hold before anything is allocated: the file size for plain files,
// and deflate's maximum expansion of the compressed size for gzip files.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "boldcast/error.h"
#include "boldcast/nifti.h"
#include "boldcast/text.h"
#include "byteswap.h"
#include "gzip.h"
#include "boldcast/large_buffer.h"
#include "mapped_file.h"
#include "nifti_layout.h"

namespace boldcast {

namespace {

// A forward-only byte source over a whole file: plain (mapped or in memory) or gzip.
class Input {
public:
    Input(std::shared_ptr<const void> owner, const uint8_t* data, size_t size, std::string name, bool mapped)
        : owner_(std::move(owner)), data_(data), size_(size), name_(std::move(name)) {
        if (isGzip(data_, size_)) gz_ = std::make_unique<GzipReader>(data_, size_, name_, mapped);
    }

    const std::string& name() const { return name_; }
    bool compressed() const { return gz_ != nullptr; }
    uint64_t position() const { return gz_ ? gz_->position() : pos_; }
    // Upper bound of the decoded length (exact for plain files).
    uint64_t maxSize() const { return gz_ ? gz_->maxDecodedSize() : size_; }
    bool exactSizeKnown() const { return !gz_; }

    size_t read(uint8_t* out, size_t n) {
        if (gz_) return gz_->read(out, n);
        const size_t k = std::min(n, size_ - pos_);
        if (k) std::memcpy(out, data_ + pos_, k);
        pos_ += k;
        return k;
    }

    // Reads exactly n bytes or throws, naming what was being read.
    void readExactly(uint8_t* out, size_t n, const char* field, const char* what) {
        const uint64_t at = position();
        const size_t got = read(out, n);
        if (got != n)
            throw FormatError(name_, field, "", std::string("file ends inside the ") + what + " (needs " + toString(n) +
                                                    " bytes at offset " + toString(at) + ", has " + toString(got) + ")");
    }

    uint64_t skip(uint64_t n) {
        if (gz_) return gz_->skip(static_cast<size_t>(n));
        const size_t k = static_cast<size_t>(std::min<uint64_t>(n, size_ - pos_));
        pos_ += k;
        return k;
    }

    // Checks the rest of a gzip stream (CRC, length, truncation); nothing for plain files.
    void finish() {
        if (gz_) gz_->finish();
    }

    // Zero-copy view for plain inputs (nullptr for gzip).
    const uint8_t* view(uint64_t offset) const { return gz_ ? nullptr : data_ + offset; }
    const std::shared_ptr<const void>& owner() const { return owner_; }

private:
    std::shared_ptr<const void> owner_;
    const uint8_t* data_;
    size_t size_;
    size_t pos_ = 0;
    std::string name_;
    std::unique_ptr<GzipReader> gz_;
};

Input openInput(const std::string& path) {
    auto f = MappedFile::open(path);
    const uint8_t* d = f->data();
    const size_t n = f->size();
    return Input(std::shared_ptr<const void>(f, f.get()), d, n, path, true);
}

class Fields {
public:
    Fields(const uint8_t* b, bool swap) : b_(b), swap_(swap) {}
    template <class T>
    T get(size_t off) const {
        uint8_t tmp[sizeof(T)];
        std::memcpy(tmp, b_ + off, sizeof(T));
        if (swap_) swapUnits(tmp, 1, static_cast<int>(sizeof(T)));
        T v;
        std::memcpy(&v, tmp, sizeof(T));
        return v;
    }
    std::string text(size_t off, size_t n) const {
        const char* p = reinterpret_cast<const char*>(b_ + off);
        return std::string(p, strnlen(p, n));
    }

private:
    const uint8_t* b_;
    bool swap_;
};

std::string quoted(const uint8_t* p, size_t n) {
    std::string s = "'";
    for (size_t i = 0; i < n; ++i) {
        const unsigned char c = p[i];
        if (c >= 32 && c < 127) {
            s += static_cast<char>(c);
        } else {
            static const char* hex = "0123456789abcdef";
            s += "\\x";
            s += hex[c >> 4];
            s += hex[c & 15];
        }
    }
    return s + "'";
}


enum class Role { Single, Header, Image };

struct Names {
    Role role = Role::Single;
    std::string stem;     // path without .hdr/.img[.gz]
    std::string suffix;   // the extension exactly as given (keeps case)
};

Names classify(const std::string& path) {
    Names n;
    for (const char* ext : {".hdr.gz", ".img.gz", ".hdr", ".img"}) {
        if (endsWithNoCase(path, ext)) {
            const size_t len = std::strlen(ext);
            n.role = ext[1] == 'h' ? Role::Header : Role::Image;
            n.stem = path.substr(0, path.size() - len);
            n.suffix = path.substr(path.size() - len);
            return n;
        }
    }
    return n;
}

// The companion of a pair: tries the same compression first, then the other, in either case.
std::string companion(const Names& n, const std::string& given) {
    const bool upper = std::isupper(static_cast<unsigned char>(n.suffix[1])) != 0;
    const bool gz = n.suffix.size() > 4;
    const std::string base = n.role == Role::Header ? (upper ? ".IMG" : ".img") : (upper ? ".HDR" : ".hdr");
    const std::string gzs = upper ? ".GZ" : ".gz";
    for (const std::string& cand : {n.stem + base + (gz ? gzs : ""), n.stem + base + (gz ? "" : gzs)})
        if (fileExists(cand)) return cand;
    const std::string expected = n.stem + base + (gz ? gzs : "");
    throw IoError(given, "the " + std::string(n.role == Role::Header ? "image" : "header") + " file of this pair, " +
                             expected + ", does not exist");
}

int64_t checkedVoxOffset(double v, const std::string& file) {
    if (!std::isfinite(v) || v < 0 || v != std::floor(v) || v > 9.0e15)
        throw FormatError(file, "vox_offset", toString(v), "must be a non-negative whole number of bytes");
    return static_cast<int64_t>(v);
}

DataType checkedDataType(int code, int bitpix, const std::string& file) {
    switch (code) {
        case 2: case 4: case 8: case 16: case 32: case 64: case 128: case 256:
        case 512: case 768: case 1024: case 1280: case 1792: case 2304: break;
        case 1: throw FormatError(file, "datatype", "1", "binary (1-bit) voxels are not supported");
        case 1536: throw FormatError(file, "datatype", "1536", "float128 voxels are not supported");
        case 2048: throw FormatError(file, "datatype", "2048", "complex256 voxels are not supported");
        default: throw FormatError(file, "datatype", toString(code), "not a NIfTI datatype code");
    }
    const auto t = static_cast<DataType>(code);
    if (bitpix != bytesPerVoxel(t) * 8)
        throw FormatError(file, "bitpix", toString(bitpix),
                          std::string("datatype ") + dataTypeName(t) + " has " + toString(bytesPerVoxel(t) * 8) +
                              " bits per voxel");
    return t;
}

// Parses the fixed-size header (already read into `b`) into h.
void parseHeader(const uint8_t* b, NiftiFormat format, bool swap, bool singleFile, const std::string& file,
                 NiftiHeader& h) {
    using namespace nifti_layout;
    const Fields f(b, swap);
    h.format = format;
    int datatypeCode = 0;
    std::array<int64_t, 8> dim{};
    if (format == NiftiFormat::Nifti2) {
        for (int i = 0; i < 8; ++i) dim[i] = f.get<int64_t>(n2::dim + 8 * i);
        for (int i = 0; i < 8; ++i) h.pixdim[i] = f.get<double>(n2::pixdim + 8 * i);
        datatypeCode = f.get<int16_t>(n2::datatype);
        h.bitpix = f.get<int16_t>(n2::bitpix);
        for (int i = 0; i < 3; ++i) h.intentP[i] = f.get<double>(n2::intent_p1 + 8 * i);
        h.voxOffset = checkedVoxOffset(static_cast<double>(f.get<int64_t>(n2::vox_offset)), file);
        h.sclSlope = f.get<double>(n2::scl_slope);
        h.sclInter = f.get<double>(n2::scl_inter);
        h.calMax = f.get<double>(n2::cal_max);
        h.calMin = f.get<double>(n2::cal_min);
        h.sliceDuration = f.get<double>(n2::slice_duration);
        h.toffset = f.get<double>(n2::toffset);
        h.sliceStart = f.get<int64_t>(n2::slice_start);
        h.sliceEnd = f.get<int64_t>(n2::slice_end);
        h.description = f.text(n2::descrip, 80);
        h.auxFile = f.text(n2::aux_file, 24);
        h.qformCode = f.get<int32_t>(n2::qform_code);
        h.sformCode = f.get<int32_t>(n2::sform_code);
        h.quaternB = f.get<double>(n2::quatern_b);
        h.quaternC = f.get<double>(n2::quatern_c);
        h.quaternD = f.get<double>(n2::quatern_d);
        h.qoffsetX = f.get<double>(n2::qoffset_x);
        h.qoffsetY = f.get<double>(n2::qoffset_y);
        h.qoffsetZ = f.get<double>(n2::qoffset_z);
        for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 4; ++c) h.srow[r][c] = f.get<double>(n2::srow_x + 32 * r + 8 * c);
        h.sliceCode = f.get<int32_t>(n2::slice_code);
        h.xyztUnits = f.get<int32_t>(n2::xyzt_units);
        h.intentCode = f.get<int32_t>(n2::intent_code);
        h.intentName = f.text(n2::intent_name, 16);
        h.dimInfo = b[n2::dim_info];
    } else {
        for (int i = 0; i < 8; ++i) dim[i] = f.get<int16_t>(n1::dim + 2 * i);
        for (int i = 0; i < 8; ++i) h.pixdim[i] = f.get<float>(n1::pixdim + 4 * i);
        datatypeCode = f.get<int16_t>(n1::datatype);
        h.bitpix = f.get<int16_t>(n1::bitpix);
        h.voxOffset = checkedVoxOffset(f.get<float>(n1::vox_offset), file);
        h.description = f.text(n1::descrip, 80);
        h.auxFile = f.text(n1::aux_file, 24);
        if (format == NiftiFormat::Nifti1) {
            for (int i = 0; i < 3; ++i) h.intentP[i] = f.get<float>(n1::intent_p1 + 4 * i);
            h.intentCode = f.get<int16_t>(n1::intent_code);
            h.sliceStart = f.get<int16_t>(n1::slice_start);
            h.sliceEnd = f.get<int16_t>(n1::slice_end);
            h.sliceCode = b[n1::slice_code];
            h.xyztUnits = b[n1::xyzt_units];
            h.sclSlope = f.get<float>(n1::scl_slope);
            h.sclInter = f.get<float>(n1::scl_inter);
            h.calMax = f.get<float>(n1::cal_max);
            h.calMin = f.get<float>(n1::cal_min);
            h.sliceDuration = f.get<float>(n1::slice_duration);
            h.toffset = f.get<float>(n1::toffset);
            h.qformCode = f.get<int16_t>(n1::qform_code);
            h.sformCode = f.get<int16_t>(n1::sform_code);
            h.quaternB = f.get<float>(n1::quatern_b);
            h.quaternC = f.get<float>(n1::quatern_c);
            h.quaternD = f.get<float>(n1::quatern_d);
            h.qoffsetX = f.get<float>(n1::qoffset_x);
            h.qoffsetY = f.get<float>(n1::qoffset_y);
            h.qoffsetZ = f.get<float>(n1::qoffset_z);
            for (int r = 0; r < 3; ++r)
                for (int c = 0; c < 4; ++c) h.srow[r][c] = f.get<float>(n1::srow_x + 16 * r + 4 * c);
            h.intentName = f.text(n1::intent_name, 16);
            h.dimInfo = b[n1::dim_info];
        } else {
            // Analyze 7.5 has no scaling, no orientation and no units beyond pixdim.
            h.sclSlope = 0.0;
            h.sclInter = 0.0;
            h.xyztUnits = 0;
        }
    }

    if (dim[0] < 1 || dim[0] > 7) throw FormatError(file, "dim[0]", toString(dim[0]), "must be 1..7");
    h.ndim = static_cast<int>(dim[0]);
    h.dims.fill(1);
    for (int i = 1; i <= h.ndim; ++i) {
        if (dim[i] <= 0) throw FormatError(file, "dim[" + toString(i) + "]", toString(dim[i]), "must be > 0");
        h.dims[i - 1] = dim[i];
    }
    h.datatype = checkedDataType(datatypeCode, h.bitpix, file);

    // The voxels cannot start inside the header (+ the 4-byte extender) of a single file.
    const int64_t minOffset = (format == NiftiFormat::Nifti2 ? n2::size : n1::size) + 4;
    if (singleFile && h.voxOffset < minOffset) h.voxOffset = minOffset;

    // The byte count must fit in 64 bits.
    uint64_t total = static_cast<uint64_t>(bytesPerVoxel(h.datatype));
    for (int i = 0; i < h.ndim; ++i) {
        if (__builtin_mul_overflow(total, static_cast<uint64_t>(h.dims[i]), &total) ||
            total > static_cast<uint64_t>(std::numeric_limits<int64_t>::max()))
            throw FormatError(file, "dim", "", "the product of the dimensions overflows 64 bits");
    }
}

// Reads the extension chain from the current position of `in` up to `end`
// (vox_offset for a single file; the end of a .hdr for pairs, end = max).
void readExtensions(Input& in, uint64_t end, bool endIsExact, NiftiHeader& h) {
    const uint64_t start = in.position();
    if (start >= end) return;
    uint8_t extender[4] = {0, 0, 0, 0};
    const size_t got = in.read(extender, endIsExact ? static_cast<size_t>(std::min<uint64_t>(4, end - start)) : 4);
    if (got < 4 || extender[0] == 0) return;
    const bool swap = h.byteOrder != nativeByteOrder();
    while (true) {
        const uint64_t at = in.position();
        if (endIsExact && at + 8 > end) break;
        uint8_t head[8];
        const size_t n = in.read(head, 8);
        if (n == 0 && !endIsExact) break;
        if (n < 8) {
            h.warnings.push_back("extension header at offset " + toString(at) + " is cut short; extensions ignored from there");
            break;
        }
        const Fields f(head, swap);
        const int32_t esize = f.get<int32_t>(0), ecode = f.get<int32_t>(4);
        if (esize < 16 || esize % 16 != 0 || (endIsExact && at + static_cast<uint64_t>(esize) > end)) {
            h.warnings.push_back("extension at offset " + toString(at) + " has esize " + toString(esize) +
                                 " (must be >= 16, a multiple of 16, and end by vox_offset); it and any after it are ignored");
            break;
        }
        NiftiExtension e;
        e.code = ecode;
        e.size = esize;
        // Grow as bytes actually arrive, so a lying esize cannot force a big allocation.
        const size_t want = static_cast<size_t>(esize) - 8;
        while (e.data.size() < want) {
            const size_t old = e.data.size();
            const size_t chunk = std::min<size_t>(want - old, 1 << 16);
            e.data.resize(old + chunk);
            const size_t k = in.read(e.data.data() + old, chunk);
            if (k < chunk) {
                e.data.resize(old + k);
                break;
            }
        }
        if (e.data.size() < want) {
            h.warnings.push_back("extension at offset " + toString(at) + " is cut short; ignored");
            break;
        }
        h.extensions.push_back(std::move(e));
    }
}

void skipTo(Input& in, uint64_t offset, const char* what) {
    const uint64_t at = in.position();
    if (at > offset) return;  // only possible for warned-about extensions; the reader never goes back
    if (in.skip(offset - at) != offset - at)
        throw FormatError(in.name(), "vox_offset", toString(offset),
                          std::string("file ends before the ") + what + " start");
}

struct Parsed {
    NiftiHeader header;
    bool pairMagic = false;
};

Parsed readHeader(Input& in, bool singleFileContext) {
    using namespace nifti_layout;
    Parsed p;
    uint8_t buf[n2::size];
    const size_t first = in.read(buf, 4);
    if (first < 4)
        throw FormatError(in.name(), "sizeof_hdr", "", "file is " + toString(first) + " bytes, too short for a NIfTI header");
    int32_t sizeofHdr;
    std::memcpy(&sizeofHdr, buf, 4);
    const int32_t swapped = static_cast<int32_t>(__builtin_bswap32(static_cast<uint32_t>(sizeofHdr)));
    bool swap = false;
    int32_t hdrSize = 0;
    if (sizeofHdr == n1::size || sizeofHdr == n2::size) {
        hdrSize = sizeofHdr;
    } else if (swapped == n1::size || swapped == n2::size) {
        hdrSize = swapped;
        swap = true;
    } else {
        throw FormatError(in.name(), "sizeof_hdr", toString(sizeofHdr),
                          "not 348 (NIfTI-1/Analyze) or 540 (NIfTI-2) in either byte order: not a NIfTI file");
    }
    const ByteOrder native = nativeByteOrder();
    p.header.byteOrder = swap ? (native == ByteOrder::Little ? ByteOrder::Big : ByteOrder::Little) : native;
    in.readExactly(buf + 4, static_cast<size_t>(hdrSize - 4), "sizeof_hdr", "header");

    NiftiFormat format;
    if (hdrSize == n2::size) {
        const uint8_t* m = buf + n2::magic;
        static const uint8_t single[8] = {'n', '+', '2', 0, '\r', '\n', 0x1a, '\n'};
        static const uint8_t pair[8] = {'n', 'i', '2', 0, '\r', '\n', 0x1a, '\n'};
        if (std::memcmp(m, single, 8) == 0) p.pairMagic = false;
        else if (std::memcmp(m, pair, 8) == 0) p.pairMagic = true;
        else
            throw FormatError(in.name(), "magic", quoted(m, 8),
                              "a 540-byte header must carry the NIfTI-2 magic 'n+2\\0\\r\\n\\x1a\\n' (or 'ni2...')");
        format = NiftiFormat::Nifti2;
    } else {
        const uint8_t* m = buf + n1::magic;
        if (std::memcmp(m, "n+1", 4) == 0) {
            format = NiftiFormat::Nifti1;
        } else if (std::memcmp(m, "ni1", 4) == 0) {
            format = NiftiFormat::Nifti1;
            p.pairMagic = true;
        } else if (singleFileContext) {
            throw FormatError(in.name(), "magic", quoted(m, 4),
                              "a single-file NIfTI-1 image must carry the magic 'n+1' (Analyze 7.5 needs a .hdr/.img pair)");
        } else if (m[0] == 'n' && (m[1] == '+' || m[1] == 'i')) {
            throw FormatError(in.name(), "magic", quoted(m, 4), "not a NIfTI-1 magic ('n+1' or 'ni1')");
        } else {
            format = NiftiFormat::Analyze75;
            p.pairMagic = true;
        }
    }
    parseHeader(buf, format, swap, singleFileContext && !p.pairMagic, in.name(), p.header);
    return p;
}

// Reads the voxels at vox_offset from `in` into `img`, viewing them in place when possible.
void readVoxels(Input& in, NiftiImage& img) {
    const NiftiHeader& h = img.header;
    const uint64_t bytes = h.dataBytes();
    const uint64_t offset = static_cast<uint64_t>(h.voxOffset);
    const std::string dims = [&] {
        std::string s;
        for (int i = 0; i < h.ndim; ++i) s += (i ? "x" : "") + toString(h.dims[i]);
        return s;
    }();
    if (in.exactSizeKnown() && offset > in.maxSize())
        throw FormatError(in.name(), "vox_offset", toString(offset),
                          "past the end of the file (" + toString(in.maxSize()) + " bytes)");
    if (offset > in.maxSize() || bytes > in.maxSize() - offset) {
        const std::string why = in.exactSizeKnown()
                                    ? "file is " + toString(in.maxSize()) + " bytes"
                                    : "compressed file can hold at most " + toString(in.maxSize()) + " bytes";
        throw FormatError(in.name(), "dim", dims,
                          std::string(dataTypeName(h.datatype)) + " voxels need " + toString(bytes) +
                              " bytes from vox_offset " + toString(offset) + ", but the " + why);
    }
    skipTo(in, offset, "voxels");
    if (const uint8_t* v = in.view(offset)) {
        img.setMapped(in.owner(), v, static_cast<size_t>(bytes));
        return;
    }
    std::vector<uint8_t> data;
    resizeLarge(data, static_cast<size_t>(bytes));
    const size_t got = in.read(data.data(), data.size());
    if (got != data.size())
        throw FormatError(in.name(), "dim", dims,
                          "file ends inside the voxels: " + toString(got) + " of " + toString(bytes) + " bytes present");
    in.finish();
    img.setOwned(std::move(data), h.byteOrder == nativeByteOrder());
}

NiftiImage readSingle(Input& in, const NiftiReadOptions& options, const std::string& path) {
    NiftiImage img;
    Parsed p = readHeader(in, true);
    if (p.pairMagic)
        throw FormatError(path, "magic", p.header.format == NiftiFormat::Nifti2 ? "'ni2'" : "'ni1'",
                          "the header says its voxels are in a separate .img file; open it through a .hdr/.img name");
    img.header = std::move(p.header);
    img.headerPath = img.dataPath = path;
    const uint64_t voxOffset = static_cast<uint64_t>(img.header.voxOffset);
    if (in.exactSizeKnown() && voxOffset > in.maxSize())
        throw FormatError(path, "vox_offset", toString(voxOffset),
                          "past the end of the file (" + toString(in.maxSize()) + " bytes)");
    readExtensions(in, voxOffset, true, img.header);
    if (options.headerOnly) {
        // Still make sure the voxels the header promises fit in the file.
        if (in.exactSizeKnown() && img.header.dataBytes() > in.maxSize() - voxOffset)
            throw FormatError(path, "dim", "", "voxels need " + toString(img.header.dataBytes()) + " bytes from vox_offset " +
                                                   toString(voxOffset) + ", file is " + toString(in.maxSize()) + " bytes");
        return img;
    }
    readVoxels(in, img);
    return img;
}

}  // namespace

NiftiImage readNifti(const std::string& path, const NiftiReadOptions& options) {
    const Names names = classify(path);
    if (names.role == Role::Single) {
        Input in = openInput(path);
        return readSingle(in, options, path);
    }
    const std::string hdrPath = names.role == Role::Header ? path : companion(names, path);
    Input hin = openInput(hdrPath);
    Parsed p = readHeader(hin, false);
    NiftiImage img;
    img.header = std::move(p.header);
    img.headerPath = hdrPath;
    img.dataPath = hdrPath;
    if (!p.pairMagic) {
        // 'n+1' in a .hdr: the voxels follow in the same file despite the name.
        if (img.header.voxOffset < nifti_layout::n1::size + 4) img.header.voxOffset = nifti_layout::n1::size + 4;
        readExtensions(hin, static_cast<uint64_t>(img.header.voxOffset), true, img.header);
        if (!options.headerOnly) readVoxels(hin, img);
        return img;
    }
    readExtensions(hin, std::numeric_limits<uint64_t>::max(), false, img.header);
    if (options.headerOnly) return img;
    img.dataPath = names.role == Role::Image ? path : companion(names, path);
    Input din = openInput(img.dataPath);
    readVoxels(din, img);
    return img;
}

NiftiHeader readNiftiHeader(const std::string& path) {
    NiftiReadOptions o;
    o.headerOnly = true;
    return readNifti(path, o).header;
}

NiftiImage readNiftiFromMemory(const uint8_t* bytes, size_t size, const std::string& name) {
    auto copy = std::make_shared<std::vector<uint8_t>>(bytes, bytes + size);
    const uint8_t* d = copy->data();
    Input in(std::shared_ptr<const void>(copy, copy.get()), d, copy->size(), name, false);
    return readSingle(in, {}, name);
}

}  // namespace boldcast

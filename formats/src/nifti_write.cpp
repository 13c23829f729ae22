// The NIfTI-1 / NIfTI-2 writer: single files and pairs, plain or gzip, either
// byte order. Output is written under temporary names and renamed into place
// only when complete, so a failure never leaves a partial image behind.
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>

#include "boldcast/error.h"
#include "boldcast/nifti.h"
#include "boldcast/text.h"
#include "boldcast/atomic_file.h"
#include "byteswap.h"
#include "gzip.h"
#include "nifti_layout.h"

namespace boldcast {

namespace {


class HeaderBytes {
public:
    HeaderBytes(size_t size, bool swap) : b_(size, 0), swap_(swap) {}
    template <class T>
    void put(size_t off, T v) {
        uint8_t tmp[sizeof(T)];
        std::memcpy(tmp, &v, sizeof(T));
        if (swap_) swapUnits(tmp, 1, static_cast<int>(sizeof(T)));
        std::memcpy(b_.data() + off, tmp, sizeof(T));
    }
    void text(size_t off, size_t capacity, const std::string& s, const std::string& file, const char* field) {
        if (s.size() >= capacity)
            throw FormatError(file, field, "'" + s + "'", "longer than the " + toString(capacity - 1) + " characters the header holds");
        std::memcpy(b_.data() + off, s.data(), s.size());
    }
    void raw(size_t off, const void* p, size_t n) { std::memcpy(b_.data() + off, p, n); }
    std::vector<uint8_t>& bytes() { return b_; }

private:
    std::vector<uint8_t> b_;
    bool swap_;
};

template <class T>
T narrow(int64_t v, const std::string& file, const std::string& field) {
    if (v < std::numeric_limits<T>::min() || v > std::numeric_limits<T>::max())
        throw FormatError(file, field, toString(v), "does not fit the NIfTI-1 header's 16-bit field; write NIfTI-2");
    return static_cast<T>(v);
}

std::vector<uint8_t> encodeHeader(const NiftiHeader& h, const NiftiWriteOptions& o, bool pair, int64_t voxOffset,
                                  const std::string& file) {
    using namespace nifti_layout;
    const bool swap = o.byteOrder != nativeByteOrder();
    if (o.format == NiftiFormat::Nifti2) {
        HeaderBytes b(n2::size, swap);
        b.put<int32_t>(n2::sizeof_hdr, n2::size);
        const uint8_t magic[8] = {'n', static_cast<uint8_t>(pair ? 'i' : '+'), '2', 0, '\r', '\n', 0x1a, '\n'};
        b.raw(n2::magic, magic, 8);
        b.put<int16_t>(n2::datatype, static_cast<int16_t>(h.datatype));
        b.put<int16_t>(n2::bitpix, static_cast<int16_t>(bytesPerVoxel(h.datatype) * 8));
        b.put<int64_t>(n2::dim, h.ndim);
        for (int i = 0; i < 7; ++i) b.put<int64_t>(n2::dim + 8 * (i + 1), i < h.ndim ? h.dims[i] : 1);
        for (int i = 0; i < 3; ++i) b.put<double>(n2::intent_p1 + 8 * i, h.intentP[i]);
        for (int i = 0; i < 8; ++i) b.put<double>(n2::pixdim + 8 * i, h.pixdim[i]);
        b.put<int64_t>(n2::vox_offset, voxOffset);
        b.put<double>(n2::scl_slope, h.sclSlope);
        b.put<double>(n2::scl_inter, h.sclInter);
        b.put<double>(n2::cal_max, h.calMax);
        b.put<double>(n2::cal_min, h.calMin);
        b.put<double>(n2::slice_duration, h.sliceDuration);
        b.put<double>(n2::toffset, h.toffset);
        b.put<int64_t>(n2::slice_start, h.sliceStart);
        b.put<int64_t>(n2::slice_end, h.sliceEnd);
        b.text(n2::descrip, 80, h.description, file, "descrip");
        b.text(n2::aux_file, 24, h.auxFile, file, "aux_file");
        b.put<int32_t>(n2::qform_code, h.qformCode);
        b.put<int32_t>(n2::sform_code, h.sformCode);
        b.put<double>(n2::quatern_b, h.quaternB);
        b.put<double>(n2::quatern_c, h.quaternC);
        b.put<double>(n2::quatern_d, h.quaternD);
        b.put<double>(n2::qoffset_x, h.qoffsetX);
        b.put<double>(n2::qoffset_y, h.qoffsetY);
        b.put<double>(n2::qoffset_z, h.qoffsetZ);
        for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 4; ++c) b.put<double>(n2::srow_x + 32 * r + 8 * c, h.srow[r][c]);
        b.put<int32_t>(n2::slice_code, h.sliceCode);
        b.put<int32_t>(n2::xyzt_units, h.xyztUnits);
        b.put<int32_t>(n2::intent_code, h.intentCode);
        b.text(n2::intent_name, 16, h.intentName, file, "intent_name");
        b.put<uint8_t>(n2::dim_info, static_cast<uint8_t>(h.dimInfo));
        return std::move(b.bytes());
    }
    if (o.format != NiftiFormat::Nifti1)
        throw Error(file + ": writing " + formatName(o.format) + " is not supported; write nifti1 or nifti2");
    HeaderBytes b(n1::size, swap);
    b.put<int32_t>(n1::sizeof_hdr, n1::size);
    b.raw(n1::magic, pair ? "ni1" : "n+1", 4);
    b.put<uint8_t>(n1::dim_info, static_cast<uint8_t>(h.dimInfo));
    b.put<int16_t>(n1::dim, static_cast<int16_t>(h.ndim));
    for (int i = 0; i < 7; ++i)
        b.put<int16_t>(n1::dim + 2 * (i + 1),
                       narrow<int16_t>(i < h.ndim ? h.dims[i] : 1, file, "dim[" + toString(i + 1) + "]"));
    for (int i = 0; i < 3; ++i) b.put<float>(n1::intent_p1 + 4 * i, static_cast<float>(h.intentP[i]));
    b.put<int16_t>(n1::intent_code, narrow<int16_t>(h.intentCode, file, "intent_code"));
    b.put<int16_t>(n1::datatype, static_cast<int16_t>(h.datatype));
    b.put<int16_t>(n1::bitpix, static_cast<int16_t>(bytesPerVoxel(h.datatype) * 8));
    b.put<int16_t>(n1::slice_start, narrow<int16_t>(h.sliceStart, file, "slice_start"));
    for (int i = 0; i < 8; ++i) b.put<float>(n1::pixdim + 4 * i, static_cast<float>(h.pixdim[i]));
    b.put<float>(n1::vox_offset, static_cast<float>(voxOffset));
    b.put<float>(n1::scl_slope, static_cast<float>(h.sclSlope));
    b.put<float>(n1::scl_inter, static_cast<float>(h.sclInter));
    b.put<int16_t>(n1::slice_end, narrow<int16_t>(h.sliceEnd, file, "slice_end"));
    b.put<uint8_t>(n1::slice_code, static_cast<uint8_t>(h.sliceCode));
    b.put<uint8_t>(n1::xyzt_units, static_cast<uint8_t>(h.xyztUnits));
    b.put<float>(n1::cal_max, static_cast<float>(h.calMax));
    b.put<float>(n1::cal_min, static_cast<float>(h.calMin));
    b.put<float>(n1::slice_duration, static_cast<float>(h.sliceDuration));
    b.put<float>(n1::toffset, static_cast<float>(h.toffset));
    b.text(n1::descrip, 80, h.description, file, "descrip");
    b.text(n1::aux_file, 24, h.auxFile, file, "aux_file");
    b.put<int16_t>(n1::qform_code, narrow<int16_t>(h.qformCode, file, "qform_code"));
    b.put<int16_t>(n1::sform_code, narrow<int16_t>(h.sformCode, file, "sform_code"));
    b.put<float>(n1::quatern_b, static_cast<float>(h.quaternB));
    b.put<float>(n1::quatern_c, static_cast<float>(h.quaternC));
    b.put<float>(n1::quatern_d, static_cast<float>(h.quaternD));
    b.put<float>(n1::qoffset_x, static_cast<float>(h.qoffsetX));
    b.put<float>(n1::qoffset_y, static_cast<float>(h.qoffsetY));
    b.put<float>(n1::qoffset_z, static_cast<float>(h.qoffsetZ));
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) b.put<float>(n1::srow_x + 16 * r + 4 * c, static_cast<float>(h.srow[r][c]));
    b.text(n1::intent_name, 16, h.intentName, file, "intent_name");
    return std::move(b.bytes());
}

// The 4-byte extender and the extension chain, in the output byte order.
std::vector<uint8_t> encodeExtensions(const NiftiHeader& h, bool swap, const std::string& file) {
    std::vector<uint8_t> out(4, 0);
    if (h.extensions.empty()) return out;
    out[0] = 1;
    for (const NiftiExtension& e : h.extensions) {
        // esize covers the 8-byte head and is padded to a multiple of 16.
        const size_t esize = (e.data.size() + 8 + 15) / 16 * 16;
        if (esize > static_cast<size_t>(std::numeric_limits<int32_t>::max()))
            throw FormatError(file, "esize", toString(esize), "extension too large");
        int32_t head[2] = {static_cast<int32_t>(esize), e.code};
        if (swap) swapUnits(reinterpret_cast<uint8_t*>(head), 2, 4);
        const size_t at = out.size();
        out.resize(at + esize, 0);
        std::memcpy(out.data() + at, head, 8);
        std::memcpy(out.data() + at + 8, e.data.data(), e.data.size());
    }
    return out;
}

// An output file, plain or gzip. Large gzip outputs are written as several
// concatenated members, which every gzip reader accepts, so memory stays bounded.
class PendingFile {
public:
    PendingFile(std::string finalPath, bool gzip, int level) : file_(std::move(finalPath)), gzip_(gzip), level_(level) {}

    void write(const uint8_t* p, size_t n) {
        if (!gzip_) {
            file_.write(p, n);
            return;
        }
        pending_.insert(pending_.end(), p, p + n);
        if (pending_.size() >= (64u << 20)) flushGzipMember();
    }
    void finish() {
        if (gzip_ && (!pending_.empty() || !wroteMember_)) flushGzipMember();
    }
    void commit() { file_.commit(); }

private:
    void flushGzipMember() {
        std::vector<uint8_t> z;
        gzipAppend(z, pending_.data(), pending_.size(), level_, file_.path());
        pending_.clear();
        wroteMember_ = true;
        file_.write(z.data(), z.size());
    }

    AtomicFile file_;
    bool gzip_;
    int level_;
    bool wroteMember_ = false;
    std::vector<uint8_t> pending_;
};

void writeVoxels(PendingFile& out, const NiftiImage& image, bool swap) {
    const uint8_t* src = image.bytes();
    const size_t total = image.byteCount();
    const int width = bytesPerComponent(image.header.datatype);
    if (!swap || width == 1) {
        out.write(src, total);
        return;
    }
    std::vector<uint8_t> chunk;
    const size_t step = (size_t(8) << 20) / static_cast<size_t>(width) * static_cast<size_t>(width);
    for (size_t at = 0; at < total; at += step) {
        const size_t n = std::min(step, total - at);
        chunk.assign(src + at, src + at + n);
        swapUnits(chunk.data(), n / static_cast<size_t>(width), width);
        out.write(chunk.data(), n);
    }
}

}  // namespace

struct NiftiStreamWriter::Impl {
    std::unique_ptr<PendingFile> out;
    NiftiHeader header;
    bool swap = false;
    uint64_t volumeBytes = 0, volumes = 0, written = 0;
    std::string path;
    std::vector<uint8_t> chunk;
};

NiftiStreamWriter::NiftiStreamWriter(const std::string& path, const NiftiHeader& header, const NiftiWriteOptions& options)
    : impl_(std::make_unique<Impl>()) {
    if (header.ndim < 1 || header.ndim > 7) throw FormatError(path, "dim[0]", toString(header.ndim), "must be 1..7");
    const bool gz = endsWithNoCase(path, ".gz");
    const std::string base = gz ? path.substr(0, path.size() - 3) : path;
    if (endsWithNoCase(base, ".hdr") || endsWithNoCase(base, ".img"))
        throw Error(path + ": streamed writing supports single files (.nii, .nii.gz), not .hdr/.img pairs");
    Impl& w = *impl_;
    w.path = path;
    w.header = header;
    w.swap = options.byteOrder != nativeByteOrder();
    w.volumeBytes = header.voxelsPerVolume() * static_cast<uint64_t>(bytesPerVoxel(header.datatype));
    w.volumes = header.voxelsPerVolume() ? header.voxelCount() / header.voxelsPerVolume() : 0;
    const std::vector<uint8_t> ext = encodeExtensions(header, w.swap, path);
    const int hdrSize = options.format == NiftiFormat::Nifti2 ? nifti_layout::n2::size : nifti_layout::n1::size;
    const std::vector<uint8_t> hdr = encodeHeader(header, options, false, static_cast<int64_t>(hdrSize + ext.size()), path);
    w.out = std::make_unique<PendingFile>(path, gz, options.gzipLevel);
    w.out->write(hdr.data(), hdr.size());
    w.out->write(ext.data(), ext.size());
}

NiftiStreamWriter::~NiftiStreamWriter() = default;

void NiftiStreamWriter::writeVolume(const void* nativeVoxels) {
    Impl& w = *impl_;
    if (w.written >= w.volumes) throw Error(w.path + ": more than the " + toString(w.volumes) + " volumes the header declares");
    const auto* p = static_cast<const uint8_t*>(nativeVoxels);
    const int width = bytesPerComponent(w.header.datatype);
    if (w.swap && width > 1) {
        w.chunk.assign(p, p + w.volumeBytes);
        swapUnits(w.chunk.data(), w.chunk.size() / static_cast<size_t>(width), width);
        w.out->write(w.chunk.data(), w.chunk.size());
    } else {
        w.out->write(p, static_cast<size_t>(w.volumeBytes));
    }
    ++w.written;
}

void NiftiStreamWriter::commit() {
    Impl& w = *impl_;
    if (w.written != w.volumes)
        throw Error(w.path + ": " + toString(w.written) + " of the " + toString(w.volumes) + " declared volumes were written");
    w.out->finish();
    w.out->commit();
}

void writeNifti(const std::string& path, const NiftiImage& image, const NiftiWriteOptions& options) {
    const NiftiHeader& h = image.header;
    if (image.bytes() == nullptr && h.dataBytes() != 0) throw Error(path + ": image has no voxels to write");
    if (image.byteCount() != h.dataBytes())
        throw Error(path + ": image holds " + toString(image.byteCount()) + " voxel bytes, header describes " +
                    toString(h.dataBytes()));
    if (h.ndim < 1 || h.ndim > 7) throw FormatError(path, "dim[0]", toString(h.ndim), "must be 1..7");

    const bool gz = endsWithNoCase(path, ".gz");
    const std::string base = gz ? path.substr(0, path.size() - 3) : path;
    const bool pair = endsWithNoCase(base, ".hdr") || endsWithNoCase(base, ".img");
    const std::string stem = pair ? base.substr(0, base.size() - 4) : base;
    const std::string gzs = gz ? path.substr(path.size() - 3) : "";
    const bool upper = pair && std::isupper(static_cast<unsigned char>(base[base.size() - 3]));
    const std::string hdrPath = pair ? stem + (upper ? ".HDR" : ".hdr") + gzs : path;
    const std::string imgPath = pair ? stem + (upper ? ".IMG" : ".img") + gzs : path;

    // Where the stored bytes are, relative to the requested order.
    const ByteOrder native = nativeByteOrder();
    const ByteOrder stored = image.needsSwap() ? (native == ByteOrder::Little ? ByteOrder::Big : ByteOrder::Little) : native;
    const bool swapVoxels = stored != options.byteOrder;
    const bool swapHeader = options.byteOrder != native;

    const std::vector<uint8_t> ext = encodeExtensions(h, swapHeader, path);
    const int hdrSize = options.format == NiftiFormat::Nifti2 ? nifti_layout::n2::size : nifti_layout::n1::size;
    const int64_t voxOffset = pair ? 0 : static_cast<int64_t>(hdrSize + ext.size());
    const std::vector<uint8_t> hdr = encodeHeader(h, options, pair, voxOffset, path);

    PendingFile hf(hdrPath, gz, options.gzipLevel);
    hf.write(hdr.data(), hdr.size());
    hf.write(ext.data(), ext.size());
    if (!pair) {
        writeVoxels(hf, image, swapVoxels);
        hf.finish();
        hf.commit();
        return;
    }
    PendingFile imf(imgPath, gz, options.gzipLevel);
    writeVoxels(imf, image, swapVoxels);
    hf.finish();
    imf.finish();
    imf.commit();
    hf.commit();
}

void setAffine(NiftiHeader& h, const Mat4& a, int sformCode, int qformCode) {
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) h.srow[r][c] = a[r][c];
    h.sformCode = sformCode;
    h.qformCode = qformCode;

    // qform, as nifti1_io's mat44_to_quatern: zooms are the column lengths,
    // the rotation the orthogonal matrix nearest to the normalised columns,
    // qfac the sign of its determinant.
    Mat3 m{};
    double zoom[3];
    for (int c = 0; c < 3; ++c) {
        zoom[c] = std::sqrt(a[0][c] * a[0][c] + a[1][c] * a[1][c] + a[2][c] * a[2][c]);
        if (zoom[c] == 0.0) zoom[c] = 1.0;
        for (int r = 0; r < 3; ++r) m[r][c] = a[r][c] / zoom[c];
    }
    Mat3 q = nearestOrthogonal(m);
    const double det = q[0][0] * (q[1][1] * q[2][2] - q[1][2] * q[2][1]) -
                       q[0][1] * (q[1][0] * q[2][2] - q[1][2] * q[2][0]) +
                       q[0][2] * (q[1][0] * q[2][1] - q[1][1] * q[2][0]);
    double qfac = 1.0;
    if (det < 0) {
        qfac = -1.0;
        for (int r = 0; r < 3; ++r) q[r][2] = -q[r][2];
    }
    const double r11 = q[0][0], r12 = q[0][1], r13 = q[0][2];
    const double r21 = q[1][0], r22 = q[1][1], r23 = q[1][2];
    const double r31 = q[2][0], r32 = q[2][1], r33 = q[2][2];
    double qa = r11 + r22 + r33 + 1.0, qb, qc, qd;
    if (qa > 0.5) {
        qa = 0.5 * std::sqrt(qa);
        qb = 0.25 * (r32 - r23) / qa;
        qc = 0.25 * (r13 - r31) / qa;
        qd = 0.25 * (r21 - r12) / qa;
    } else {
        const double xd = 1.0 + r11 - (r22 + r33), yd = 1.0 + r22 - (r11 + r33);
        if (xd > 1.0) {
            qb = 0.5 * std::sqrt(xd);
            qc = 0.25 * (r12 + r21) / qb;
            qd = 0.25 * (r13 + r31) / qb;
            qa = 0.25 * (r32 - r23) / qb;
        } else if (yd > 1.0) {
            qc = 0.5 * std::sqrt(yd);
            qb = 0.25 * (r12 + r21) / qc;
            qd = 0.25 * (r23 + r32) / qc;
            qa = 0.25 * (r13 - r31) / qc;
        } else {
            const double zd = 1.0 + r33 - (r11 + r22);
            qd = 0.5 * std::sqrt(zd);
            qb = 0.25 * (r13 + r31) / qd;
            qc = 0.25 * (r23 + r32) / qd;
            qa = 0.25 * (r21 - r12) / qd;
        }
        if (qa < 0.0) {
            qb = -qb;
            qc = -qc;
            qd = -qd;
        }
    }
    h.quaternB = qb;
    h.quaternC = qc;
    h.quaternD = qd;
    h.qoffsetX = a[0][3];
    h.qoffsetY = a[1][3];
    h.qoffsetZ = a[2][3];
    h.pixdim[0] = qfac;
    for (int i = 0; i < 3; ++i) h.pixdim[i + 1] = zoom[i];
}

}  // namespace boldcast

// Voxel-axis orientation (as nibabel's io_orientation) and reorientation to RAS+.
#include <cmath>
#include <cstring>

#include "boldcast/error.h"
#include "boldcast/nifti.h"

namespace boldcast {

std::string AxisOrientation::code() const {
    static const char pos[3] = {'R', 'A', 'S'}, neg[3] = {'L', 'P', 'I'};
    std::string s;
    for (int i = 0; i < 3; ++i) s += flip[i] ? neg[worldAxis[i]] : pos[worldAxis[i]];
    return s;
}

AxisOrientation axisOrientation(const Mat4& affine) {
    // Normalise the columns (voxel sizes), take the nearest orthogonal matrix,
    // then repeatedly assign the largest remaining |entry|: its column is a
    // voxel axis, its row the world axis that voxel axis follows.
    Mat3 m{};
    for (int c = 0; c < 3; ++c) {
        double n = std::sqrt(affine[0][c] * affine[0][c] + affine[1][c] * affine[1][c] + affine[2][c] * affine[2][c]);
        if (n == 0.0) n = 1.0;
        for (int r = 0; r < 3; ++r) m[r][c] = affine[r][c] / n;
    }
    const Mat3 q = nearestOrthogonal(m);
    AxisOrientation o;
    bool rowUsed[3] = {false, false, false}, colUsed[3] = {false, false, false};
    for (int step = 0; step < 3; ++step) {
        int br = -1, bc = -1;
        double best = -1.0;
        for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 3; ++c)
                if (!rowUsed[r] && !colUsed[c] && std::fabs(q[r][c]) > best) {
                    best = std::fabs(q[r][c]);
                    br = r;
                    bc = c;
                }
        rowUsed[br] = colUsed[bc] = true;
        o.worldAxis[bc] = br;
        o.flip[bc] = q[br][bc] < 0;
    }
    return o;
}

NiftiImage reorientToRAS(const NiftiImage& image) {
    const NiftiHeader& in = image.header;
    const Mat4 affine = in.bestAffine();
    const AxisOrientation o = axisOrientation(affine);

    // For output axis j (R, A, S): the input axis that follows it and whether it is reversed.
    int src[3];
    bool rev[3];
    for (int i = 0; i < 3; ++i) {
        src[o.worldAxis[i]] = i;
        rev[o.worldAxis[i]] = o.flip[i];
    }
    NiftiHeader out = in;
    int64_t n[3], outN[3];
    for (int i = 0; i < 3; ++i) n[i] = in.dims[i];
    for (int j = 0; j < 3; ++j) outN[j] = n[src[j]];
    for (int j = 0; j < 3; ++j) out.dims[j] = outN[j];
    out.ndim = std::max(in.ndim, 3);
    for (int j = 0; j < 3; ++j) out.pixdim[j + 1] = in.pixdim[src[j] + 1];

    // new index -> old index: old[src[j]] = rev[j] ? n-1-new[j] : new[j].
    Mat4 t{};
    t[3][3] = 1.0;
    for (int j = 0; j < 3; ++j) {
        t[src[j]][j] = rev[j] ? -1.0 : 1.0;
        t[src[j]][3] = rev[j] ? static_cast<double>(n[src[j]] - 1) : 0.0;
    }
    const Mat4 newAffine = multiply(affine, t);
    const int sformCode = in.sformCode > 0 ? in.sformCode : (in.qformCode > 0 ? in.qformCode : 2);
    const int qformCode = in.qformCode > 0 ? in.qformCode : sformCode;
    if (out.format == NiftiFormat::Analyze75) out.format = NiftiFormat::Nifti1;
    setAffine(out, newAffine, sformCode, qformCode);

    // Strides of the input in voxels; copy voxel-sized elements (all components together).
    const size_t bpv = static_cast<size_t>(bytesPerVoxel(in.datatype));
    const uint64_t volume = in.voxelsPerVolume();
    const uint64_t volumes = volume ? in.voxelCount() / volume : 0;
    const uint64_t stride[3] = {1, static_cast<uint64_t>(n[0]), static_cast<uint64_t>(n[0] * n[1])};
    std::vector<uint8_t> dst(image.byteCount());
    const uint8_t* s = image.bytes();
    // Per output axis: input offset of index 0 and the signed step, in voxels.
    int64_t base = 0, step[3];
    for (int j = 0; j < 3; ++j) {
        const int64_t st = static_cast<int64_t>(stride[src[j]]);
        step[j] = rev[j] ? -st : st;
        if (rev[j]) base += (outN[j] - 1) * st;
    }
    uint64_t w = 0;
    for (uint64_t v = 0; v < volumes; ++v) {
        const int64_t vbase = static_cast<int64_t>(v * volume) + base;
        for (int64_t k = 0; k < outN[2]; ++k)
            for (int64_t jj = 0; jj < outN[1]; ++jj) {
                int64_t at = vbase + k * step[2] + jj * step[1];
                for (int64_t i = 0; i < outN[0]; ++i, at += step[0], ++w)
                    std::memcpy(dst.data() + w * bpv, s + static_cast<uint64_t>(at) * bpv, bpv);
            }
    }
    NiftiImage r;
    r.header = std::move(out);
    r.headerPath = image.headerPath;
    r.dataPath = image.dataPath;
    // The copy keeps the stored byte order; say so, then bring it to native.
    r.setOwned(std::move(dst), !image.needsSwap());
    r.toNativeByteOrder();
    return r;
}

}  // namespace boldcast

// libFuzzer target for the NIfTI reader: any byte string must either parse
// into an image whose every voxel can be read, or fail with boldcast::Error.
// Anything else (a crash, a sanitizer report, another exception type, a
// broken invariant) is a bug. Built with -fsanitize=fuzzer,address,undefined
// as fuzz_nifti under clang, and as fuzz_nifti_replay (with
// standalone_main.cpp) everywhere, which replays fuzz/corpus/nifti in CTest.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "boldcast/error.h"
#include "boldcast/nifti.h"

namespace {

[[noreturn]] void broken(const char* what) {
    std::fprintf(stderr, "fuzz_nifti: invariant broken: %s\n", what);
    std::abort();
}

volatile double g_sink = 0.0;  // keeps the reads from being optimised away

void touchHeader(const boldcast::NiftiHeader& h) {
    using namespace boldcast;
    if (h.ndim < 1 || h.ndim > 7) broken("ndim outside 1..7 after a successful read");
    double s = 0.0;
    const Mat4 best = h.bestAffine();
    const Mat4 q = h.qformAffine();
    const Mat4 sf = h.sformAffine();
    const Mat4 p = h.pixdimAffine();
    for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) s += best[r][c] + q[r][c] + sf[r][c] + p[r][c];
    s += h.trSeconds();
    s += static_cast<double>(h.timepoints());
    s += static_cast<double>(h.voxelsPerVolume());
    (void)h.affineSource();
    (void)formatName(h.format);
    (void)dataTypeName(h.datatype);
    (void)spaceUnitName(h.xyztUnits);
    (void)timeUnitName(h.xyztUnits);
    AxisOrientation o = axisOrientation(best);
    s += static_cast<double>(o.code().size());
    for (const NiftiExtension& e : h.extensions) {
        if (e.size < 8 || static_cast<size_t>(e.size) - 8 != e.data.size())
            broken("extension size does not match its data");
        for (uint8_t b : e.data) s += b;
    }
    g_sink = g_sink + s;
}

void touchVoxels(const boldcast::NiftiImage& img) {
    using namespace boldcast;
    const NiftiHeader& h = img.header;
    const uint64_t n = img.voxelCount();
    if (n != h.voxelCount()) broken("voxelCount differs between image and header");
    if (h.dataBytes() != n * static_cast<uint64_t>(bytesPerVoxel(h.datatype)))
        broken("dataBytes != voxelCount * bytesPerVoxel");
    if (img.byteCount() < h.dataBytes()) broken("fewer voxel bytes than the header describes");
    if (n > 0 && img.bytes() == nullptr) broken("no voxel bytes for a non-empty image");

    double s = 0.0;
    // Every stored byte, first and last above all.
    const uint8_t* b = img.bytes();
    const size_t nb = static_cast<size_t>(h.dataBytes());
    for (size_t i = 0; i < nb; ++i) s += b[i];

    const int comps = componentsPerVoxel(h.datatype);
    if (n > 0)
        for (int c = 0; c < comps; ++c) s += img.rawValue(0, c) + img.rawValue(n - 1, c);

    if (!isColour(h.datatype)) {
        std::vector<double> buf(static_cast<size_t>(std::min<uint64_t>(n, 4096)));
        for (uint64_t first = 0; first < n; first += buf.size()) {
            const uint64_t count = std::min<uint64_t>(buf.size(), n - first);
            img.valuesToDouble(buf.data(), first, count);
            for (uint64_t i = 0; i < count; ++i)
                if (!std::isnan(buf[i])) s += buf[i];
        }
        if (n > 0) {
            const double v = img.value(n - 1);
            if (!std::isnan(v)) s += v;
            float f = 0.0f;
            img.valuesToFloat(&f, n - 1, 1);
            if (!std::isnan(f)) s += f;
        }
        if (n <= (1u << 16)) {
            const auto all = img.toFloat32();
            if (all.size() != n) broken("toFloat32 size != voxelCount");
        }
    }

    if (h.ndim >= 3 && n > 0) {
        const NiftiImage ras = reorientToRAS(img);
        if (ras.voxelCount() != n) broken("reorientToRAS changed the voxel count");
        if (ras.byteCount() < ras.header.dataBytes()) broken("reoriented image has too few bytes");
        const uint8_t* rb = ras.bytes();
        for (size_t i = 0, m = static_cast<size_t>(ras.header.dataBytes()); i < m; ++i) s += rb[i];
        touchHeader(ras.header);
    }
    g_sink = g_sink + s;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    try {
        boldcast::NiftiImage img = boldcast::readNiftiFromMemory(data, size, "fuzz.nii");
        touchHeader(img.header);
        touchVoxels(img);
        img.toNativeByteOrder();
        touchVoxels(img);
    } catch (const boldcast::Error&) {
        // Rejected with a proper error: fine.
    }
    return 0;
}

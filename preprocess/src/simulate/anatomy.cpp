// The simulator's structural: Colin27, another NIfTI or an analytic head, its
// head and brain masks, the T2*-like map the functional baseline comes from,
// and the structural image the run carries.
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "boldcast/error.h"
#include "simulate_internal.h"

namespace boldcast {
namespace sim {

namespace {

constexpr const char* kColin27 = "/usr/share/mricron/templates/ch2.nii.gz";

// An analytic head on Colin27's grid: an ellipsoidal brain (grey ribbon of
// varying thickness over white matter, sulci, a midline fissure, ventricles),
// a CSF layer, skull and scalp; T1-like intensities on Colin27's scale.
Structural analyticHead(uint64_t seed) {
    Structural s;
    s.source = "analytic";
    s.dims = {181, 217, 181};
    s.affine = {{{1, 0, 0, -90}, {0, 1, 0, -125}, {0, 0, 1, -71}, {0, 0, 0, 1}}};
    s.spacing = {1, 1, 1};
    s.formCode = 2;
    const size_t n = voxelCount(s.dims);
    s.t1.assign(n, 0.0f);
    s.head.assign(n, 0);
    s.brain.assign(n, 0);
    const Vec3 c{0.0, -17.0, 6.0}, r{68.0, 86.0, 70.0};
    const Dims d = s.dims;
    tbb::parallel_for(tbb::blocked_range<int64_t>(0, d[2]), [&](const tbb::blocked_range<int64_t>& range) {
        for (int64_t k = range.begin(); k != range.end(); ++k)
            for (int64_t j = 0; j < d[1]; ++j)
                for (int64_t i = 0; i < d[0]; ++i) {
                    const size_t v = static_cast<size_t>(i + d[0] * (j + d[1] * k));
                    const double x = static_cast<double>(i) - 90.0, y = static_cast<double>(j) - 125.0,
                                 z = static_cast<double>(k) - 71.0;
                    const double px = x - c[0], py = y - c[1], pz = z - c[2];
                    const double len = std::sqrt(px * px + py * py + pz * pz);
                    const double rho = std::sqrt((px / r[0]) * (px / r[0]) + (py / r[1]) * (py / r[1]) + (pz / r[2]) * (pz / r[2]));
                    // Distance from the brain surface along the ray from the centre (+ outside).
                    const double outsideMm = rho > 1e-9 ? (rho - 1.0) * len / rho : -len;
                    const double texture = 8.0 * (uniformOpen(counterHash(seed, kStreamTexture, v, 0)) - 0.5);
                    double value;
                    if (outsideMm > 14.0) {
                        value = 0.0;
                    } else if (outsideMm > 8.0) {
                        value = 150.0 + 2.0 * texture;  // scalp
                    } else if (outsideMm > 2.5) {
                        value = 18.0 + 0.5 * texture;  // skull
                    } else if (outsideMm > 0.0) {
                        value = 32.0 + 0.5 * texture;  // CSF over the brain
                    } else {
                        const double depth = -outsideMm;
                        // Folding: where g > 0 grey matter reaches fold mm deeper
                        // (a gyrus seen from below: a sulcus), CSF down its middle.
                        const double g1 = std::sin(0.34 * x + 0.7) * std::sin(0.29 * y) * std::sin(0.31 * z + 1.3);
                        const double g2 = std::sin(0.13 * x - 0.17 * y + 0.11 * z + 0.4);
                        const double g = 0.7 * g1 + 0.3 * g2;
                        const double fold = 12.0 * std::max(0.0, g + 0.15);
                        const double thickness = 2.5 + (1.0 + g2);
                        auto inEllipsoid = [&](double cx, double cy, double cz, double rx, double ry, double rz) {
                            const double ex = (std::fabs(x) - cx) / rx, ey = (y - cy) / ry, ez = (z - cz) / rz;
                            return ex * ex + ey * ey + ez * ez <= 1.0;
                        };
                        const bool ventricle = inEllipsoid(9.0, -8.0, 14.0, 5.0, 22.0, 8.0);
                        const bool deepGrey = inEllipsoid(11.0, -18.0, 4.0, 7.0, 10.0, 7.0) ||  // thalamus
                                              inEllipsoid(24.0, 2.0, 2.0, 5.0, 12.0, 8.0);      // putamen
                        const bool sulcus = g > 0.72 && depth < fold;
                        const bool fissure = std::fabs(x) < 1.5 && depth < 30.0;
                        if (ventricle || sulcus || fissure)
                            value = 34.0 + 0.5 * texture;
                        else if (deepGrey || depth < thickness + fold)
                            value = 85.0 + texture;  // grey matter
                        else
                            value = 112.0 + texture;  // white matter
                        s.brain[v] = 1;
                    }
                    if (outsideMm <= 14.0) s.head[v] = 1;
                    s.t1[v] = static_cast<float>(std::clamp(std::round(value), 0.0, 255.0));
                }
    });
    s.stored = s.t1;
    s.storedType = DataType::UInt8;
    return s;
}

// Head and brain masks of a T1 on Colin27's scale: head = the largest
// component above 30, holes filled; brain = the grey/white range (55..140)
// eroded by 5 mm so the scalp and skull fall away, its largest component
// dilated back by 6 mm within the head's voxels above 40, then closed by 3 mm
// and filled so sulcal and ventricular CSF belong to it. On Colin27 this
// agrees with ch2bet.nii.gz at Dice 0.96.
void deriveMasks(Structural& s) {
    const size_t n = voxelCount(s.dims);
    s.head.assign(n, 0);
    for (size_t v = 0; v < n; ++v) s.head[v] = s.t1[v] > 30.0f ? 1 : 0;
    keepLargestComponent(s.head, s.dims);
    fillHoles(s.head, s.dims);

    // Grey and white matter lie between CSF/bone (dark) and scalp fat (bright).
    std::vector<uint8_t> tissue(n);
    for (size_t v = 0; v < n; ++v) tissue[v] = s.head[v] && s.t1[v] > 55.0f && s.t1[v] < 140.0f ? 1 : 0;
    std::vector<uint8_t> core = erode(tissue, s.dims, s.spacing, 5.0);
    keepLargestComponent(core, s.dims);
    std::vector<uint8_t> brain = dilate(core, s.dims, s.spacing, 6.0);
    for (size_t v = 0; v < n; ++v) brain[v] = brain[v] && s.head[v] && s.t1[v] > 40.0f ? 1 : 0;
    brain = erode(dilate(brain, s.dims, s.spacing, 3.0), s.dims, s.spacing, 3.0);
    for (size_t v = 0; v < n; ++v) brain[v] = brain[v] && s.head[v] ? 1 : 0;
    fillHoles(brain, s.dims);
    s.brain = std::move(brain);
}

}  // namespace

Structural loadStructural(const SimulateOptions& o) {
    std::string path = o.structural;
    bool colin = false;
    if (path.empty()) {
        std::error_code ec;
        if (!std::filesystem::exists(kColin27, ec)) return analyticHead(o.seed);
        path = kColin27;
        colin = true;
    } else if (path == "analytic") {
        return analyticHead(o.seed);
    }
    const NiftiImage img = readNifti(path);
    const NiftiHeader& h = img.header;
    if (isColour(h.datatype) || isComplex(h.datatype))
        throw FormatError(path, "datatype", dataTypeName(h.datatype), "the structural must be a scalar image");
    Structural s;
    s.source = colin ? "colin27" : "nifti";
    s.path = path;
    s.dims = {h.dims[0], h.dims[1], h.dims[2]};
    s.affine = h.bestAffine();
    for (int c = 0; c < 3; ++c) s.spacing[c] = columnNorm(s.affine, c);
    s.formCode = h.sformCode > 0 ? h.sformCode : (h.qformCode > 0 ? h.qformCode : 2);
    const size_t n = voxelCount(s.dims);
    s.stored.resize(n);
    img.valuesToFloat(s.stored.data(), 0, n);  // the first volume
    for (float& v : s.stored)
        if (!std::isfinite(v)) v = 0.0f;
    s.storedType = h.datatype == DataType::UInt8 && h.slope() == 1.0 && h.inter() == 0.0 ? DataType::UInt8 : DataType::Float32;

    // Put the intensities on Colin27's scale: its 99th percentile of non-zero
    // voxels is 175 (scalp and white matter), so other T1s are scaled to match.
    std::vector<float> nonzero;
    nonzero.reserve(n);
    for (float v : s.stored)
        if (v > 0.0f) nonzero.push_back(v);
    if (nonzero.empty()) throw FormatError(path, "voxels", "all <= 0", "the structural has no positive intensities");
    const size_t at = static_cast<size_t>(0.99 * static_cast<double>(nonzero.size() - 1));
    std::nth_element(nonzero.begin(), nonzero.begin() + static_cast<std::ptrdiff_t>(at), nonzero.end());
    const double p99 = nonzero[at];
    const double scale = colin ? 1.0 : 175.0 / p99;
    s.t1.resize(n);
    for (size_t v = 0; v < n; ++v) s.t1[v] = static_cast<float>(s.stored[v] * scale);
    deriveMasks(s);
    return s;
}

bool structuralDependsOnSeed(const SimulateOptions& o) {
    if (o.structural == "analytic") return true;
    std::error_code ec;
    return o.structural.empty() && !std::filesystem::exists(kColin27, ec);
}

// T2*-like intensity of a structural voxel: in the brain, white matter (T1
// bright) 650, grey 900, CSF (T1 dark) 1300; other head tissue 60 + 0.8·T1;
// outside the head 0 (the background is added on the functional grid).
float t2StarOf(float t1, bool head, bool brain) {
    if (brain) {
        const double x = t1;
        if (x <= 35.0) return 1300.0f;
        if (x <= 85.0) return static_cast<float>(1300.0 - (x - 35.0) * 8.0);
        if (x <= 115.0) return static_cast<float>(900.0 - (x - 85.0) * (250.0 / 30.0));
        return 650.0f;
    }
    if (head) return static_cast<float>(std::min(60.0 + 0.8 * t1, 300.0));
    return 0.0f;
}

// The structural as the run's image: its own grid (Seed) or resampled
// trilinearly to 0.7 mm over the same box (Hcp).
NiftiImage structuralImage(const Structural& s, SimulateSize size, Json& info) {
    Dims dims = s.dims;
    Mat4 affine = s.affine;
    std::vector<float> values;
    const std::vector<float>* src = &s.stored;
    if (size == SimulateSize::Hcp) {
        // World bounding box of the voxel centres, padded by one source voxel.
        Vec3 lo{1e300, 1e300, 1e300}, hi{-1e300, -1e300, -1e300};
        for (int corner = 0; corner < 8; ++corner) {
            const Vec3 idx{(corner & 1) ? static_cast<double>(s.dims[0] - 1) : 0.0,
                           (corner & 2) ? static_cast<double>(s.dims[1] - 1) : 0.0,
                           (corner & 4) ? static_cast<double>(s.dims[2] - 1) : 0.0};
            const Vec3 w = transformPoint(s.affine, idx);
            for (int a = 0; a < 3; ++a) {
                lo[a] = std::min(lo[a], w[a]);
                hi[a] = std::max(hi[a], w[a]);
            }
        }
        const double step = 0.7;
        for (int a = 0; a < 3; ++a) {
            const double extent = hi[a] - lo[a] + s.spacing[a];
            dims[a] = static_cast<int64_t>(std::ceil(extent / step - 1e-9)) + 1;
        }
        affine = {{{step, 0, 0, lo[0]}, {0, step, 0, lo[1]}, {0, 0, step, lo[2]}, {0, 0, 0, 1}}};
        const Mat4 toSource = multiply(inverseAffine(s.affine), affine);
        values.resize(voxelCount(dims));
        const Dims sd = s.dims;
        tbb::parallel_for(tbb::blocked_range<int64_t>(0, dims[2]), [&](const tbb::blocked_range<int64_t>& range) {
            for (int64_t k = range.begin(); k != range.end(); ++k)
                for (int64_t j = 0; j < dims[1]; ++j)
                    for (int64_t i = 0; i < dims[0]; ++i) {
                        const Vec3 q = transformPoint(toSource, {static_cast<double>(i), static_cast<double>(j),
                                                                 static_cast<double>(k)});
                        double value, unused;
                        trilinear2(s.stored.data(), s.stored.data(), sd, q[0], q[1], q[2], value, unused);
                        values[static_cast<size_t>(i + dims[0] * (j + dims[1] * k))] = static_cast<float>(value);
                    }
        });
        src = &values;
    }
    NiftiHeader h = makeHeader({dims[0], dims[1], dims[2]}, s.storedType);
    setAffine(h, affine, s.formCode, s.formCode);
    h.description = s.source == "analytic" ? "boldcast simulate: analytic head" : "boldcast simulate: structural";
    const size_t n = voxelCount(dims);
    std::vector<uint8_t> bytes(n * static_cast<size_t>(bytesPerVoxel(s.storedType)));
    if (s.storedType == DataType::UInt8) {
        for (size_t v = 0; v < n; ++v) bytes[v] = static_cast<uint8_t>(std::clamp(std::round((*src)[v]), 0.0f, 255.0f));
    } else {
        std::memcpy(bytes.data(), src->data(), n * sizeof(float));
    }
    info = Json::object();
    info.set("dims", Json::arrayOf(std::vector<int64_t>{dims[0], dims[1], dims[2]}));
    info.set("voxelSizeMm", Json::arrayOf(std::vector<double>{columnNorm(affine, 0), columnNorm(affine, 1), columnNorm(affine, 2)}));
    info.set("affine", affineRows(affine));
    info.set("datatype", dataTypeName(s.storedType));
    return NiftiImage(std::move(h), std::move(bytes));
}

}  // namespace sim
}  // namespace boldcast

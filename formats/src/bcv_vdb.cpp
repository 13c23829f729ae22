#include "boldcast/bcv_vdb.h"

#include <cmath>

#include "boldcast/error.h"
#include "boldcast/vdb_io.h"

namespace boldcast {

namespace {

void sameGrid(const Grid& a, const Grid& b, const std::string& vdbPath, const std::string& grid) {
    if (a.dims != b.dims)
        throw FormatError(vdbPath, "grid " + grid + " dims",
                          toString(b.dims[0]) + "x" + toString(b.dims[1]) + "x" + toString(b.dims[2]),
                          "the .bcv has " + toString(a.dims[0]) + "x" + toString(a.dims[1]) + "x" + toString(a.dims[2]));
    const double d = maxAbsDifference(a.indexToWorld, b.indexToWorld);
    if (d > 1e-6) throw FormatError(vdbPath, "grid " + grid + " transform", "", "differs from the .bcv affine by " + toString(d) + " mm");
}

std::string voxelName(const Grid& g, size_t i) {
    const int64_t x = static_cast<int64_t>(i) % g.dims[0], y = (static_cast<int64_t>(i) / g.dims[0]) % g.dims[1],
                  z = static_cast<int64_t>(i) / (g.dims[0] * g.dims[1]);
    return "voxel (" + toString(x) + "," + toString(y) + "," + toString(z) + ")";
}

}  // namespace

// The writer stores q = round((v - offset) / step), the quotient computed in double
// (activity: offset 0, |q| <= 32767; structural: |q| <= 65535), and the reader returns
// d = float32(offset + step * q) (activity: float32(q * step), one rounding). So
//   |d - v| <= |offset + step q - v|           half a step, plus the double rounding
//                                              of the quotient: step |q| 2^-52
//            + |d - (offset + step q)|         float32 rounding of the result: half an
//                                              ulp, 2^-24 |d| (1 + 2^-23), 2^-150 if subnormal
//            + the double rounding of offset + step q: 2^-52 (|offset| + |d|).
// With |q| < 65536 every double-rounding term, and the rounding of this sum and of the
// comparison's subtraction, stay below 2^-40 (|offset| + |v| + |d| + 65536 step).
double bcvQuantizationTolerance(double step, double offset, double source, double dequantized) {
    return 0.5 * step + 0x1p-24 * std::fabs(dequantized) + 0x1p-149 +
           0x1p-40 * (std::fabs(offset) + std::fabs(source) + std::fabs(dequantized) + 65536.0 * step);
}

Json verifyBcvAgainstVdb(const BcvFile& bcv, const std::string& vdbPath) {
    const VdbContent vdb = readVdb(vdbPath);
    Json summary = Json::object();
    uint64_t compared = 0;
    if (bcv.hasStructural() != vdb.hasStructural)
        throw FormatError(vdbPath, "grid structural", vdb.hasStructural ? "present" : "absent",
                          std::string("the .bcv ") + (bcv.hasStructural() ? "has" : "has no") + " structural volume");
    if (bcv.hasStructural()) {
        const FloatVolume s = bcv.structuralVolume();
        sameGrid(s.grid, vdb.structural.grid, vdbPath, "structural");
        for (size_t i = 0; i < s.voxels.size(); ++i) {
            const float v = vdb.structural.voxels[i];
            if (v == 0.0f) continue;  // inactive in the .vdb (at or below its activity floor)
            const double tol = bcvQuantizationTolerance(bcv.structuralScale(), bcv.structuralOffset(), v, s.voxels[i]);
            if (std::fabs(static_cast<double>(v) - s.voxels[i]) > tol)
                throw FormatError(vdbPath, "grid structural " + voxelName(s.grid, i), toString(v),
                                  "the .bcv holds " + toString(s.voxels[i]) + " (tolerance " + toString(tol) + ")");
            ++compared;
        }
    }
    if (static_cast<int64_t>(vdb.activity.size()) != bcv.timesteps())
        throw FormatError(vdbPath, "activity grids", toString(vdb.activity.size()),
                          "the .bcv has " + toString(bcv.timesteps()) + " time steps");
    for (int64_t t = 0; t < bcv.timesteps(); ++t) {
        const VdbActivityStep& step = vdb.activity[static_cast<size_t>(t)];
        const std::string grid = "activity step " + toString(t);
        if (step.timeIndex != t) throw FormatError(vdbPath, grid + " time_index", toString(step.timeIndex), "expected " + toString(t));
        const FloatVolume a = bcv.stepActivity(t);
        sameGrid(a.grid, step.volume.grid, vdbPath, grid);
        const double scale = bcv.stepInfo(t).scale;
        for (size_t i = 0; i < a.voxels.size(); ++i) {
            const double tol = bcvQuantizationTolerance(scale, 0.0, step.volume.voxels[i], a.voxels[i]);
            if (std::fabs(static_cast<double>(step.volume.voxels[i]) - a.voxels[i]) > tol)
                throw FormatError(vdbPath, grid + " " + voxelName(a.grid, i), toString(step.volume.voxels[i]),
                                  "the .bcv holds " + toString(a.voxels[i]) + " (tolerance " + toString(tol) + ")");
        }
        compared += a.voxels.size();
    }
    summary.set("against", vdbPath);
    summary.set("voxels_compared", static_cast<unsigned long long>(compared));
    summary.set("timesteps", static_cast<long long>(bcv.timesteps()));
    return summary;
}

}  // namespace boldcast

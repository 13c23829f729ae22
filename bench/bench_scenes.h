// The scenes bench_render and bench_gl share: Colin27 (ch2) packed as a
// structural-only .bcv, and the VTK peer's two transfer functions.
#pragma once

#include <algorithm>
#include <string>

#include "boldcast/bcv.h"
#include "boldcast/nifti.h"

namespace boldcast::bench {

// Opacity 0 up to 25 % of the data range, rising to 0.08 at its top (grey).
constexpr const char* kTranslucentTf = "0:0,0.25:0,1:0.08";
// The scalp bump: 0 -> 0.8 at 55 % -> 0 at 80 %.
constexpr const char* kOpaqueTf = "0:0,0.2:0,0.55:0.8,0.8:0,1:0";

// Writes DIR/ch2.bcv from /usr/share/mricron/templates/ch2.nii.gz; hi gets the largest value.
inline std::string writeCh2Bcv(const std::string& dir, float& hi) {
    const NiftiImage ch2 = readNifti("/usr/share/mricron/templates/ch2.nii.gz");
    FloatVolume v;
    v.grid.dims = {ch2.header.dims[0], ch2.header.dims[1], ch2.header.dims[2]};
    v.grid.indexToWorld = ch2.header.bestAffine();
    v.voxels.resize(v.grid.voxelCount());
    ch2.valuesToFloat(v.voxels.data(), 0, v.voxels.size());
    hi = *std::max_element(v.voxels.begin(), v.voxels.end());
    const std::string path = dir + "/ch2.bcv";
    BcvWriter w(path, {});
    w.setStructural(v);
    w.finish(Json::object());
    return path;
}

}  // namespace boldcast::bench

// What `boldcast info` reports about a NIfTI image, as JSON and as text.
#pragma once

#include <cstdint>
#include <string>

#include "boldcast/json.h"
#include "boldcast/nifti.h"

namespace boldcast {

// Over the scaled values of all voxels, accumulated in double. min, max and
// mean skip NaNs (0 voxels counted -> NaN). Colour images: over every
// component; complex images: over magnitudes.
struct VoxelStats {
    double min = 0.0, max = 0.0, mean = 0.0;
    uint64_t nonzero = 0;  // voxels whose value is not 0 (NaN counts as non-zero)
    uint64_t nan = 0;
    uint64_t count = 0;    // values visited
};

VoxelStats computeStats(const NiftiImage& image);

Json niftiInfoJson(const NiftiImage& image, const VoxelStats* stats);
std::string niftiInfoText(const NiftiImage& image, const VoxelStats* stats);

}  // namespace boldcast

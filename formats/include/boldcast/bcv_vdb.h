// Checks that a .vdb holds the same volumes as a .bcv (what `boldcast verify --against` runs).
#pragma once

#include <string>

#include "boldcast/bcv.h"
#include "boldcast/json.h"

namespace boldcast {

// Structural: every active (non-zero) .vdb voxel equals the .bcv's dequantized
// value within half a quantization step. Activity: every voxel of every step
// within half that step's quantization scale, the same steps and time indexes,
// the same grids (dims and affines to 1e-6 mm). Throws FormatError naming the
// grid, the voxel and both values; returns a summary of what was compared.
Json verifyBcvAgainstVdb(const BcvFile& bcv, const std::string& vdbPath);

}  // namespace boldcast

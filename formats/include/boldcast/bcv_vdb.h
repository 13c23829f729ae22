// Checks that a .vdb holds the same volumes as a .bcv (what `boldcast verify --against` runs).
#pragma once

#include <string>

#include "boldcast/bcv.h"
#include "boldcast/json.h"

namespace boldcast {

// Structural: every active (non-zero) .vdb voxel equals the .bcv's dequantized
// value within bcvQuantizationTolerance. Activity: every voxel of every step
// within that tolerance for the step's scale, the same steps and time indexes,
// the same grids (dims and affines to 1e-6 mm). Throws FormatError naming the
// grid, the voxel and both values; returns a summary of what was compared.
Json verifyBcvAgainstVdb(const BcvFile& bcv, const std::string& vdbPath);

// How far the .bcv's dequantized value may lie from the float32 `source` the
// writer quantized with `step` (and `offset`): half a step plus the float32
// rounding of the dequantized value, plus a bound on every double rounding.
double bcvQuantizationTolerance(double step, double offset, double source, double dequantized);

}  // namespace boldcast

// Rigid coregistration of a functional run's mean to its structural, by normalized mutual
// information (Studholme: NMI = (H(A) + H(B)) / H(A, B)), which needs no common contrast.
// The functional and structural headers place both in one world (RAS+ mm); coregistration
// finds the rigid correction C (world -> world) such that the functional voxel with index x
// lies at C · affine · x in the structural's world. prep composes it with the functional
// affine (no resampling: the functional data keep their grid) and records it.
// The parameters follow MotionParameters' conventions (boldcast/simulate.h) about the
// functional grid's centre c: C(p) = R(p - c) + c + t, R = Rz·Ry·Rx.
// The search: a coarse level (both images smoothed, the structural sampled at the functional
// mask's points subsampled to about coarseMm) from several starting rotations, the best
// refined by Powell's method at the native level. docs/prep.md has the figures.
// Bad input (an empty mask, no overlap) and a result beyond the bounds throw boldcast::Error.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "boldcast/simulate.h"
#include "boldcast/volume.h"

namespace boldcast {

struct CoregisterOptions {
    int bins = 32;              // joint histogram bins per image (intensities between robust percentiles)
    double coarseMm = 4.0;      // the coarse level's point spacing
    double coarseFwhmMm = 8.0;  // smoothing of both images at the coarse level
    double nativeFwhmMm = 4.0;  // at the native level (0: none); it lowers the bias of sampling a fine structural at coarse points
    // The multi-start: rotations (degrees, about x, y, z) tried at the coarse level, each
    // with translations from the centres of mass; the best few are refined.
    std::vector<std::array<double, 3>> startRotationsDegrees = {
        {0, 0, 0}, {10, 0, 0}, {-10, 0, 0}, {0, 10, 0}, {0, -10, 0}, {0, 0, 10}, {0, 0, -10}};
    double toleranceMm = 0.01;  // Powell stops when no point of the mask moves more than this
    int maxEvaluations = 4000;  // per search (each start's, each refinement); a refinement that reaches it is an error
    double maxTranslationMm = 30.0;  // a result beyond either bound is an error
    double maxRotationDegrees = 30.0;
};

struct CoregisterResult {
    MotionParameters correction;  // functional world -> structural world, about the functional grid's centre
    Mat4 worldCorrection = identity4();  // the same as a matrix: the corrected affine is worldCorrection · affine
    double nmi = 0.0;         // at the result (native level)
    double nmiHeaders = 0.0;  // at the headers' alignment (identity), same level
    int evaluations = 0;      // cost evaluations over both levels
    // False when no start found an NMI above nmiHeaders: the correction is then the identity
    // (never worse than the headers) and nmi is nmiHeaders.
    bool improved = false;
};

// `functionalMean` on the functional grid, `mask` (functional grid, nonzero = in; empty = every
// voxel) selects the points; `structural` on its own grid. `what` names the run in errors.
CoregisterResult coregisterRigid(const FloatVolume& functionalMean, const std::vector<uint8_t>& mask,
                                 const FloatVolume& structural, const CoregisterOptions& options,
                                 const std::string& what);

// NMI of two series of n values, each binned into `bins` equal bins between its own minimum and
// maximum (hard binning, the same entropies as the search uses): 2 when one series' bins are a
// one-to-one map of the other's (an image with itself, or negated), about 1 for independent ones.
double normalizedMutualInformation(const float* a, const float* b, size_t n, int bins);

}  // namespace boldcast

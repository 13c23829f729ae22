// Signal processing stages of `boldcast prep`, each usable (and tested) alone.
// Volumes are dense float arrays, i fastest (see boldcast/volume.h); time
// series are contiguous float arrays of one voxel's values over time.
// Invalid arguments (negative or non-finite σ, a dimension < 1, a null
// pointer, an order < 0, too few time points, ...) throw boldcast::Error
// naming the function, the argument and its value.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace boldcast {

// σ in voxels of each axis for a Gaussian of the given FWHM in mm:
// σ = FWHM / (2·sqrt(2·ln 2)) / voxel size of that axis. (2·sqrt(2 ln 2) = 2.35482.)
std::array<double, 3> fwhmToSigmaVoxels(double fwhmMm, const std::array<double, 3>& voxelSizeMm);

// A normalised, truncated (at ceil(3·σ)) sampled Gaussian kernel; σ = 0 gives {1}.
// 2·ceil(3σ) + 1 taps, the centre at index ceil(3σ).
std::vector<float> gaussianKernel(double sigma);

// Separable 3D Gaussian smoothing in place (σ per axis in voxels; an axis with
// σ = 0 is left alone). Borders: the kernel is renormalised over the voxels
// inside the volume (and, when `mask` is given, inside the mask), so a constant
// volume stays constant and nothing bleeds in from outside the brain.
// Mask semantics (mask[v] != 0 is inside): an in-mask voxel becomes the
// Gaussian-weighted mean of the in-mask voxels only, with the full 3D kernel
// renormalised over them (normalised convolution, exact and separable);
// out-of-mask voxels are left unchanged and contribute nothing. Without a mask
// every voxel is inside. Runs in parallel (TBB) over lines of voxels; results
// are bitwise identical at any thread count. Accumulates in double. With a
// mask it allocates two temporary float volumes (numerator, denominator).
void smoothGaussian3D(float* volume, const std::array<int64_t, 3>& dims, const std::array<double, 3>& sigmaVoxels,
                      const uint8_t* mask = nullptr);

// Temporal Gaussian smoothing of one series (σ in volumes), renormalised at the ends.
// The kernel is gaussianKernel(σ)'s (truncated at ceil(3σ)); n = 0 does nothing.
void smoothGaussian1D(float* series, size_t n, double sigma, std::vector<float>& scratch);

// AFNI's default polynomial order for a run: 1 + floor(duration / 150 s), with
// duration = timepoints·TR. A duration within 1e-6 (relative) below a multiple
// of 150 s counts as reaching it, so a TR stored as float (0.9f) gives the
// order the exact TR would. timepoints >= 1 and TR > 0.
int afniPolortOrder(size_t timepoints, double trSeconds);

// Removes the least-squares polynomial of the given order (0 = the mean) from
// each series, exactly (Legendre basis over t in [-1, 1], computed in double).
// The Legendre rows are orthonormalised by modified Gram-Schmidt (twice) in
// double, so high orders (10+ over a thousand points) stay exact.
// Requires order >= 0 and timepoints >= order + 1.
class PolynomialDetrender {
public:
    PolynomialDetrender(size_t timepoints, int order);
    // Fits and removes the polynomial; `coefficients` (order + 1 values, in the
    // orthonormal Legendre basis) receives the fit when non-null.
    void detrend(float* series, double* coefficients = nullptr) const;
    // The fitted polynomial's value at time point t for the given coefficients.
    double evaluate(const double* coefficients, size_t t) const;
    int order() const { return order_; }

private:
    size_t n_;
    int order_;
    std::vector<double> basis_;  // (order + 1) x n, orthonormal rows
};

// FSL-style high-pass: removes a Gaussian-weighted running line with
// σ = cutoff / (2·TR) volumes (as fslmaths -bptf), then restores the mean.
// As FSL: weights exp(-t²/(2σ²)) over |t| <= floor(3σ) clipped at the ends of
// the series, the local line's value at t subtracted, then the series mean
// added back. When floor(3σ) < 1 or n < 2 the series is left unchanged (FSL
// does not filter then either). cutoff > 0 and TR > 0 (finite).
void highpassFsl(float* series, size_t n, double cutoffSeconds, double trSeconds, std::vector<float>& scratch);

// Median of values (copied; NaN-free input). n >= 1; an even count gives the
// mean of the middle two.
double median(const float* values, size_t n, std::vector<float>& scratch);

// Robust noise σ of a series: median(|x[t+1] - x[t]|) / (0.6745·√2), which a
// slow task signal barely moves (differences cancel it) but white noise sets.
// n >= 2.
double robustNoiseSigma(const float* series, size_t n, std::vector<float>& scratch);

// Zeroes 26-connected clusters of same-sign voxels with |value| >= floor that
// have fewer than minVoxels voxels; voxels with |value| < floor are zeroed too.
// Positive and negative values form separate clusters. Returns the number of
// voxels kept. Zero voxels (and NaN, which counts as below the floor) are
// background, never part of a cluster. floor >= 0, minVoxels >= 0 (0 or 1
// keeps every cluster). Labelling is iterative (a FIFO flood fill with a
// visited bit per voxel), so any volume size is safe for the stack.
uint64_t clusterCleanup(float* volume, const std::array<int64_t, 3>& dims, float floor, int64_t minVoxels);

}  // namespace boldcast

// Rigid (6 degrees of freedom) realignment of a run's volumes to a reference on the same grid.
// Parameters are MotionParameters (boldcast/simulate.h), fMRIPrep's conventions: a point p of
// the reference is at R(p - c) + c + t in the volume, R = Rz·Ry·Rx, c the grid's centre (world mm
// through the grid's affine), so estimates compare directly with SimulatedRun::motion.
// The fit: Gauss–Newton on the sum of squared differences inside a mask, the Jacobian the
// reference's world gradient times the rigid transform's (compositional updates, so it is
// computed once per level, as SPM), a global intensity scale as a seventh parameter, Geman–McClure
// weights (iteratively reweighted, the scale fixed at each level's start) so that activation does
// not pull the fit, and two levels: smoothed to coarseFwhmMm and subsampled to about coarseMm, then
// every mask voxel, smoothed to nativeFwhmMm. Trilinear (or cubic) interpolation. docs/prep.md has the figures.
// Bad input, a fit that does not converge, leaves the grid or moves more than the bounds
// throws boldcast::Error naming the volume; no estimate is ever NaN.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "boldcast/affine.h"
#include "boldcast/nifti.h"
#include "boldcast/simulate.h"

namespace boldcast {

struct RealignGrid {
    std::array<int64_t, 3> dims{};
    Mat4 affine = identity4();  // index -> world (mm)
};

enum class RealignReference { First, Volume, Mean };
// Linear: trilinear. Cubic: Keys' cubic convolution (Catmull-Rom, 64 taps), about 4x the time.
enum class RealignInterpolation { Linear, Cubic };

struct RealignOptions {
    // First: volume 0; Volume: referenceVolume; Mean: a first pass (the coarse level only) to referenceVolume (0 unless
    // set), then every volume to the mean of the volumes resampled by that pass.
    RealignReference reference = RealignReference::Mean;
    int64_t referenceVolume = 0;
    RealignInterpolation interpolation = RealignInterpolation::Linear;  // of each volume, in the fit and for the mean
    double coarseMm = 8.0;       // the coarse level's sample spacing (each axis steps round(coarseMm / voxel), at least 1)
    double coarseFwhmMm = 6.0;   // the coarse level's smoothing (both images)
    double nativeFwhmMm = 4.0;   // the native level's smoothing (0: none); it lowers trilinear interpolation's bias
    int maxIterations = 100;     // per level
    double toleranceMm = 1e-2;   // converged when no mask point moves more than this in one step
    double robustScale = 2.5;    // Geman–McClure scale in robust σ (1.4826·median |residual|); 0: plain least squares
    double maxTranslationMm = 20.0;
    double maxRotationDegrees = 20.0;
};

// One volume's fit.
struct RigidFit {
    MotionParameters motion;
    double scale = 1.0;  // the volume's intensity over the reference's
    int iterations = 0;  // over both levels
    double lastStepMm = 0.0;
};

// The rigid transform (world -> world) of the parameters about centre c: p -> R(p - c) + c + t.
Mat4 rigidTransform(const MotionParameters& m, const Vec3& centre);
// The parameters of a rigid transform (inverse of rigidTransform; rot_y in [-90°, 90°]).
MotionParameters rigidParameters(const Mat4& transform, const Vec3& centre);
// d(rigidTransform(m, c)·p)/d(trans_x .. rot_z): 3 rows (x, y, z) of 6 columns.
std::array<std::array<double, 6>, 3> rigidPointJacobian(const MotionParameters& m, const Vec3& centre, const Vec3& p);
// The grid's centre in world mm (the voxel index (dims - 1) / 2), the simulator's c.
Vec3 realignCentre(const RealignGrid& grid);

// Registers `moving` to `reference` (both float volumes on `grid`, i fastest) inside mask
// (nonzero = in; null = every voxel). `volume` only names the volume in errors.
RigidFit registerRigid(const float* reference, const float* moving, const RealignGrid& grid, const uint8_t* mask,
                       const RealignOptions& options, int64_t volume = 0);

struct RealignResult {
    std::vector<MotionParameters> motion;  // per volume, relative to the reference
    std::vector<double> framewiseDisplacement;  // Power: Σ|Δtrans| + 50 mm·Σ|Δrot|; 0 for volume 0
    std::vector<RigidFit> fits;
    std::vector<float> reference;  // the reference volume the final pass used
};

// Fills out (grid voxels) with volume t as float; called concurrently for different t.
using VolumeReader = std::function<void(int64_t t, float* out)>;

// Realigns every volume of a run (timepoints >= 3) to the reference, in parallel over volumes
// (TBB); the result is identical at any thread count (each volume's fit is serial).
RealignResult realignRun(const VolumeReader& read, int64_t timepoints, const RealignGrid& grid, const uint8_t* mask,
                         const RealignOptions& options);
// A 4D NIfTI run on its best affine.
RealignResult realignRun(const NiftiImage& run, const uint8_t* mask, const RealignOptions& options);

// Resamples `volume` (grid voxels) onto the reference through `motion` (a RealignResult's):
// out(x) = volume(affine⁻¹ · rigidTransform(motion, realignCentre(grid)) · affine · x). A point
// up to half a voxel past a face reads the face (it lies inside the face voxel's extent); one
// further out reads the nearest face too and is marked in `outside` (when not null: set to 1,
// never cleared), so the caller can leave the voxels some volume did not cover out of its mask.
void resampleRigid(const float* volume, const RealignGrid& grid, const MotionParameters& motion,
                   RealignInterpolation interpolation, float* out, uint8_t* outside = nullptr);

// The motion regressors of a run: count 6 = trans_x .. rot_z; 24 = those, their backward
// differences (_derivative1, 0 at the first volume) and the squares of both (_power2,
// _derivative1_power2): Friston's 24, in fMRIPrep's names and order. Columns are not centred.
struct MotionRegressors {
    std::vector<std::string> names;
    std::vector<std::vector<double>> columns;
};
MotionRegressors motionRegressors(const std::vector<MotionParameters>& motion, int count);

// Writes the estimates as a BIDS confounds-style table (fMRIPrep's columns trans_x .. rot_z in mm
// and radians, then framewise_displacement) through an atomic rename: `skipped` leading rows of
// n/a for the volumes not realigned (--skip-volumes), then one row a volume, FD n/a in the first
// realigned row, as fMRIPrep writes it. The table reads back as prep's --confounds.
void writeMotionTsv(const std::string& path, const std::vector<MotionParameters>& motion,
                    const std::vector<double>& framewiseDisplacement, size_t skipped);

// Power's framewise displacement of a parameter series (50 mm head radius); 0 for volume 0.
std::vector<double> powerFramewiseDisplacement(const std::vector<MotionParameters>& motion);

}  // namespace boldcast

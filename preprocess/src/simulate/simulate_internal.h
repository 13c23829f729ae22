// What the parts of `boldcast simulate` share (private to preprocess/src/simulate):
// counter-based random numbers, the structural, the functional grid, and the
// pieces each file makes for simulate() in simulate.cpp to put together.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include <glm/gtc/constants.hpp>

#include "boldcast/affine.h"
#include "boldcast/design.h"
#include "boldcast/json.h"
#include "boldcast/nifti.h"
#include "boldcast/simulate.h"
#include "boldcast/volume.h"
#include "counter_hash.h"

namespace boldcast {
namespace sim {

constexpr double kPi = glm::pi<double>();

// ---------------------------------------------------------------------------
// Counter-based random numbers.

using boldcast::counterHash;  // counter_hash.h: shared with prep's sign flips

// Uniform in (0, 1) from the top 53 bits.
inline double uniformOpen(uint64_t h) { return (static_cast<double>(h >> 11) + 0.5) * (1.0 / 9007199254740992.0); }

// Two independent standard normals from one hash (Box-Muller on its two halves).
inline void normalPair(uint64_t h, double& n1, double& n2) {
    const double u1 = (static_cast<double>(h >> 32) + 0.5) * (1.0 / 4294967296.0);
    const double u2 = static_cast<double>(h & 0xFFFFFFFFULL) * (1.0 / 4294967296.0);
    const double r = std::sqrt(-2.0 * std::log(u1));
    const double a = 2.0 * kPi * u2;
    n1 = r * std::cos(a);
    n2 = r * std::sin(a);
}

// The same in single precision (24-bit uniforms: tails to 5.9 sigma), for the
// per-voxel, per-volume noise where it is most of the run's cost.
inline void normalPairFloat(uint64_t h, float& n1, float& n2) {
    const float u1 = (static_cast<float>(h >> 40) + 0.5f) * (1.0f / 16777216.0f);
    const float u2 = static_cast<float>((h >> 8) & 0xFFFFFFULL) * (1.0f / 16777216.0f);
    const float r = std::sqrt(-2.0f * std::log(u1));
    const float a = 6.28318530718f * u2;
    n1 = r * std::cos(a);
    n2 = r * std::sin(a);
}

enum Stream : uint64_t {
    kStreamNoise = 1,      // (voxel, t): white noise and the coloured field
    kStreamAir = 2,        // (voxel): Rayleigh background outside the head
    kStreamDriftAmp = 3,   // (voxel)
    kStreamDriftPhase = 4, // (voxel)
    kStreamGlobal = 5,     // (k, 0): run-wide drift shape
    kStreamTexture = 6,    // (voxel): analytic head texture
    kStreamMotion = 7,     // (parameter, t): the motion's random walk
    kStreamMotionMix = 8,  // (parameter, k): each parameter's mix of terms and its weight
    kStreamCoregOffset = 9,  // (0 translation / 1 rotation axis, k): the headers' misalignment
    kStreamDrift1fPhase = 10,  // (series, frequency j): the 1/f drift's phases
    kStreamDrift1fMix = 11,    // (voxel, pair of series): each voxel's mix of the per-voxel 1/f series
    kStreamPhysio = 12,        // (k, 0): the cardiac and respiratory rates and phases
};

// ---------------------------------------------------------------------------
// Grids.

using Dims = std::array<int64_t, 3>;

inline size_t voxelCount(const Dims& d) { return static_cast<size_t>(d[0] * d[1] * d[2]); }

inline double columnNorm(const Mat4& a, int c) { return std::sqrt(a[0][c] * a[0][c] + a[1][c] * a[1][c] + a[2][c] * a[2][c]); }

// Rotation by `degrees` in the plane of axes a -> b (a = 1, b = 2: about x; a = 0, b = 1: about z).
Mat4 rotation(int a, int b, double degrees);
// An affine's four rows for the JSON description (no "-0").
Json affineRows(const Mat4& a);
Json vec3Json(const Vec3& v);

// Trilinear interpolation of two volumes on one grid at continuous index
// (x, y, z). Outside the grid (beyond half a voxel of the outer centres) both
// are 0; within that half voxel the edge values are used.
template <class A, class B>
void trilinear2(const A* a, const B* b, const std::array<int64_t, 3>& d, double x, double y, double z, double& va,
                double& vb) {
    va = vb = 0.0;
    if (x < -0.5 || y < -0.5 || z < -0.5 || x > static_cast<double>(d[0]) - 0.5 || y > static_cast<double>(d[1]) - 0.5 ||
        z > static_cast<double>(d[2]) - 0.5)
        return;
    auto split = [](double c, int64_t n, int64_t& i0, int64_t& i1, double& f) {
        const double fl = std::floor(c);
        i0 = static_cast<int64_t>(fl);
        f = c - fl;
        i1 = std::clamp<int64_t>(i0 + 1, 0, n - 1);
        i0 = std::clamp<int64_t>(i0, 0, n - 1);
    };
    int64_t x0, x1, y0, y1, z0, z1;
    double fx, fy, fz;
    split(x, d[0], x0, x1, fx);
    split(y, d[1], y0, y1, fy);
    split(z, d[2], z0, z1, fz);
    const int64_t idx[8] = {x0 + d[0] * (y0 + d[1] * z0), x1 + d[0] * (y0 + d[1] * z0), x0 + d[0] * (y1 + d[1] * z0),
                            x1 + d[0] * (y1 + d[1] * z0), x0 + d[0] * (y0 + d[1] * z1), x1 + d[0] * (y0 + d[1] * z1),
                            x0 + d[0] * (y1 + d[1] * z1), x1 + d[0] * (y1 + d[1] * z1)};
    const double w[8] = {(1 - fx) * (1 - fy) * (1 - fz), fx * (1 - fy) * (1 - fz), (1 - fx) * fy * (1 - fz), fx * fy * (1 - fz),
                         (1 - fx) * (1 - fy) * fz,       fx * (1 - fy) * fz,       (1 - fx) * fy * fz,       fx * fy * fz};
    for (int c = 0; c < 8; ++c) {
        va += w[c] * static_cast<double>(a[idx[c]]);
        vb += w[c] * static_cast<double>(b[idx[c]]);
    }
}

// ---------------------------------------------------------------------------
// Binary morphology on the structural grid (morphology.cpp; masks are 0/1 bytes).

// Erosion / dilation by a ball of `radius` mm (exact Euclidean distances, voxel spacing s).
std::vector<uint8_t> erode(const std::vector<uint8_t>& m, const Dims& d, const Vec3& s, double radius);
std::vector<uint8_t> dilate(const std::vector<uint8_t>& m, const Dims& d, const Vec3& s, double radius);
// Keeps the largest 6-connected component of the set voxels.
void keepLargestComponent(std::vector<uint8_t>& m, const Dims& d);
// Fills holes slice by slice (k fixed).
void fillHoles(std::vector<uint8_t>& m, const Dims& d);

// ---------------------------------------------------------------------------
// The structural and its masks (anatomy.cpp).

struct Structural {
    std::string source;            // "colin27", "analytic" or "nifti"
    std::string path;              // the file read ("" for analytic)
    Dims dims{};
    Mat4 affine = identity4();
    Vec3 spacing{1, 1, 1};
    std::vector<float> t1;         // T1-like intensities on Colin27's scale (0..255)
    std::vector<uint8_t> head, brain;
    DataType storedType = DataType::UInt8;
    std::vector<float> stored;     // intensities as read (unnormalised), for the output image
    int formCode = 2;
};

// Colin27 when installed and no other source is given, the analytic head, or a NIfTI; with head and brain masks.
Structural loadStructural(const SimulateOptions& o);
// Whether loadStructural's result depends on the seed (the analytic head's texture does).
bool structuralDependsOnSeed(const SimulateOptions& o);
// simulateRun on a structural already loaded (a dataset of many runs loads it once).
SimulatedRun simulateWithStructural(const SimulateOptions& o, const Structural& s);
// T2*-like intensity of a structural voxel (the functional baseline's source).
float t2StarOf(float t1, bool head, bool brain);
// The structural as the run's image, and its facts for the description in `info`.
NiftiImage structuralImage(const Structural& s, SimulateSize size, Json& info);

// What `simulate -o` and `simulate --bids` both write (write.cpp): the events table as
// BIDS has it, a header for a 3D volume on the run's functional grid (its sform code, mm),
// and the truth map on that grid.
std::string eventsTsv(const std::vector<Event>& events);
NiftiHeader functionalVolumeHeader(const SimulatedRun& run, DataType type, const std::string& description);
NiftiImage truthImage(const SimulatedRun& run);

// ---------------------------------------------------------------------------
// The functional grid and the anatomy on it (functional_grid.cpp).

struct FunctionalGeometry {
    Dims dims{};
    Vec3 voxelMm{};
    int64_t timepoints = 0;
    double tr = 0.0;
    double blockSeconds = 0.0;
    double firstOnset = 0.0;
};


FunctionalGeometry functionalGeometry(SimulateSize size);

constexpr double kTiltLeftRightDeg = 12.0;
constexpr double kTiltSuperiorDeg = 5.0;
// The oblique, i-flipped functional affine, centred on the structural's brain.
Mat4 functionalAffine(const Structural& s, const FunctionalGeometry& g);

constexpr double kAirRayleighSigma = 32.0;
// Per functional voxel: the T2* map and head mask averaged over the voxel's
// footprint, plus Rayleigh background (the air) where the head does not fill it.
std::vector<float> functionalBaseline(const Structural& s, const FunctionalGeometry& g, const Mat4& A, uint64_t seed);

// Per functional voxel, the structural's tissue class at the voxel's centre: outside the
// brain mask, or by T1 within it (CSF below 60, white matter from 100, grey between).
std::vector<Tissue> functionalTissue(const Structural& s, const Dims& fd, const Mat4& A);

// ---------------------------------------------------------------------------
// Head motion (motion.cpp).

constexpr double kMotionSettleVolumes = 1.5;       // a jerk's decay time constant
constexpr double kMotionSmoothVolumes = 0.75;      // the jerks' smoothing, sigma in volumes
constexpr double kMotionWalkSmoothVolumes = 10.0;  // the random walk's

struct MotionMix {
    double onset = 0, offset = 0, walk = 0, weight = 0;
};
struct MotionModel {
    bool on = false;
    std::vector<MotionParameters> parameters;  // per volume
    MotionMix mix[6];
};
MotionModel motionModel(const SimulateOptions& o, const std::vector<Event>& events, const FunctionalGeometry& g);
// The functional grid's centre in world mm (the rotations' centre).
Vec3 gridCentre(const Mat4& A, const Dims& d);
// World (still) -> world (moved) of a volume's motion is realign.h's rigidTransform.
// The description's "motion".
Json motionJson(const SimulateOptions& o, const MotionModel& m, const Vec3& centre);

// ---------------------------------------------------------------------------
// The headers' known misalignment (coreg_offset.cpp).

struct CoregOffset {
    bool on = false;
    Mat4 error = identity4();  // true world -> the written header's world (the written affine is error · A)
    Vec3 translationDirection{}, rotationAxis{};
    Vec3 centre{};  // the true grid centre (the rotation's)
};
// From the options and the seed: a translation of coregOffsetMm along one direction and a
// rotation of coregOffsetDeg about an axis through the true grid centre.
CoregOffset coregOffset(const SimulateOptions& o, const Vec3& centre);
// The motion as seen in the written header's world: error · M · error⁻¹ about the written centre.
MotionModel motionInHeaderWorld(const MotionModel& m, const CoregOffset& offset, const Vec3& writtenCentre);
// The description's "coregistration": the correction error⁻¹ as MotionParameters about the written centre.
Json coregistrationJson(const SimulateOptions& o, const CoregOffset& offset, const Mat4& trueAffine, const Vec3& writtenCentre);

// ---------------------------------------------------------------------------
// The block design and the BOLD response (hemodynamics.cpp).

// Blocks of blockSeconds on / off from firstOnset, whole blocks only.
std::vector<Event> blockEvents(const FunctionalGeometry& g);
// The block design's predicted response at each volume (t·TR), peak 1.
std::vector<double> blockResponse(const std::vector<Event>& events, int64_t timepoints, double tr);
// Per functional voxel: the peak fractional signal change of the regions
// (`activation`) and the truth map (+1 / -1 inside a region's radius).
void activationMaps(const Mat4& A, const Dims& fd, double activationPercent, std::vector<float>& activation, FloatVolume& truth);
// The description's "design" and "regions".
Json designJson(const FunctionalGeometry& g, const std::vector<Event>& events);
Json regionsJson(const Mat4& A, const Dims& fd, double activationPercent);

// ---------------------------------------------------------------------------
// Noise and drift (noise.cpp).

constexpr double kColouredFwhmMm = 6.0;
constexpr double kDriftPeriodSeconds = 256.0;

// A 1D Gaussian smoothing operator over n positions, renormalised at the
// borders: weights[i * taps + m] for source position i + m - radius, and the
// per-position variance Σw² that it gives white noise of unit variance.
struct AxisKernel {
    int radius = 0;
    int taps = 1;
    std::vector<float> weights;
    std::vector<double> variance;
};

AxisKernel axisKernel(int64_t n, double sigma);
// Separable smoothing of one volume: in -> out, with tmp scratch (all n voxels).
void smoothVolume(const float* in, float* out, float* tmp, const Dims& d, const AxisKernel (&k)[3]);

// The run-wide drift: linear and quadratic (Legendre) terms with random signs
// and sizes, plus a slow sinusoid, per volume; each voxel scales them by its own
// amplitude and shifts the sinusoid by its own phase (VoxelDrift).
struct DriftShape {
    double linear = 0.0, quadratic = 0.0, sinusoid = 0.0;
    std::vector<float> poly, sinT, cosT;  // per volume, scaled to the drift percentage
};
DriftShape driftShape(uint64_t seed, int64_t timepoints, double tr, double driftPercent);

struct VoxelDrift {
    std::vector<float> amp, cosPhase, sinPhase;  // cos and sin already times amp
};
VoxelDrift voxelDrift(uint64_t seed, size_t voxels);

// White noise smoothed to kColouredFwhmMm, and the per-voxel factor that
// brings it back to unit variance.
struct ColouredNoise {
    AxisKernel kernels[3];
    std::vector<float> fieldScale;
};
ColouredNoise colouredNoise(const Dims& fd, const Vec3& voxelMm);

// AR(1) noise over time (simulate.cpp runs it): innovations are dropped once |ρ|^K < kAr1Tail,
// below a float's resolution of the unit-variance state.
constexpr double kAr1Tail = 1e-7;
// K, the innovations a volume's AR(1) state depends on to within kAr1Tail (1 for ρ = 0).
int64_t ar1Taps(double rho);
// The volumes are made in chunks of this many (fixed by ρ and T alone, so the run does not depend
// on the thread count); each chunk rebuilds its state from the K innovations before it.
int64_t ar1ChunkVolumes(double rho);

// 1/f drift: kDrift1fVoxelSeries + 1 series over the run, each Σ_j j^-1/2 cos(2πjt/T + φ_j),
// j = 1..T/2 (power ∝ 1/f), unit σ over the run; series 0 is brain-wide, and each voxel mixes the
// others with random unit-norm weights. A voxel's drift is Σ_m coefficient[v·S + m]·shape[t·S + m]
// (S = kDrift1fVoxelSeries + 1): half its variance from series 0, σ exactly drift1fPercent %.
constexpr int kDrift1fVoxelSeries = 16;
struct Drift1f {
    bool on = false;
    std::vector<float> shape;        // T × S
    std::vector<float> coefficient;  // V × S
};
Drift1f drift1f(uint64_t seed, size_t voxels, int64_t timepoints, double percent);

// Cardiac and respiratory signal at each volume's time t·TR (physio.cpp).
constexpr double kCardiacLowHz = 1.0, kCardiacHighHz = 1.2;
constexpr double kCardiacDriftHz = 0.015;  // the rate's sinusoidal swing, one period over the run
constexpr double kRespiratoryLowHz = 0.25, kRespiratoryHighHz = 0.3;
constexpr double kPhysioHarmonic = 0.5;    // the first harmonic's amplitude, of the fundamental's
constexpr double kPhysioVesselMm = 8.0;    // the superior sagittal sinus's reach
constexpr float kPhysioWeightCsf = 3.0f, kPhysioWeightVessel = 2.0f, kPhysioWeightGrey = 1.0f, kPhysioWeightWhite = 0.5f;
struct Physio {
    bool on = false;
    double cardiacHz = 0, cardiacPhase = 0, cardiacHarmonicPhase = 0, cardiacDriftPhase = 0;
    double respiratoryHz = 0, respiratoryPhase = 0, respiratoryHarmonicPhase = 0;
    std::vector<float> series;   // per volume: cardiac + respiratory, fundamentals of amplitude 1
    std::vector<float> weight;   // per voxel: the weight map × physioPercent / 100
    int64_t vesselVoxels = 0;    // brain voxels within kPhysioVesselMm of the sinus
};
// The cardiac phase at time t (s): 2π∫f, f(t) = cardiacHz + kCardiacDriftHz·sin(2πt/runSeconds + drift phase).
double cardiacPhaseAt(const Physio& p, double t, double runSeconds);
// |f - k/TR| for the nearest integer k: where a sampling at TR puts frequency f.
double aliasedHz(double f, double tr);
Physio physio(const SimulateOptions& o, const Structural& s, const std::vector<Tissue>& tissue, const FunctionalGeometry& g,
              const Mat4& A);

// The description's "noise" (the temporal-noise fields only when one of ar1, drift1f, physio is on).
Json noiseJson(const SimulateOptions& o, const DriftShape& drift, const Physio& physio, const FunctionalGeometry& g);

}  // namespace sim
}  // namespace boldcast

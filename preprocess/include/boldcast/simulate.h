// `boldcast simulate`: a deterministic phantom fMRI run with known truth, for
// tests, the demo, and users without data.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "boldcast/design.h"
#include "boldcast/json.h"
#include "boldcast/nifti.h"
#include "boldcast/volume.h"

namespace boldcast {

// Seed: 64x64x24 voxels of 3.5x3.5x6.5 mm (the slab covers the whole brain),
// 126 volumes, TR 3 s, 30 s blocks; the structural on its own grid.
// Hcp: 104x104x72 voxels of 2 mm, 1200 volumes, TR 0.72 s, 21.6 s blocks
// (30 volumes) from 21.6 s; the structural resampled (trilinear) to 0.7 mm
// over the same box (260x311x260 for Colin27). About 1.9 GB of int16.
// Both grids are oblique (12 degrees about left-right, 5 about superior) with
// i running toward the left (orientation code LAS), sform and qform code 1.
enum class SimulateSize { Seed, Hcp };

struct SimulateOptions {
    SimulateSize size = SimulateSize::Seed;
    uint64_t seed = 1;  // keys every random number (the noise, the drift, the background, the analytic texture)
    // Structural source: "" = Colin27 (/usr/share/mricron/templates/ch2.nii.gz)
    // when installed, else the analytic head; "analytic" forces the analytic head;
    // any other value is a NIfTI path.
    std::string structural;
    double noisePercent = 1.0;   // white noise σ, % of the local baseline intensity
    double colouredPercent = 0.8;  // spatially coloured noise σ (smoothed, FWHM 6 mm), %
    double driftPercent = 2.0;   // slow drift amplitude over the run, %
    double activationPercent = 2.0;  // peak BOLD change of the positive region, %; negative region -0.75 of it
                                     // (0: a null run, and the truth map is all 0)
    // Temporally correlated noise (docs/prep.md, "The simulator"); all three 0: the run is what it was
    // without them, byte for byte.
    // AR(1) coefficient over time of the white and the coloured noise alike, |ar1| < 1: each voxel's
    // noise is e_t = ar1·e_{t-1} + sqrt(1 - ar1²)·w_t from e_0 = w_0, so its σ stays noisePercent
    // (colouredPercent) and the series is stationary from the first volume.
    double ar1 = 0.0;
    // 1/f drift, σ over the run in % of the local baseline: sinusoids at the run's Fourier frequencies
    // j/(T·TR), j = 1..T/2, amplitude ∝ j^-1/2, random phases; half its variance a brain-wide series,
    // half a per-voxel mix (random unit-norm weights) of 16 more such series.
    double drift1fPercent = 0.0;
    // Aliased cardiac (1.0-1.2 Hz, drifting ±0.015 Hz over the run) and respiratory (0.25-0.3 Hz)
    // signal, each a sinusoid plus half its first harmonic, at each volume's time t·TR; the fundamental's
    // amplitude is physioPercent % of the baseline times a weight: CSF 3, within 8 mm of the superior
    // sagittal sinus 2, grey 1, white 0.5, outside the brain 0.
    double physioPercent = 0.0;
    // Rigid head motion, task-correlated (docs/prep.md, "The simulator"): each of the six
    // parameters mixes a jerk at every block onset that settles over a volume or two, a smaller
    // one back at every block end, and a slow random walk, in its own proportions.
    // The largest |trans_x|, |trans_y|, |trans_z| over the run is motionMm; the largest
    // |rot_*| is motionDeg. Both 0: a still head, and the run is what it was without motion.
    double motionMm = 0.0;
    double motionDeg = 0.0;
    // What realigned data still carries, as fractions: motionEdgeFraction of the first-order
    // intensity change -∇I·d at each voxel (d its displacement, mm), plus
    // motionSpinHistory·|∇I|·|d|²/mm (a spin-history-like term).
    double motionEdgeFraction = 0.04;
    double motionSpinHistory = 0.01;
    // A known func -> struct misalignment (docs/prep.md, "The simulator"): the functional runs'
    // headers (sform and qform) are written moved by a rigid transform, a translation of
    // coregOffsetMm mm and a rotation of coregOffsetDeg degrees about the true grid centre, their
    // directions drawn from the seed; the data stay as they were, so the headers lie by that much.
    // SimulatedRun::coregistration undoes it. Each at most 30; both 0: the headers tell the truth.
    double coregOffsetMm = 0.0;
    double coregOffsetDeg = 0.0;
    int threads = 0;  // 0 = all cores; the output is identical at any count
};

// One volume's rigid motion in fMRIPrep's conventions: translations in mm along the world's
// (RAS) x, y, z; rotations in radians about the world's x, y, z axes through the functional
// grid's centre. A point p of the still head is at R(p - c) + c + t in that volume, where
// R = Rz(rot_z)·Ry(rot_y)·Rx(rot_x), c the grid centre and t the translations.
struct MotionParameters {
    double transX = 0, transY = 0, transZ = 0;  // mm
    double rotX = 0, rotY = 0, rotZ = 0;        // radians
};
// The six in that order, under the names fMRIPrep's confounds tables and boldcast's records use.
inline constexpr std::array<const char*, 6> kMotionParameterNames = {"trans_x", "trans_y", "trans_z", "rot_x", "rot_y", "rot_z"};
inline std::array<double, 6> motionValues(const MotionParameters& m) { return {m.transX, m.transY, m.transZ, m.rotX, m.rotY, m.rotZ}; }

// The simulator's tissue classes on the functional grid (the structural at each voxel's centre).
enum class Tissue : uint8_t { Outside = 0, Csf = 1, Grey = 2, White = 3 };

struct SimulatedRun {
    NiftiImage structural;  // float32 or uint8, its own grid
    // int16, 4D, on an oblique grid of its own (sform and qform set), TR set: the still head,
    // as realignment would give it (with motion, plus what realigned data still carries; without,
    // the motion-free run itself).
    NiftiImage functional;
    // The moved head as acquired (each volume sampled at the rigidly moved positions), same grid
    // and type; empty (byteCount() 0) when there is no motion: then it is `functional`.
    NiftiImage raw;
    // One per volume (all zero without motion), in the world of the functional header as written.
    std::vector<MotionParameters> motion;
    // The rigid correction (world -> world) from the functional header's world as written to the
    // structural's: the true affine is coregistration · the written one. The identity without a
    // coregistration offset. The description's "coregistration" gives it as MotionParameters.
    Mat4 coregistration = identity4();
    std::vector<Tissue> tissue;            // functional grid
    std::vector<Event> events;  // block design, trial_type "task"
    FloatVolume truth;          // functional grid (the header's affine as written): +1 positive region, -1 negative, 0 elsewhere
                                // (all 0 when activationPercent is 0)
    Json description;           // grids, TR, regions (world centres, radii), amplitudes, seed;
                                // also the design's onsets and the noise and drift parameters
};

SimulatedRun simulateRun(const SimulateOptions& options);

// The raw (acquired) run: `raw` when the head moved, else `functional`.
const NiftiImage& acquiredRun(const SimulatedRun& run);

// fMRIPrep's desc-confounds_timeseries columns for a run, computed from its realigned
// functional and its motion: trans_x .. rot_z, each with _derivative1, _power2 and
// _derivative1_power2; framewise_displacement (Power: |Δt| summed + 50 mm × |Δrot| summed);
// global_signal, csf, white_matter (means over the brain and the tissue classes);
// a_comp_cor_00..05 (the leading left singular vectors of the WM and CSF voxels' series,
// each detrended by a quadratic, unit norm); dvars and std_dvars. NaN is n/a (first rows of
// the derivative columns, FD and DVARS).
struct SimulatedConfounds {
    std::vector<std::string> columns;
    std::vector<std::vector<double>> rows;  // rows[t][column]
    Json description;                       // the sidecar (.json) fMRIPrep writes beside it
};
SimulatedConfounds simulatedConfounds(const SimulatedRun& run);
// Tab separated, a header row, "n/a" for NaN, numbers as %.10g.
std::string confoundsTsv(const SimulatedConfounds& table);
// The brain mask on the functional grid (the tissue classes other than Outside), 0/1 uint8.
NiftiImage functionalBrainMask(const SimulatedRun& run);

// Writes DIR/struct.nii.gz, DIR/func.nii.gz, DIR/events.tsv, DIR/truth.nii.gz
// (float32, functional grid) and DIR/simulation.json; with motion also DIR/func_raw.nii.gz
// (the moved head; func.nii.gz is then the realigned run) and DIR/confounds.tsv.
// Returns the file paths.
std::vector<std::string> writeSimulatedRun(const SimulatedRun& run, const std::string& directory);

// `boldcast simulate --bids DIR`: a raw BIDS dataset of simulated runs with known truth.
struct SimulateBidsOptions {
    SimulateOptions run;  // its seed is the dataset's; each subject and session gets its own (bidsRunSeed)
    std::string directory;
    int subjects = 1;
    int sessions = 1;     // 1: no ses- level
    std::string task = "motor";
    bool fmriprep = false;  // also derivatives/fmriprep/ (the realigned runs, masks, confounds)
    std::string version;    // the generator's, for GeneratedBy ("" leaves it out)
};
// The seed of subject `subject` (1-based), session `session` (1-based).
uint64_t bidsRunSeed(uint64_t datasetSeed, int subject, int session);
// Writes the dataset (docs/prep.md, "The simulator", has the layout); returns the paths written.
std::vector<std::string> writeSimulatedBids(const SimulateBidsOptions& options);

}  // namespace boldcast

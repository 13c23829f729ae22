// `boldcast prep`: NIfTI in, .bcv (+ .vdb, + activity NIfTI) out.
//
// The pipeline (docs/prep.md has the why of every default):
//   1. drop the first K volumes                       --skip-volumes
//   1a. rigid realignment, the data resampled once     --realign-ref, --realign-interp, --motion-out
//   1b. coregistration to the structural (NMI)         --trust-headers turns it off
//   2. brain mask: given, or from the functional mean (and the structural)
//   3. detrend: Legendre polynomial of order 1 + floor(run / 150 s) (AFNI), or --highpass S (FSL)
//   4. spatial Gaussian smoothing                     --fwhm MM (5)
//   5. temporal Gaussian smoothing                    --tsigma VOLUMES (1)
//   6. baseline                                       --baseline median|mean|first:N|rest
//   7. units                                          --units z|psc|diff
//   8. significance: a voxel's mean squared activity over the run, robust z > --power-z (3.1), in clusters
//   9. cluster-extent cleanup at the floor threshold   --min-cluster N, per time step and sign
// or, with --events, a GLS fit (AR(p) prewhitened; OLS with --ar-order 0) of HRF-convolved task
// regressors + drift + confounds, displaying the fitted task signal where the t map passes the
// chosen threshold (--t-threshold, --p-threshold, --fdr or --cluster-p) in clusters.
//
// Memory stays bounded: the functional run is held once (as stored, int16 for
// most data), per-voxel processing works on slabs of slices, and the results
// go to a scratch store (a temporary file when large) read back one time step
// at a time for the cleanup and the writers, which stream.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "boldcast/json.h"

namespace boldcast {

struct PrepOptions {
    std::string func, structural, events, mask;
    std::string output;          // .bcv (required)
    std::string vdb;             // optional .vdb
    std::string vdbSequence;     // optional directory of per-step .vdb files
    std::string activityNifti;   // optional float32 4D NIfTI of the displayed activity

    // "events" (an OLS fit; needs --events), "design-free", or "" = events when --events is given.
    // Design-free runs may still read --events, for --baseline rest.
    std::string mode;
    int skipVolumes = 0;
    double tr = 0.0;             // 0: from the header
    double highpass = 0.0;       // > 0: FSL-style high-pass with this cutoff (s) instead of the polynomial
    int polort = -1;             // < 0: AFNI's rule
    double fwhm = 5.0;           // mm; 0 turns spatial smoothing off
    double tsigma = 1.0;         // volumes; 0 turns temporal smoothing off (design-free mode only: the
                                 // events fit models the response itself, and smoothing would bias its t)
    std::string baseline = "median";  // median | mean | first:N | rest
    std::string units = "z";          // z | psc | diff
    int64_t minCluster = 10;     // voxels (functional grid); 0 or 1 turns cleanup off
    double floorThreshold = -1;  // < 0: floorSigmas noise sigmas in the chosen units (events mode: 0)
    double tThreshold = 3.1;
    double powerZ = 3.1;         // design-free significance: robust z of a voxel's mean squared activity
    double floorSigmas = 1.0;    // design-free floor, in noise sigmas of the units
    double displaySigmas = 1.0;  // default display threshold, in noise sigmas of the units
    double structWindowLo = 0, structWindowHi = 0;  // both 0: robust 0.5 % / 99.5 % percentiles
    // Confounds (docs/prep.md, "Confounds and censoring"): a confounds table (fMRIPrep's
    // desc-confounds_timeseries.tsv, one row per acquired volume) whose chosen columns are
    // regressed out of every voxel's series in both modes.
    std::string confounds;                     // --confounds TSV
    std::vector<std::string> confoundColumns;  // --confound-columns a,b,... (fMRIPrep's names)
    std::string confoundStrategy;              // --confound-strategy motion6 | motion24 | acompcor | wm-csf
    double fdCensor = 0.0;                     // --fd-censor MM (> 0): volumes whose framewise displacement
                                               // exceeds it are left out of the baseline, noise and GLM estimates
    // Motion (docs/prep.md, "Realignment and coregistration").
    bool realign = true;                   // rigid realignment of the kept volumes (--no-realign: the run is
                                           // already realigned, as fMRIPrep's derivatives are)
    std::string realignRef = "mean";       // first | mean | N (a kept volume's index); mean: after a first pass to 0
    std::string realignInterp = "linear";  // linear | cubic (Keys), in the fit and the one resampling
    std::string motionOut;                 // --motion-out TSV: the estimates in fMRIPrep's columns, with FD
    std::string motionRegressors;          // none | 6 | 24 (Friston); "": 6 in events mode when realigning, else none
    // With a structural: rigid coregistration of the functional mean to it by normalized mutual
    // information, composed with the functional header's affine. false: --trust-headers.
    bool coregister = true;
    // Inference (docs/prep.md, "Inference"). The noise's autocorrelation: AR(arOrder), in events
    // mode per voxel from the OLS residuals (bias corrected, smoothed within tissue over arFwhm mm),
    // the fit then GLS through its whitening; in design-free mode one brain-wide model, from which
    // the noise scale and the effective number of samples come. 0: white noise (today's OLS and the
    // robust-z power rule). -1: the mode's default, AR(1) in events mode (SPM's, FSL's and nipy's
    // order per voxel) and AR(2) for design-free mode's one brain-wide model (which costs nothing
    // and, measured, holds the 1/f drift's null runs where AR(1) does not).
    int arOrder = -1;
    double arFwhm = 8.0;         // mm; 0: each voxel's own estimate
    // The threshold that makes the map (at most one of pThreshold and fdr; clusterP in events mode):
    double pThreshold = 0.0;     // > 0: voxelwise p (two-sided for t) instead of --t-threshold / --power-z
    double fdr = 0.0;            // > 0: Benjamini–Hochberg's q over the mask
    double clusterP = 0.0;       // > 0: cluster extent, family-wise p by sign-flip permutation of the whitened residuals
    int permutations = 1000;     // --cluster-p's permutations (the first is the data unflipped)
    uint64_t seed = 1;           // --cluster-p's sign flips
    std::string statOut;         // --stat-out NIFTI: float32, t (events) or the power test's z (design-free); 0 outside the mask
    std::string designOut;       // --design-out TSV: the events-mode design as fitted (a column a regressor, a row a kept volume)
    int brickSize = 16;
    std::string codec = "zstd";
    bool quiet = false;
    bool progress = true;        // per-stage progress with ETA on stderr (TTY only)
    std::vector<std::string> commandLine;  // recorded in the provenance
};

// Checks the options alone (values, combinations); throws boldcast::Error naming the flag.
void validatePrepOptions(const PrepOptions& options);

// Runs the pipeline; returns the summary `--json` prints (stage times, peak
// memory, sizes, thresholds, counts).
Json runPrep(const PrepOptions& options);

// Dice of the displayed activity against a simulator's truth map, over the
// time steps whose volume lies inside a task block (delayed by `lagSeconds`
// for the haemodynamic response): 2·Σ|D∩T| / Σ(|D| + |T|), where D is the set of
// voxels with activity ≥ threshold (positive) or ≤ −threshold (negative), T the
// truth's +1 / −1 voxels, signs matched. threshold < 0: the file's default.
struct DiceScore {
    double dice = 0.0;
    double threshold = 0.0;
    uint64_t steps = 0;
};
DiceScore scoreAgainstTruth(const std::string& bcvPath, const std::string& truthNifti, const std::string& eventsTsv,
                            double threshold = -1.0, double lagSeconds = 6.0);

}  // namespace boldcast

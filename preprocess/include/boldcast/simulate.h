// `boldcast simulate`: a deterministic phantom fMRI run with known truth, for
// tests, the demo, and users without data.
#pragma once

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
    int threads = 0;  // 0 = all cores; the output is identical at any count
};

struct SimulatedRun {
    NiftiImage structural;  // float32 or uint8, its own grid
    NiftiImage functional;  // int16, 4D, on an oblique grid of its own (sform and qform set), TR set
    std::vector<Event> events;  // block design, trial_type "task"
    FloatVolume truth;          // functional grid: +1 positive region, -1 negative region, 0 elsewhere
    Json description;           // grids, TR, regions (world centres, radii), amplitudes, seed;
                                // also the design's onsets and the noise and drift parameters
};

SimulatedRun simulateRun(const SimulateOptions& options);

// Writes DIR/struct.nii.gz, DIR/func.nii.gz, DIR/events.tsv, DIR/truth.nii.gz
// (float32, functional grid) and DIR/simulation.json; returns the file paths.
std::vector<std::string> writeSimulatedRun(const SimulatedRun& run, const std::string& directory);

}  // namespace boldcast

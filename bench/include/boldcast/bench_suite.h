// `boldcast bench`: the fixed suite of render and pipeline measurements.
//
// Datasets (made on the fly in OUT/work, by `boldcast simulate` and `prep`):
//   seed     the research's sizes: a 256×256×128 structural (Colin27 resampled)
//            and a 64×64×24 run of 126 volumes;
//   colin27  Colin27 (181×217×181) with the same simulated run;
//   hcp      an HCP-scale run (104×104×72 × 1200, the structural at 0.7 mm); full suite only.
// Scenes: opaque (the "skin" preset), translucent (the "translucent" preset), combined
// (structural + activity, the time step advancing every frame) and MIP, the camera
// orbiting 360° over the frames; and "playing, camera still" (the combined scene from
// one oblique view, a time step per frame), measured with reuse (RenderSettings::reuse)
// and skipping each on and off instead, its baseline both off; and the same as a
// side-by-side stereo pair at the same total pixel count. Backends: cpu (CpuRenderer) and gl (GlRenderer in a
// hidden window, when a GL 3.3 context can be made). Every (dataset, scene, backend)
// runs with skipping and early termination each on and off; the baseline of the
// speed-ups and image differences is both off.
//
// Each backend runs in a child process per dataset, so that its peak memory is its
// own (and a GL driver's state never mixes with the CPU runs).
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "boldcast/bench_report.h"

namespace boldcast::bench {

struct SuiteOptions {
    bool quick = false;  // seed and colin27 only; GL's samples counted over a sixth of the views
    std::string out;     // results and charts; the datasets go to OUT/work
    int size = 512;      // square image, pixels
    int frames = 30;     // timed per cell, after two warm-up frames
    std::vector<std::string> backends = {"cpu", "gl"};
    bool peers = false;  // also VTK's CPU and GPU ray casters and niivue (bench/peers), when installed
    std::string peersDir;  // where vtk_volume_fps.py and niivue/ live
    std::string niivueDir;  // niivue's npm packages (bench/render_vs_niivue.sh installs them there)
    std::string version;   // boldcast's, for the report
    // When set, every cell's compared image (its last frame) is written here as raw
    // RGBA bytes, BACKEND_DATASET_SCENE_skipS_ertE.rgba (bench/same_images.sh compares
    // two builds' folders byte for byte).
    std::string imagesDir;
    std::function<void(const std::string&)> progress;  // one line per step
};

// Runs the suite; errors (a dataset that cannot be made, a backend child that
// fails) throw with the step named. A backend that cannot start (no display for
// GL) is a note in the results, not an error.
Results runSuite(const SuiteOptions& options);

}  // namespace boldcast::bench

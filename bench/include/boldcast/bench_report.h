// `boldcast bench` results and their outputs: results.json, results.csv, a
// Markdown table (results.md) and PNG charts, every one stating the machine.
#pragma once

#include <string>
#include <vector>

#include "boldcast/json.h"

namespace boldcast::bench {

struct Machine {
    std::string cpu;         // /proc/cpuinfo "model name"
    int cores = 0;           // hardware threads
    std::string glRenderer;  // GL_RENDERER, "" when no GL context could be made
    std::string glVersion;
    std::string date;        // ISO 8601, UTC
    std::string version;     // boldcast's
    std::string suite;       // "quick" or "full"
};

// One benchmark cell: a dataset, a scene and a backend, with skipping and early ray
// termination each on or off (and, in the still scene, reuse).
struct Cell {
    std::string dataset, scene, backend;  // backend "cpu" or "gl"
    bool skip = true, ert = true;
    int width = 0, height = 0, frames = 0;  // frames timed, after the warm-up
    double msMedian = 0, msMin = 0, msMax = 0, msP10 = 0, msP90 = 0;  // per frame
    double fpsMedian = 0;                                          // 1000 / msMedian
    double samplesPerRay = 0, visibleBrickFraction = 0;
    // Against the same dataset/scene/backend with skipping and ERT both off (the baseline):
    double speedup = 0;          // baseline msMedian / msMedian
    double sampleReduction = 0;  // baseline samplesPerRay / samplesPerRay
    int maxAbsDiff = 0;          // largest channel difference of the last frame's image (0..255)
    double meanAbsDiff = 0;
    // Reuse at a still view (RenderSettings::reuse; on in every scene but where a cell turns
    // it off): the fraction of the frames' pixels drawn, and for a reusing cell of the
    // "playing, camera still" scene the ideal speed-up over its full redraw (the same
    // skipping, reuse off): that cell's samples over those no reuse rule can avoid (NaN
    // where not measured).
    bool reuse = true;
    double pixelsRedrawnFraction = 1.0;
    double idealSpeedup = 0;
};

// A single measurement outside the render grid (read throughput, prep time, open
// to first frame, peak memory), with what it is compared against where there is one.
struct Metric {
    std::string name;   // e.g. "nifti_read_throughput"
    std::string what;   // human words: "readNifti of colin27 func.nii.gz"
    double value = 0;
    std::string unit;   // "MB/s", "s", "ms", "MB"
    double reference = 0;          // the comparison's value (0: none)
    std::string referenceWhat;     // e.g. "zlib gunzip of the same file"
};

struct Results {
    Machine machine;
    std::vector<Cell> cells;
    std::vector<Metric> metrics;
    std::vector<std::string> notes;  // what was skipped and why (no GL, --quick, peers missing)
};

Json toJson(const Results& r);
Results resultsFromJson(const Json& j);  // throws FormatError naming the missing key

// The Markdown report: the machine, a table per dataset (rows: scene × backend ×
// skip × ERT), the metrics, the notes.
std::string markdownReport(const Results& r);

// Writes DIR/results.json, DIR/results.csv (one row per cell, machine columns
// repeated), DIR/results.md and the charts DIR/fps_<dataset>.png and
// DIR/samples_<dataset>.png (per scene and backend, skip vs no-skip bars side by side,
// ERT on; labelled axes, values on the bars, the machine in the title). Every file
// is written under a temporary name and renamed; DIR is created when missing.
// Returns the paths written.
std::vector<std::string> writeReport(const Results& r, const std::string& dir);

}  // namespace boldcast::bench

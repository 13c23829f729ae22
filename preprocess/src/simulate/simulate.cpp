// `boldcast simulate`: a deterministic phantom fMRI run with known truth.
//
// The pipeline: a structural (Colin27, another NIfTI, or an analytic head) and
// its head and brain masks; a T2*-like map derived from them; an oblique,
// i-flipped functional grid centred on the brain; per functional voxel a
// baseline (the T2* map averaged over the voxel's footprint, plus Rayleigh
// background outside the head), an activation weight and drift parameters;
// then, volume by volume (in parallel over volumes), white and spatially
// coloured Gaussian noise, drift and the block design's BOLD response, stored
// straight into the int16 run.
//
// Every random number comes from a counter-based hash of (seed, stream, a, b),
// so no value depends on which thread computes it or in what order: the
// output is byte-identical at any thread count.
//
// The parts, one file each: anatomy.cpp (the structural and its masks, with
// morphology.cpp), functional_grid.cpp (the oblique grid and the baseline on
// it), hemodynamics.cpp (the block design, the response, the regions),
// noise.cpp (coloured noise and drift); this file puts them together, volume
// by volume, and write.cpp writes the run.
#include "boldcast/simulate.h"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include "boldcast/error.h"
#include "simulate_internal.h"

namespace boldcast {

namespace {

using namespace sim;

// What the run is made of, per voxel and per volume.
struct RunParts {
    FunctionalGeometry g;
    Mat4 A{};
    std::vector<double> response;     // per volume: the BOLD response, peak 1
    std::vector<float> baseline;      // per voxel
    std::vector<float> activation;    // per voxel: peak fractional change
    VoxelDrift voxelDrift;
    DriftShape drift;
    ColouredNoise coloured;
};

// Every volume: white and coloured noise, drift and the response on the
// baseline, rounded into int16. Parallel over volumes.
NiftiImage synthesizeRun(const SimulateOptions& o, const RunParts& p) {
    const Dims fd = p.g.dims;
    const size_t V = voxelCount(fd);
    const int64_t T = p.g.timepoints;
    NiftiHeader h = makeHeader({fd[0], fd[1], fd[2], T}, DataType::Int16);
    setAffine(h, p.A, 1, 1);
    h.pixdim[4] = p.g.tr;
    h.xyztUnits = 2 | 8;  // mm, s
    h.sclSlope = 1.0;
    h.sclInter = 0.0;
    h.description = "boldcast simulate seed " + std::to_string(o.seed);
    std::vector<uint8_t> bytes(V * static_cast<size_t>(T) * sizeof(int16_t));
    struct Scratch {
        std::vector<float> white, field, smooth, tmp;
        std::vector<int16_t> out;
    };
    tbb::enumerable_thread_specific<Scratch> scratch;
    const float white = static_cast<float>(o.noisePercent / 100.0);
    const float coloured = static_cast<float>(o.colouredPercent / 100.0);
    const std::vector<float>& baseline = p.baseline;
    const std::vector<float>& activation = p.activation;
    const std::vector<float>& driftAmp = p.voxelDrift.amp;
    const std::vector<float>& driftCos = p.voxelDrift.cosPhase;
    const std::vector<float>& driftSin = p.voxelDrift.sinPhase;
    const std::vector<float>& fieldScale = p.coloured.fieldScale;
    tbb::parallel_for(tbb::blocked_range<int64_t>(0, T, 1), [&](const tbb::blocked_range<int64_t>& range) {
        Scratch& sc = scratch.local();
        if (sc.white.size() != V) {
            sc.white.resize(V);
            sc.field.resize(V);
            sc.smooth.resize(V);
            sc.tmp.resize(V);
            sc.out.resize(V);
        }
        for (int64_t t = range.begin(); t != range.end(); ++t) {
            for (size_t v = 0; v < V; ++v) {
                normalPairFloat(counterHash(o.seed, kStreamNoise, v, static_cast<uint64_t>(t)), sc.white[v], sc.field[v]);
            }
            smoothVolume(sc.field.data(), sc.smooth.data(), sc.tmp.data(), fd, p.coloured.kernels);
            const size_t ts = static_cast<size_t>(t);
            const float bold = static_cast<float>(p.response[ts]);
            const float poly = p.drift.poly[ts], st = p.drift.sinT[ts], ct = p.drift.cosT[ts];
            for (size_t v = 0; v < V; ++v) {
                const float b = baseline[v];
                const float rel = 1.0f + activation[v] * bold + driftAmp[v] * poly + driftCos[v] * st + driftSin[v] * ct +
                                  white * sc.white[v] + coloured * fieldScale[v] * sc.smooth[v];
                const float y = std::round(b * rel);
                sc.out[v] = static_cast<int16_t>(std::clamp(y, -32768.0f, 32767.0f));
            }
            std::memcpy(bytes.data() + ts * V * sizeof(int16_t), sc.out.data(), V * sizeof(int16_t));
        }
    });
    return NiftiImage(std::move(h), std::move(bytes));
}

Json functionalJson(const FunctionalGeometry& g, const Mat4& A) {
    const Dims fd = g.dims;
    Json f = Json::object();
    f.set("dims", Json::arrayOf(std::vector<int64_t>{fd[0], fd[1], fd[2]}));
    f.set("timepoints", g.timepoints);
    f.set("trSeconds", g.tr);
    f.set("voxelSizeMm", vec3Json(g.voxelMm));
    f.set("affine", affineRows(A));
    f.set("orientation", axisOrientation(A).code());
    Json tilt = Json::object();
    tilt.set("aboutLeftRightDegrees", kTiltLeftRightDeg);
    tilt.set("aboutSuperiorDegrees", kTiltSuperiorDeg);
    tilt.set("iAxisFlipped", true);
    f.set("obliquity", tilt);
    f.set("datatype", "int16");
    return f;
}

// simulation.json: the sources, both grids, the design, the regions, the noise.
Json describe(const SimulateOptions& o, const Structural& s, const Json& structInfo, const RunParts& p,
              const std::vector<Event>& events) {
    Json d = Json::object();
    d.set("generator", "boldcast simulate");
    d.set("size", o.size == SimulateSize::Hcp ? "hcp" : "seed");
    if (o.seed <= (1ULL << 53))
        d.set("seed", Json(static_cast<unsigned long long>(o.seed)));
    else
        d.set("seed", std::to_string(o.seed));
    Json src = Json::object();
    src.set("kind", s.source);
    if (!s.path.empty()) src.set("path", s.path);
    d.set("structuralSource", src);
    d.set("structural", structInfo);
    d.set("functional", functionalJson(p.g, p.A));
    d.set("trSeconds", p.g.tr);
    d.set("timepoints", p.g.timepoints);
    d.set("design", designJson(p.g, events));
    d.set("regions", regionsJson(p.A, p.g.dims, o.activationPercent));
    d.set("truth", "voxel centres within a region's radius: +1 positive, -1 negative; the signal tapers (cosine) over radius +/- edgeMm");
    d.set("noise", noiseJson(o, p.drift));
    d.set("activationPercent", o.activationPercent);
    d.set("rng", "SplitMix64 counter hash of (seed, stream, voxel, t); Box-Muller normals");
    return d;
}

SimulatedRun simulate(const SimulateOptions& o) {
    if (!(o.noisePercent >= 0.0) || !(o.colouredPercent >= 0.0) || !(o.driftPercent >= 0.0) ||
        !std::isfinite(o.noisePercent + o.colouredPercent + o.driftPercent + o.activationPercent))
        throw Error("simulate: noise, coloured and drift percentages must be finite and >= 0, activation finite");
    SimulatedRun run;
    const Structural s = loadStructural(o);
    Json structInfo;
    run.structural = structuralImage(s, o.size, structInfo);

    RunParts p;
    p.g = functionalGeometry(o.size);
    p.A = functionalAffine(s, p.g);
    run.events = blockEvents(p.g);
    p.response = blockResponse(run.events, p.g.timepoints, p.g.tr);
    p.baseline = functionalBaseline(s, p.g, p.A, o.seed);
    activationMaps(p.A, p.g.dims, o.activationPercent, p.activation, run.truth);
    p.voxelDrift = voxelDrift(o.seed, voxelCount(p.g.dims));
    p.drift = driftShape(o.seed, p.g.timepoints, p.g.tr, o.driftPercent);
    p.coloured = colouredNoise(p.g.dims, p.g.voxelMm);

    run.functional = synthesizeRun(o, p);
    run.description = describe(o, s, structInfo, p, run.events);
    return run;
}

}  // namespace

SimulatedRun simulateRun(const SimulateOptions& options) {
    if (options.threads < 0) throw Error("simulate: threads = " + std::to_string(options.threads) + ": must be >= 0");
    if (options.threads > 0) {
        tbb::task_arena arena(options.threads);
        return arena.execute([&] { return simulate(options); });
    }
    return simulate(options);
}

}  // namespace boldcast

// `boldcast simulate`: a deterministic phantom fMRI run with known truth.
//
// The pipeline: a structural (Colin27, another NIfTI, or an analytic head) and
// its head and brain masks; a T2*-like map derived from them; an oblique,
// i-flipped functional grid centred on the brain; per functional voxel a
// baseline (the T2* map averaged over the voxel's footprint, plus Rayleigh
// background outside the head), an activation weight and drift parameters;
// then, volume by volume (in parallel over volumes, or over chunks of volumes
// when the noise is AR(1)), white and spatially coloured Gaussian noise, drift,
// 1/f drift, cardiac and respiratory signal and the block design's BOLD
// response, stored straight into the int16 run.
//
// Every random number comes from a counter-based hash of (seed, stream, a, b),
// so no value depends on which thread computes it or in what order: the
// output is byte-identical at any thread count.
//
// The parts, one file each: anatomy.cpp (the structural and its masks, with
// morphology.cpp), functional_grid.cpp (the oblique grid and the baseline on
// it), hemodynamics.cpp (the block design, the response, the regions),
// noise.cpp (coloured noise, drift, 1/f drift), physio.cpp (cardiac and
// respiratory signal); this file puts them together, volume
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
#include "boldcast/realign.h"
#include "simulate_internal.h"

namespace boldcast {

namespace {

using namespace sim;

// What the run is made of, per voxel and per volume.
struct RunParts {
    FunctionalGeometry g;
    Mat4 A{};                         // the true affine (where each voxel lies on the structural)
    Mat4 written{};                   // the headers' (A, or A moved by the coregistration offset)
    std::vector<double> response;     // per volume: the BOLD response, peak 1
    std::vector<float> baseline;      // per voxel
    std::vector<float> activation;    // per voxel: peak fractional change
    VoxelDrift voxelDrift;
    DriftShape drift;
    ColouredNoise coloured;
    Drift1f drift1f;
    Physio physio;
    MotionModel motion;
    Vec3 centre{};                    // the rotations' centre (world mm)
    std::vector<float> gradient;      // with motion: the baseline's world gradient, 3 per voxel (per mm)
};

// The baseline's gradient in world mm: central differences along the grid's axes (one-sided
// at its faces), taken to world axes by the inverse transpose of the affine's linear part.
std::vector<float> worldGradient(const std::vector<float>& b, const Dims& d, const Mat4& A) {
    const Mat4 inv = inverseAffine(A);
    std::vector<float> g(b.size() * 3);
    tbb::parallel_for(tbb::blocked_range<int64_t>(0, d[2]), [&](const tbb::blocked_range<int64_t>& range) {
        for (int64_t k = range.begin(); k != range.end(); ++k)
            for (int64_t j = 0; j < d[1]; ++j)
                for (int64_t i = 0; i < d[0]; ++i) {
                    const int64_t at[3] = {i, j, k};
                    const int64_t stride[3] = {1, d[0], d[0] * d[1]};
                    const size_t v = static_cast<size_t>(i + d[0] * (j + d[1] * k));
                    double gi[3];
                    for (int c = 0; c < 3; ++c) {
                        const int64_t lo = at[c] > 0 ? -1 : 0, hi = at[c] + 1 < d[c] ? 1 : 0;
                        const double span = static_cast<double>(hi - lo);
                        gi[c] = span > 0 ? (b[static_cast<size_t>(static_cast<int64_t>(v) + hi * stride[c])] -
                                            b[static_cast<size_t>(static_cast<int64_t>(v) + lo * stride[c])]) / span
                                         : 0.0;
                    }
                    for (int r = 0; r < 3; ++r)
                        g[3 * v + static_cast<size_t>(r)] = static_cast<float>(inv[0][r] * gi[0] + inv[1][r] * gi[1] + inv[2][r] * gi[2]);
                }
    });
    return g;
}

// Rows 0..2 of a 4x4 as float, for the per-voxel loops.
struct Affine3x4 {
    float m[3][4];
    explicit Affine3x4(const Mat4& a) {
        for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 4; ++c) m[r][c] = static_cast<float>(a[r][c]);
    }
};

NiftiHeader runHeader(const SimulateOptions& o, const RunParts& p) {
    const Dims fd = p.g.dims;
    NiftiHeader h = makeHeader({fd[0], fd[1], fd[2], p.g.timepoints}, DataType::Int16);
    setAffine(h, p.written, 1, 1);
    h.pixdim[4] = p.g.tr;
    h.xyztUnits = 2 | 8;  // mm, s
    h.sclSlope = 1.0;
    h.sclInter = 0.0;
    h.description = "boldcast simulate seed " + std::to_string(o.seed);
    return h;
}

// Every volume: white and coloured noise, drift and the response on the baseline, rounded
// into int16 (the still head). With motion, that plus what realignment leaves (the edge
// and spin-history terms) is the realigned run, and the raw run samples the baseline and
// the activation at the moved positions under the same noise and drift.
//
// Without AR(1) each volume draws its own noise, and the volumes run in parallel. With it each
// voxel's noise is e_t = ρ·e_(t-1) + sqrt(1 - ρ²)·w_t from e_0 = w_0 (w the same i.i.d. draws),
// for the white draws and the unsmoothed field alike: smoothing is linear and the same every
// volume, so smoothing the filtered fields filters the smoothed ones, once a volume. The
// recursion runs through chunks of ar1ChunkVolumes(ρ) volumes, the chunks in parallel; a chunk
// from t0 > 0 first rebuilds e_(t0-1) from the last min(t0, K) draws (ρ^K < 1e-7, under a float's
// resolution of the unit-variance state). Of the ways to run AR(1) beside the parallel volumes
// this one is bounded both ways: at most twice the draws of a white run (chunks are at least K
// long), and two volumes of state a thread, where a filtered T×V buffer would be 3.7 GB a field
// at --size hcp and a truncated filter a volume would cost K draws a voxel a volume (24 at ρ 0.5).
// The chunks depend on ρ and T alone, so the run is the same at any thread count.
void synthesizeRun(const SimulateOptions& o, const RunParts& p, NiftiImage& realigned, NiftiImage& raw) {
    const Dims fd = p.g.dims;
    const size_t V = voxelCount(fd);
    const int64_t T = p.g.timepoints;
    const bool moving = p.motion.on;
    std::vector<uint8_t> bytes(V * static_cast<size_t>(T) * sizeof(int16_t));
    std::vector<uint8_t> rawBytes(moving ? bytes.size() : 0);
    struct Scratch {
        std::vector<float> white, field, smooth, tmp, extra;
        std::vector<int16_t> out, outRaw;
    };
    tbb::enumerable_thread_specific<Scratch> scratch;
    const float white = static_cast<float>(o.noisePercent / 100.0);
    const float coloured = static_cast<float>(o.colouredPercent / 100.0);
    const float edgeFraction = static_cast<float>(o.motionEdgeFraction);
    const float spinHistory = static_cast<float>(o.motionSpinHistory);
    const std::vector<float>& baseline = p.baseline;
    const std::vector<float>& activation = p.activation;
    const std::vector<float>& driftAmp = p.voxelDrift.amp;
    const std::vector<float>& driftCos = p.voxelDrift.cosPhase;
    const std::vector<float>& driftSin = p.voxelDrift.sinPhase;
    const std::vector<float>& fieldScale = p.coloured.fieldScale;
    const bool extraOn = p.drift1f.on || p.physio.on;
    const Mat4 toWorldInv = inverseAffine(p.A);
    auto prepare = [&](Scratch& sc) {
        if (sc.white.size() != V) {
            sc.white.resize(V);
            sc.field.resize(V);
            sc.smooth.resize(V);
            sc.tmp.resize(V);
            sc.out.resize(V);
            if (extraOn) sc.extra.resize(V);
            if (moving) sc.outRaw.resize(V);
        }
    };
    // Volume t from its noise (sc.white and sc.smooth, unit variance) into the runs.
    auto volume = [&](int64_t t, Scratch& sc) {
        const size_t ts = static_cast<size_t>(t);
        const float bold = static_cast<float>(p.response[ts]);
        const float poly = p.drift.poly[ts], st = p.drift.sinT[ts], ct = p.drift.cosT[ts];
        // The 1/f drift and the physiological signal, added to the relative signal last (without them
        // the sum is the old one, bit for bit). Like the drift they stay on the grid in the raw run
        // rather than moving with the head: at the simulator's motion, a voxel or two of the weights.
        if (extraOn) {
            constexpr size_t S = kDrift1fVoxelSeries + 1;
            const float* shape = p.drift1f.on ? p.drift1f.shape.data() + ts * S : nullptr;
            const float physio = p.physio.on ? p.physio.series[ts] : 0.0f;
            for (size_t v = 0; v < V; ++v) {
                float e = 0.0f;
                if (shape) {
                    const float* c = p.drift1f.coefficient.data() + v * S;
                    for (size_t m = 0; m < S; ++m) e += c[m] * shape[m];
                }
                if (p.physio.on) e += p.physio.weight[v] * physio;
                sc.extra[v] = e;
            }
        }
        // With motion: the displacement of voxel index (i, j, k) is D·(i, j, k, 1), D = (M - I)·A
        // (M the volume's rigid transform), and the still head's point seen there is at index Q·(i, j, k, 1).
        Mat4 D{}, Q{};
        if (moving) {
            const Mat4 M = rigidTransform(p.motion.parameters[ts], p.centre);
            const Mat4 MA = multiply(M, p.A);
            D = MA;
            for (int r = 0; r < 3; ++r)
                for (int c = 0; c < 4; ++c) D[r][c] -= p.A[r][c];
            Q = multiply(toWorldInv, multiply(inverseAffine(M), p.A));
        }
        const Affine3x4 Df(D);
        for (int64_t k = 0; k < fd[2]; ++k)
            for (int64_t j = 0; j < fd[1]; ++j)
                for (int64_t i = 0; i < fd[0]; ++i) {
                    const size_t v = static_cast<size_t>(i + fd[0] * (j + fd[1] * k));
                    // The expression's order is the motion-free run's own (its bytes stay as they were).
                    const float b = baseline[v];
                    float rel = 1.0f + activation[v] * bold + driftAmp[v] * poly + driftCos[v] * st + driftSin[v] * ct +
                                white * sc.white[v] + coloured * fieldScale[v] * sc.smooth[v];
                    if (extraOn) rel += sc.extra[v];
                    float y = b * rel;
                    if (moving) {
                        const float fi = static_cast<float>(i), fj = static_cast<float>(j), fk = static_cast<float>(k);
                        float d[3];
                        for (int r = 0; r < 3; ++r)
                            d[r] = Df.m[r][0] * fi + Df.m[r][1] * fj + Df.m[r][2] * fk + Df.m[r][3];
                        const float* g = p.gradient.data() + 3 * v;
                        const float along = g[0] * d[0] + g[1] * d[1] + g[2] * d[2];
                        const float gNorm = std::sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
                        const float d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                        y += -edgeFraction * along + spinHistory * gNorm * d2;
                        const double di = static_cast<double>(i), dj = static_cast<double>(j), dk = static_cast<double>(k);
                        const double qi = Q[0][0] * di + Q[0][1] * dj + Q[0][2] * dk + Q[0][3];
                        const double qj = Q[1][0] * di + Q[1][1] * dj + Q[1][2] * dk + Q[1][3];
                        const double qk = Q[2][0] * di + Q[2][1] * dj + Q[2][2] * dk + Q[2][3];
                        double bm, am;
                        trilinear2(baseline.data(), activation.data(), fd, qi, qj, qk, bm, am);
                        float relMoved = 1.0f + static_cast<float>(am) * bold + driftAmp[v] * poly + driftCos[v] * st +
                                         driftSin[v] * ct + white * sc.white[v] + coloured * fieldScale[v] * sc.smooth[v];
                        if (extraOn) relMoved += sc.extra[v];
                        const float yr = std::round(static_cast<float>(bm) * relMoved);
                        sc.outRaw[v] = static_cast<int16_t>(std::clamp(yr, -32768.0f, 32767.0f));
                    }
                    y = std::round(y);
                    sc.out[v] = static_cast<int16_t>(std::clamp(y, -32768.0f, 32767.0f));
                }
        std::memcpy(bytes.data() + ts * V * sizeof(int16_t), sc.out.data(), V * sizeof(int16_t));
        if (moving) std::memcpy(rawBytes.data() + ts * V * sizeof(int16_t), sc.outRaw.data(), V * sizeof(int16_t));
    };
    auto draw = [&](int64_t t, size_t v, float& w, float& f) {
        normalPairFloat(counterHash(o.seed, kStreamNoise, v, static_cast<uint64_t>(t)), w, f);
    };
    if (o.ar1 == 0.0) {
        tbb::parallel_for(tbb::blocked_range<int64_t>(0, T, 1), [&](const tbb::blocked_range<int64_t>& range) {
            Scratch& sc = scratch.local();
            prepare(sc);
            for (int64_t t = range.begin(); t != range.end(); ++t) {
                for (size_t v = 0; v < V; ++v) draw(t, v, sc.white[v], sc.field[v]);
                smoothVolume(sc.field.data(), sc.smooth.data(), sc.tmp.data(), fd, p.coloured.kernels);
                volume(t, sc);
            }
        });
    } else {
        const float rho = static_cast<float>(o.ar1);
        const float innovation = static_cast<float>(std::sqrt(1.0 - o.ar1 * o.ar1));
        const int64_t K = ar1Taps(o.ar1), chunk = ar1ChunkVolumes(o.ar1);
        const int64_t chunks = (T + chunk - 1) / chunk;
        // One step of the recursion for voxel v at volume t (t = 0: the stationary start).
        auto step = [&](int64_t t, size_t v, float& ew, float& ef) {
            float w, f;
            draw(t, v, w, f);
            if (t == 0) {
                ew = w;
                ef = f;
            } else {
                ew = rho * ew + innovation * w;
                ef = rho * ef + innovation * f;
            }
        };
        tbb::parallel_for(tbb::blocked_range<int64_t>(0, chunks, 1), [&](const tbb::blocked_range<int64_t>& range) {
            Scratch& sc = scratch.local();
            prepare(sc);
            for (int64_t c = range.begin(); c != range.end(); ++c) {
                const int64_t t0 = c * chunk, t1 = std::min(T, t0 + chunk);
                // The state e_(t0-1): exact from t = 0 when t0 <= K, else from zero K draws back.
                const int64_t from = std::max<int64_t>(0, t0 - K);
                for (size_t v = 0; v < V; ++v) {
                    float ew = 0.0f, ef = 0.0f;
                    for (int64_t t = from; t < t0; ++t) step(t, v, ew, ef);
                    sc.white[v] = ew;
                    sc.field[v] = ef;
                }
                for (int64_t t = t0; t < t1; ++t) {
                    for (size_t v = 0; v < V; ++v) step(t, v, sc.white[v], sc.field[v]);
                    smoothVolume(sc.field.data(), sc.smooth.data(), sc.tmp.data(), fd, p.coloured.kernels);
                    volume(t, sc);
                }
            }
        });
    }
    realigned = NiftiImage(runHeader(o, p), std::move(bytes));
    if (moving) raw = NiftiImage(runHeader(o, p), std::move(rawBytes));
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
// Everything about the functional run is in its header's world as written; the regions' centres
// are the structural's, and "coregistration" takes the one to the other.
Json describe(const SimulateOptions& o, const Structural& s, const Json& structInfo, const RunParts& p,
              const std::vector<Event>& events, const CoregOffset& offset, const MotionModel& headerMotion) {
    const Vec3 writtenCentre = gridCentre(p.written, p.g.dims);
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
    d.set("functional", functionalJson(p.g, p.written));
    d.set("trSeconds", p.g.tr);
    d.set("timepoints", p.g.timepoints);
    d.set("design", designJson(p.g, events));
    d.set("regions", regionsJson(p.A, p.g.dims, o.activationPercent));
    d.set("truth", "voxel centres within a region's radius: +1 positive, -1 negative; the signal tapers (cosine) over radius +/- edgeMm");
    d.set("noise", noiseJson(o, p.drift, p.physio, p.g));
    d.set("activationPercent", o.activationPercent);
    if (p.motion.on) {
        d.set("motion", motionJson(o, headerMotion, writtenCentre));
    } else {
        Json still = Json::object();
        still.set("peakTranslationMm", 0.0);
        still.set("peakRotationDegrees", 0.0);
        d.set("motion", still);
    }
    if (offset.on) d.set("coregistration", coregistrationJson(o, offset, p.A, writtenCentre));
    d.set("rng", "SplitMix64 counter hash of (seed, stream, voxel, t); Box-Muller normals");
    return d;
}

void checkOptions(const SimulateOptions& o) {
    if (!(o.noisePercent >= 0.0) || !(o.colouredPercent >= 0.0) || !(o.driftPercent >= 0.0) ||
        !std::isfinite(o.noisePercent + o.colouredPercent + o.driftPercent + o.activationPercent))
        throw Error("simulate: noise, coloured and drift percentages must be finite and >= 0, activation finite");
    // Named by their flags, which set nothing else.
    if (!(std::fabs(o.ar1) < 1.0))
        throw FormatError("--ar1", "", toString(o.ar1), "the AR(1) coefficient must be finite with |RHO| < 1");
    if (!(o.drift1fPercent >= 0.0) || !std::isfinite(o.drift1fPercent))
        throw FormatError("--drift-1f", "", toString(o.drift1fPercent), "the 1/f drift (% of baseline) must be finite and >= 0");
    if (!(o.physioPercent >= 0.0) || !std::isfinite(o.physioPercent))
        throw FormatError("--physio", "", toString(o.physioPercent), "the physiological signal (% of baseline) must be finite and >= 0");
}

SimulatedRun simulate(const SimulateOptions& o) {
    checkOptions(o);
    return simulateWithStructural(o, loadStructural(o));
}

}  // namespace

SimulatedRun sim::simulateWithStructural(const SimulateOptions& o, const Structural& s) {
    checkOptions(o);
    SimulatedRun run;
    Json structInfo;
    run.structural = structuralImage(s, o.size, structInfo);

    RunParts p;
    p.g = functionalGeometry(o.size);
    p.A = functionalAffine(s, p.g);
    const CoregOffset offset = coregOffset(o, gridCentre(p.A, p.g.dims));
    p.written = offset.on ? multiply(offset.error, p.A) : p.A;
    run.events = blockEvents(p.g);
    p.response = blockResponse(run.events, p.g.timepoints, p.g.tr);
    p.baseline = functionalBaseline(s, p.g, p.A, o.seed);
    activationMaps(p.A, p.g.dims, o.activationPercent, p.activation, run.truth);
    p.voxelDrift = voxelDrift(o.seed, voxelCount(p.g.dims));
    p.drift = driftShape(o.seed, p.g.timepoints, p.g.tr, o.driftPercent);
    p.coloured = colouredNoise(p.g.dims, p.g.voxelMm);
    p.drift1f = drift1f(o.seed, voxelCount(p.g.dims), p.g.timepoints, o.drift1fPercent);
    run.tissue = functionalTissue(s, p.g.dims, p.A);
    p.physio = physio(o, s, run.tissue, p.g, p.A);
    p.motion = motionModel(o, run.events, p.g);
    p.centre = gridCentre(p.A, p.g.dims);
    if (p.motion.on) p.gradient = worldGradient(p.baseline, p.g.dims, p.A);

    synthesizeRun(o, p, run.functional, run.raw);
    const MotionModel headerMotion = motionInHeaderWorld(p.motion, offset, gridCentre(p.written, p.g.dims));
    run.motion = headerMotion.parameters;
    run.truth.grid.indexToWorld = p.written;  // the truth lies on the functional grid as its header says
    if (offset.on) run.coregistration = inverseAffine(offset.error);
    run.description = describe(o, s, structInfo, p, run.events, offset, headerMotion);
    return run;
}

const NiftiImage& acquiredRun(const SimulatedRun& run) { return run.raw.byteCount() > 0 ? run.raw : run.functional; }

SimulatedRun simulateRun(const SimulateOptions& options) {
    if (options.threads < 0) throw Error("simulate: threads = " + std::to_string(options.threads) + ": must be >= 0");
    if (options.threads > 0) {
        tbb::task_arena arena(options.threads);
        return arena.execute([&] { return simulate(options); });
    }
    return simulate(options);
}

}  // namespace boldcast

// The simulator's noise and drift: the smoothing that colours white noise and
// its unit-variance rescaling, the run-wide drift shape and each voxel's drift,
// the AR(1) filter's length and the 1/f drift.
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include "simulate_internal.h"

namespace boldcast {
namespace sim {

AxisKernel axisKernel(int64_t n, double sigma) {
    AxisKernel k;
    k.radius = sigma > 0.0 ? static_cast<int>(std::ceil(3.0 * sigma)) : 0;
    k.taps = 2 * k.radius + 1;
    std::vector<double> g(static_cast<size_t>(k.taps));
    for (int m = 0; m < k.taps; ++m) {
        const double x = m - k.radius;
        g[static_cast<size_t>(m)] = sigma > 0.0 ? std::exp(-0.5 * x * x / (sigma * sigma)) : 1.0;
    }
    k.weights.assign(static_cast<size_t>(n) * static_cast<size_t>(k.taps), 0.0f);
    k.variance.assign(static_cast<size_t>(n), 0.0);
    for (int64_t i = 0; i < n; ++i) {
        double sum = 0.0;
        for (int m = 0; m < k.taps; ++m) {
            const int64_t src = i + m - k.radius;
            if (src >= 0 && src < n) sum += g[static_cast<size_t>(m)];
        }
        double var = 0.0;
        for (int m = 0; m < k.taps; ++m) {
            const int64_t src = i + m - k.radius;
            if (src < 0 || src >= n) continue;
            const double w = g[static_cast<size_t>(m)] / sum;
            k.weights[static_cast<size_t>(i) * static_cast<size_t>(k.taps) + static_cast<size_t>(m)] = static_cast<float>(w);
            var += w * w;
        }
        k.variance[static_cast<size_t>(i)] = var;
    }
    return k;
}

void smoothVolume(const float* in, float* out, float* tmp, const Dims& d, const AxisKernel (&k)[3]) {
    const int64_t nx = d[0], ny = d[1], nz = d[2];
    const int64_t plane = nx * ny;
    // x: in -> tmp
    for (int64_t row = 0; row < ny * nz; ++row) {
        const float* src = in + row * nx;
        float* dst = tmp + row * nx;
        for (int64_t i = 0; i < nx; ++i) {
            const float* w = k[0].weights.data() + i * k[0].taps;
            float acc = 0.0f;
            for (int m = 0; m < k[0].taps; ++m) {
                const int64_t s = i + m - k[0].radius;
                if (s >= 0 && s < nx) acc += w[m] * src[s];
            }
            dst[i] = acc;
        }
    }
    // y: tmp -> out (row-wise accumulation)
    for (int64_t z = 0; z < nz; ++z)
        for (int64_t j = 0; j < ny; ++j) {
            float* dst = out + z * plane + j * nx;
            std::fill(dst, dst + nx, 0.0f);
            const float* w = k[1].weights.data() + j * k[1].taps;
            for (int m = 0; m < k[1].taps; ++m) {
                const int64_t s = j + m - k[1].radius;
                if (s < 0 || s >= ny || w[m] == 0.0f) continue;
                const float* src = tmp + z * plane + s * nx;
                const float wm = w[m];
                for (int64_t i = 0; i < nx; ++i) dst[i] += wm * src[i];
            }
        }
    // z: out -> tmp (plane-wise), then copy back to out
    for (int64_t z = 0; z < nz; ++z) {
        float* dst = tmp + z * plane;
        std::fill(dst, dst + plane, 0.0f);
        const float* w = k[2].weights.data() + z * k[2].taps;
        for (int m = 0; m < k[2].taps; ++m) {
            const int64_t s = z + m - k[2].radius;
            if (s < 0 || s >= nz || w[m] == 0.0f) continue;
            const float* src = out + s * plane;
            const float wm = w[m];
            for (int64_t i = 0; i < plane; ++i) dst[i] += wm * src[i];
        }
    }
    std::memcpy(out, tmp, static_cast<size_t>(plane * nz) * sizeof(float));
}

// Scaled so that |drift| <= driftPercent of the baseline.
DriftShape driftShape(uint64_t seed, int64_t timepoints, double tr, double driftPercent) {
    const int64_t T = timepoints;
    const double u1 = uniformOpen(counterHash(seed, kStreamGlobal, 0, 0));
    const double u2 = uniformOpen(counterHash(seed, kStreamGlobal, 1, 0));
    DriftShape d;
    d.linear = (u1 < 0.5 ? -1.0 : 1.0) * (0.6 + 0.8 * std::fabs(u1 - 0.5));
    d.quadratic = (u2 < 0.5 ? -1.0 : 1.0) * (0.2 + 0.6 * std::fabs(u2 - 0.5));
    d.sinusoid = 0.35;
    const double driftScale = driftPercent / 100.0 / (std::fabs(d.linear) + std::fabs(d.quadratic) + d.sinusoid);
    d.poly.resize(static_cast<size_t>(T));
    d.sinT.resize(static_cast<size_t>(T));
    d.cosT.resize(static_cast<size_t>(T));
    for (int64_t t = 0; t < T; ++t) {
        const double tau = T > 1 ? 2.0 * static_cast<double>(t) / static_cast<double>(T - 1) - 1.0 : 0.0;
        const double p2 = 1.5 * tau * tau - 0.5;
        const double wt = 2.0 * kPi * static_cast<double>(t) * tr / kDriftPeriodSeconds;
        d.poly[static_cast<size_t>(t)] = static_cast<float>(driftScale * (d.linear * tau + d.quadratic * p2));
        // sin(wt + phase) = sin(wt)·cos(phase) + cos(wt)·sin(phase)
        d.sinT[static_cast<size_t>(t)] = static_cast<float>(driftScale * d.sinusoid * std::sin(wt));
        d.cosT[static_cast<size_t>(t)] = static_cast<float>(driftScale * d.sinusoid * std::cos(wt));
    }
    return d;
}

VoxelDrift voxelDrift(uint64_t seed, size_t voxels) {
    VoxelDrift d;
    d.amp.resize(voxels);
    d.cosPhase.resize(voxels);
    d.sinPhase.resize(voxels);
    for (size_t v = 0; v < voxels; ++v) {
        const double amp = 0.5 + 0.5 * uniformOpen(counterHash(seed, kStreamDriftAmp, v, 0));
        const double phase = 2.0 * kPi * uniformOpen(counterHash(seed, kStreamDriftPhase, v, 0));
        d.amp[v] = static_cast<float>(amp);
        d.cosPhase[v] = static_cast<float>(amp * std::cos(phase));
        d.sinPhase[v] = static_cast<float>(amp * std::sin(phase));
    }
    return d;
}

// Rescaled to unit variance exactly per position, the borders included.
ColouredNoise colouredNoise(const Dims& fd, const Vec3& voxelMm) {
    const double sigmaMm = kColouredFwhmMm / (2.0 * std::sqrt(2.0 * std::log(2.0)));
    ColouredNoise c{{axisKernel(fd[0], sigmaMm / voxelMm[0]), axisKernel(fd[1], sigmaMm / voxelMm[1]),
                     axisKernel(fd[2], sigmaMm / voxelMm[2])},
                    std::vector<float>(voxelCount(fd))};
    const AxisKernel (&kernels)[3] = c.kernels;
    for (int64_t k = 0; k < fd[2]; ++k)
        for (int64_t j = 0; j < fd[1]; ++j)
            for (int64_t i = 0; i < fd[0]; ++i)
                c.fieldScale[static_cast<size_t>(i + fd[0] * (j + fd[1] * k))] = static_cast<float>(
                    1.0 / std::sqrt(kernels[0].variance[static_cast<size_t>(i)] * kernels[1].variance[static_cast<size_t>(j)] *
                                    kernels[2].variance[static_cast<size_t>(k)]));
    return c;
}

int64_t ar1Taps(double rho) {
    const double a = std::fabs(rho);
    if (a == 0.0) return 1;
    return std::max<int64_t>(1, static_cast<int64_t>(std::ceil(std::log(kAr1Tail) / std::log(a))));
}

// At least K volumes a chunk, so rebuilding a chunk's state costs at most as many draws as the
// chunk itself (the run at most twice today's draws); at least 16, so small ρ does not pay K
// draws for every few volumes.
int64_t ar1ChunkVolumes(double rho) { return std::max<int64_t>(16, ar1Taps(rho)); }

Drift1f drift1f(uint64_t seed, size_t voxels, int64_t timepoints, double percent) {
    Drift1f d;
    const int64_t T = timepoints, J = T / 2;
    if (!(percent > 0.0) || J < 1) return d;
    d.on = true;
    constexpr int S = kDrift1fVoxelSeries + 1;
    // The series in double: Σ_j j^-1/2 cos(2π (j·t mod T)/T + φ), then unit σ over the run.
    std::vector<double> g(static_cast<size_t>(S * T), 0.0);
    for (int m = 0; m < S; ++m) {
        double* series = g.data() + static_cast<size_t>(m) * static_cast<size_t>(T);
        for (int64_t j = 1; j <= J; ++j) {
            const double a = 1.0 / std::sqrt(static_cast<double>(j));
            const double phase = 2.0 * kPi * uniformOpen(counterHash(seed, kStreamDrift1fPhase, static_cast<uint64_t>(m), static_cast<uint64_t>(j)));
            for (int64_t t = 0; t < T; ++t)
                series[t] += a * std::cos(2.0 * kPi * static_cast<double>((j * t) % T) / static_cast<double>(T) + phase);
        }
        double mean = 0.0, var = 0.0;
        for (int64_t t = 0; t < T; ++t) mean += series[t];
        mean /= static_cast<double>(T);
        for (int64_t t = 0; t < T; ++t) var += (series[t] - mean) * (series[t] - mean);
        const double sd = std::sqrt(var / static_cast<double>(T));
        for (int64_t t = 0; t < T; ++t) series[t] = sd > 0.0 ? (series[t] - mean) / sd : 0.0;
    }
    // Their covariance over the run: a voxel's mix has the variance uᵀCu, and is scaled to exactly σ.
    double C[S][S];
    for (int a = 0; a < S; ++a)
        for (int b = 0; b < S; ++b) {
            double c = 0.0;
            for (int64_t t = 0; t < T; ++t) c += g[static_cast<size_t>(a * T + t)] * g[static_cast<size_t>(b * T + t)];
            C[a][b] = c / static_cast<double>(T);
        }
    d.shape.resize(static_cast<size_t>(S * T));
    for (int64_t t = 0; t < T; ++t)
        for (int m = 0; m < S; ++m) d.shape[static_cast<size_t>(t * S + m)] = static_cast<float>(g[static_cast<size_t>(m * T + t)]);
    d.coefficient.resize(voxels * S);
    const double sigma = percent / 100.0;
    tbb::parallel_for(tbb::blocked_range<size_t>(0, voxels, 4096), [&](const tbb::blocked_range<size_t>& range) {
        for (size_t v = range.begin(); v != range.end(); ++v) {
            double u[S];
            double norm = 0.0;
            for (int p = 0; p < kDrift1fVoxelSeries / 2; ++p) {
                normalPair(counterHash(seed, kStreamDrift1fMix, v, static_cast<uint64_t>(p)), u[1 + 2 * p], u[2 + 2 * p]);
                norm += u[1 + 2 * p] * u[1 + 2 * p] + u[2 + 2 * p] * u[2 + 2 * p];
            }
            // Half the variance brain-wide, half the voxel's own mix.
            u[0] = std::sqrt(0.5);
            for (int m = 1; m < S; ++m) u[m] *= std::sqrt(0.5 / norm);
            double var = 0.0;
            for (int a = 0; a < S; ++a)
                for (int b = 0; b < S; ++b) var += u[a] * C[a][b] * u[b];
            const double scale = var > 0.0 ? sigma / std::sqrt(var) : 0.0;
            for (int m = 0; m < S; ++m) d.coefficient[v * S + static_cast<size_t>(m)] = static_cast<float>(scale * u[m]);
        }
    });
    return d;
}

Json noiseJson(const SimulateOptions& o, const DriftShape& drift, const Physio& physio, const FunctionalGeometry& g) {
    Json noise = Json::object();
    noise.set("whitePercent", o.noisePercent);
    noise.set("colouredPercent", o.colouredPercent);
    noise.set("colouredFwhmMm", kColouredFwhmMm);
    noise.set("driftPercent", o.driftPercent);
    noise.set("driftLinear", drift.linear);
    noise.set("driftQuadratic", drift.quadratic);
    noise.set("driftSinusoid", drift.sinusoid);
    noise.set("driftPeriodSeconds", kDriftPeriodSeconds);
    noise.set("driftPerVoxelAmplitude", "uniform [0.5, 1]");
    noise.set("backgroundRayleighSigma", kAirRayleighSigma);
    // Without the temporal-noise options the record (and the file) is what it was.
    if (o.ar1 == 0.0 && o.drift1fPercent == 0.0 && o.physioPercent == 0.0) return noise;
    noise.set("ar1", o.ar1);
    noise.set("ar1Model", "e_t = ar1*e_(t-1) + sqrt(1 - ar1^2)*w_t from e_0 = w_0, per voxel, for the white noise and the "
                          "coloured field alike (the coloured field is the smoothed filtered field)");
    noise.set("drift1fPercent", o.drift1fPercent);
    if (o.drift1fPercent > 0.0) {
        Json f = Json::object();
        f.set("spectrum", "sum of cosines at j/(T*TR), j = 1..T/2, amplitude j^-1/2 (power 1/f), random phases");
        f.set("lowestHz", 1.0 / (static_cast<double>(g.timepoints) * g.tr));
        f.set("highestHz", static_cast<double>(g.timepoints / 2) / (static_cast<double>(g.timepoints) * g.tr));
        f.set("sigmaPercentOfBaseline", o.drift1fPercent);
        f.set("brainWideVarianceFraction", 0.5);
        f.set("perVoxelSeries", kDrift1fVoxelSeries);
        f.set("perVoxel", "each voxel: a random unit-norm mix of the per-voxel series, the whole scaled to its sigma over the run");
        noise.set("drift1f", f);
    }
    noise.set("physioPercent", o.physioPercent);
    if (physio.on) {
        Json p = Json::object();
        p.set("cardiacHz", physio.cardiacHz);
        p.set("cardiacDriftHz", kCardiacDriftHz);
        p.set("cardiacDriftPeriodSeconds", static_cast<double>(g.timepoints) * g.tr);
        p.set("respiratoryHz", physio.respiratoryHz);
        p.set("cardiacAliasedHz", aliasedHz(physio.cardiacHz, g.tr));
        p.set("respiratoryAliasedHz", aliasedHz(physio.respiratoryHz, g.tr));
        p.set("harmonicAmplitude", kPhysioHarmonic);
        p.set("sampledAt", "each volume's time t*TR");
        p.set("model", "per component cos(phi) + harmonicAmplitude*cos(2*phi + psi); amplitude physioPercent % of the baseline "
                       "times the voxel's weight; cardiac phi = 2*pi*integral of cardiacHz + cardiacDriftHz*sin(2*pi*t/period + psi_d)");
        Json w = Json::object();
        w.set("csf", static_cast<double>(kPhysioWeightCsf));
        w.set("vessel", static_cast<double>(kPhysioWeightVessel));
        w.set("grey", static_cast<double>(kPhysioWeightGrey));
        w.set("white", static_cast<double>(kPhysioWeightWhite));
        w.set("outside", 0.0);
        p.set("weights", w);
        p.set("vesselMm", kPhysioVesselMm);
        p.set("vessel", "brain voxels within vesselMm of the superior sagittal sinus, modelled as the brain's dorsal edge on "
                        "the mid-sagittal plane; a vessel voxel's weight is the larger of its tissue's and the vessel's");
        p.set("vesselVoxels", physio.vesselVoxels);
        noise.set("physio", p);
    }
    return noise;
}

}  // namespace sim
}  // namespace boldcast

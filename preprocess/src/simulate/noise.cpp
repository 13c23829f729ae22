// The simulator's noise and drift: the smoothing that colours white noise and
// its unit-variance rescaling, the run-wide drift shape and each voxel's drift.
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

Json noiseJson(const SimulateOptions& o, const DriftShape& drift) {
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
    return noise;
}

}  // namespace sim
}  // namespace boldcast

// The simulator's physiological noise: cardiac and respiratory signal sampled at
// each volume's time (so it aliases at the TR, as in a real run), weighted by
// where the pulsation is strong: CSF, the superior sagittal sinus, grey, white.
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "simulate_internal.h"

namespace boldcast {
namespace sim {

double aliasedHz(double f, double tr) { return std::fabs(f - std::round(f * tr) / tr); }

// φ(t) = φ0 + 2π∫₀ᵗ (f + Δ·sin(ωs + ψ)) ds = φ0 + 2πft − (2πΔ/ω)(cos(ωt + ψ) − cos ψ), ω = 2π/run.
double cardiacPhaseAt(const Physio& p, double t, double runSeconds) {
    const double w = 2.0 * kPi / runSeconds;
    return p.cardiacPhase + 2.0 * kPi * p.cardiacHz * t -
           kCardiacDriftHz * runSeconds * (std::cos(w * t + p.cardiacDriftPhase) - std::cos(p.cardiacDriftPhase));
}

namespace {

// The superior sagittal sinus as points in world mm: the brain's dorsal edge on the mid-sagittal
// plane (the middle of the brain's world x extent), one point per 1 mm of y: the highest brain
// voxel within a sagittal slab about that plane.
std::vector<Vec3> sagittalSinus(const Structural& s, double& midX) {
    const Dims d = s.dims;
    const Mat4& a = s.affine;
    auto world = [&](int64_t i, int64_t j, int64_t k) {
        return transformPoint(a, {static_cast<double>(i), static_cast<double>(j), static_cast<double>(k)});
    };
    double xLo = std::numeric_limits<double>::max(), xHi = -xLo, yLo = xLo, yHi = -xLo;
    for (int64_t k = 0; k < d[2]; ++k)
        for (int64_t j = 0; j < d[1]; ++j)
            for (int64_t i = 0; i < d[0]; ++i) {
                if (!s.brain[static_cast<size_t>(i + d[0] * (j + d[1] * k))]) continue;
                const Vec3 w = world(i, j, k);
                xLo = std::min(xLo, w[0]);
                xHi = std::max(xHi, w[0]);
                yLo = std::min(yLo, w[1]);
                yHi = std::max(yHi, w[1]);
            }
    midX = 0.5 * (xLo + xHi);
    if (xLo > xHi) return {};
    const double slab = std::max(1.0, 0.5 * std::max({s.spacing[0], s.spacing[1], s.spacing[2]}));
    const size_t bins = static_cast<size_t>(std::floor(yHi - yLo)) + 1;
    std::vector<Vec3> top(bins, Vec3{0.0, 0.0, -std::numeric_limits<double>::max()});
    for (int64_t k = 0; k < d[2]; ++k)
        for (int64_t j = 0; j < d[1]; ++j)
            for (int64_t i = 0; i < d[0]; ++i) {
                if (!s.brain[static_cast<size_t>(i + d[0] * (j + d[1] * k))]) continue;
                const Vec3 w = world(i, j, k);
                if (std::fabs(w[0] - midX) > slab) continue;
                Vec3& t = top[std::min(bins - 1, static_cast<size_t>(std::floor(w[1] - yLo)))];
                if (w[2] > t[2]) t = Vec3{midX, w[1], w[2]};
            }
    std::vector<Vec3> line;
    for (const Vec3& t : top)
        if (t[2] > -std::numeric_limits<double>::max()) line.push_back(t);
    return line;
}

}  // namespace

Physio physio(const SimulateOptions& o, const Structural& s, const std::vector<Tissue>& tissue, const FunctionalGeometry& g,
              const Mat4& A) {
    Physio p;
    if (!(o.physioPercent > 0.0)) return p;
    p.on = true;
    auto uniform = [&](uint64_t k) { return uniformOpen(counterHash(o.seed, kStreamPhysio, k, 0)); };
    p.cardiacHz = kCardiacLowHz + (kCardiacHighHz - kCardiacLowHz) * uniform(0);
    p.respiratoryHz = kRespiratoryLowHz + (kRespiratoryHighHz - kRespiratoryLowHz) * uniform(1);
    p.cardiacPhase = 2.0 * kPi * uniform(2);
    p.cardiacHarmonicPhase = 2.0 * kPi * uniform(3);
    p.cardiacDriftPhase = 2.0 * kPi * uniform(4);
    p.respiratoryPhase = 2.0 * kPi * uniform(5);
    p.respiratoryHarmonicPhase = 2.0 * kPi * uniform(6);

    const int64_t T = g.timepoints;
    const double run = static_cast<double>(T) * g.tr;
    p.series.resize(static_cast<size_t>(T));
    for (int64_t t = 0; t < T; ++t) {
        const double time = static_cast<double>(t) * g.tr;
        const double c = cardiacPhaseAt(p, time, run);
        const double r = p.respiratoryPhase + 2.0 * kPi * p.respiratoryHz * time;
        p.series[static_cast<size_t>(t)] =
            static_cast<float>(std::cos(c) + kPhysioHarmonic * std::cos(2.0 * c + p.cardiacHarmonicPhase) + std::cos(r) +
                               kPhysioHarmonic * std::cos(2.0 * r + p.respiratoryHarmonicPhase));
    }

    double midX = 0.0;
    const std::vector<Vec3> sinus = sagittalSinus(s, midX);
    const Dims fd = g.dims;
    const double reach2 = kPhysioVesselMm * kPhysioVesselMm;
    const float scale = static_cast<float>(o.physioPercent / 100.0);
    std::vector<uint8_t> vessel(voxelCount(fd), 0);
    p.weight.assign(voxelCount(fd), 0.0f);
    tbb::parallel_for(tbb::blocked_range<int64_t>(0, fd[2]), [&](const tbb::blocked_range<int64_t>& range) {
        for (int64_t k = range.begin(); k != range.end(); ++k)
            for (int64_t j = 0; j < fd[1]; ++j)
                for (int64_t i = 0; i < fd[0]; ++i) {
                    const size_t v = static_cast<size_t>(i + fd[0] * (j + fd[1] * k));
                    float w = 0.0f;
                    switch (tissue[v]) {
                        case Tissue::Csf: w = kPhysioWeightCsf; break;
                        case Tissue::Grey: w = kPhysioWeightGrey; break;
                        case Tissue::White: w = kPhysioWeightWhite; break;
                        case Tissue::Outside: break;
                    }
                    if (w > 0.0f) {
                        const Vec3 x = transformPoint(A, {static_cast<double>(i), static_cast<double>(j), static_cast<double>(k)});
                        if (std::fabs(x[0] - midX) <= kPhysioVesselMm)
                            for (const Vec3& q : sinus) {
                                const double dx = x[0] - q[0], dy = x[1] - q[1], dz = x[2] - q[2];
                                if (dx * dx + dy * dy + dz * dz <= reach2) {
                                    vessel[v] = 1;
                                    w = std::max(w, kPhysioWeightVessel);
                                    break;
                                }
                            }
                    }
                    p.weight[v] = w * scale;
                }
    });
    for (uint8_t f : vessel) p.vesselVoxels += f;
    return p;
}

}  // namespace sim
}  // namespace boldcast

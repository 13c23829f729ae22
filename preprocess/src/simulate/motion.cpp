// The simulator's head motion: six rigid-body parameters per volume, correlated with
// the task (a jerk at each block onset that settles, a smaller one back at its end) but not
// a copy of the HRF-convolved regressor, plus a slow random walk; and the rigid transform
// they give. A sustained shift through each block would be more task-like still, but with
// its derivative it spans the HRF regressor (R² 0.92-0.98 of it on the 24 motion columns in
// trials), so no confound regression could separate the two; the settling jerks leave R²
// near 0.5.
#include <algorithm>
#include <cmath>
#include <vector>

#include "boldcast/error.h"
#include "simulate_internal.h"

namespace boldcast {
namespace sim {

namespace {

// Gaussian smoothing over volumes (sigma in volumes), renormalised at the ends.
std::vector<double> smoothSeries(const std::vector<double>& x, double sigma) {
    const int64_t n = static_cast<int64_t>(x.size());
    const int radius = static_cast<int>(std::ceil(3.0 * sigma));
    std::vector<double> out(x.size(), 0.0);
    for (int64_t t = 0; t < n; ++t) {
        double acc = 0.0, sum = 0.0;
        for (int m = -radius; m <= radius; ++m) {
            const int64_t s = t + m;
            if (s < 0 || s >= n) continue;
            const double w = std::exp(-0.5 * m * m / (sigma * sigma));
            acc += w * x[static_cast<size_t>(s)];
            sum += w;
        }
        out[static_cast<size_t>(t)] = acc / sum;
    }
    return out;
}

// Scales x so that max |x| = 1 (left as is when it is all zero).
void toUnitPeak(std::vector<double>& x) {
    double peak = 0.0;
    for (double v : x) peak = std::max(peak, std::fabs(v));
    if (peak > 0.0)
        for (double& v : x) v /= peak;
}

}  // namespace

MotionModel motionModel(const SimulateOptions& o, const std::vector<Event>& events, const FunctionalGeometry& g) {
    if (!(o.motionMm >= 0.0) || !(o.motionDeg >= 0.0) || !std::isfinite(o.motionMm + o.motionDeg))
        throw Error("simulate: motion = " + toString(o.motionMm) + " mm, " + toString(o.motionDeg) +
                    " degrees: both must be finite and >= 0");
    if (!(o.motionEdgeFraction >= 0.0) || !(o.motionSpinHistory >= 0.0) || !std::isfinite(o.motionEdgeFraction + o.motionSpinHistory))
        throw Error("simulate: motion edge fraction and spin history must be finite and >= 0");
    const size_t T = static_cast<size_t>(g.timepoints);
    MotionModel m;
    m.parameters.assign(T, MotionParameters{});
    m.on = o.motionMm > 0.0 || o.motionDeg > 0.0;
    if (!m.on) return m;

    // A jerk at each block onset that settles over kMotionSettleVolumes (the head pushed as the
    // task starts), a smaller one at each offset, both smoothed over about a volume.
    auto transients = [&](bool onsets) {
        std::vector<double> x(T, 0.0);
        for (const Event& e : events) {
            const double at = onsets ? e.onset : e.onset + e.duration;
            for (size_t t = 0; t < T; ++t) {
                const double since = (static_cast<double>(t) * g.tr - at) / g.tr;  // volumes
                if (since >= -1e-9) x[t] += std::exp(-since / kMotionSettleVolumes);
            }
        }
        x = smoothSeries(x, kMotionSmoothVolumes);
        toUnitPeak(x);
        return x;
    };
    const std::vector<double> onset = transients(true), offset = transients(false);

    auto series = [&](int p) {
        std::vector<double> walk(T, 0.0);
        double level = 0.0;
        for (size_t t = 0; t < T; ++t) {
            double n1, n2;
            normalPair(counterHash(o.seed, kStreamMotion, static_cast<uint64_t>(p), t), n1, n2);
            level += n1;
            walk[t] = level;
        }
        double mean = 0.0;
        for (double v : walk) mean += v;
        mean /= static_cast<double>(T);
        for (double& v : walk) v -= mean;
        walk = smoothSeries(walk, kMotionWalkSmoothVolumes);
        toUnitPeak(walk);
        const uint64_t p64 = static_cast<uint64_t>(p);
        MotionMix& mix = m.mix[p];
        const double sign = uniformOpen(counterHash(o.seed, kStreamMotionMix, p64, 0)) < 0.5 ? -1.0 : 1.0;
        mix.onset = sign * (0.6 + 0.4 * uniformOpen(counterHash(o.seed, kStreamMotionMix, p64, 1)));
        mix.offset = -sign * (0.2 + 0.3 * uniformOpen(counterHash(o.seed, kStreamMotionMix, p64, 2)));
        mix.walk = 0.2 + 0.2 * uniformOpen(counterHash(o.seed, kStreamMotionMix, p64, 4));
        std::vector<double> x(T);
        for (size_t t = 0; t < T; ++t) x[t] = mix.onset * onset[t] + mix.offset * offset[t] + mix.walk * walk[t];
        toUnitPeak(x);
        return x;
    };
    std::vector<double> all[6];
    for (int p = 0; p < 6; ++p) all[p] = series(p);
    // Each parameter's share of its group's peak; the largest of the three reaches it.
    double weight[6];
    for (int group = 0; group < 2; ++group) {
        double largest = 0.0;
        for (int p = 3 * group; p < 3 * group + 3; ++p) {
            weight[p] = 0.35 + 0.65 * uniformOpen(counterHash(o.seed, kStreamMotionMix, static_cast<uint64_t>(p), 3));
            largest = std::max(largest, weight[p]);
        }
        for (int p = 3 * group; p < 3 * group + 3; ++p) weight[p] /= largest;
    }
    const double rotPeak = o.motionDeg * kPi / 180.0;
    for (int p = 0; p < 6; ++p) m.mix[p].weight = weight[p];
    for (size_t t = 0; t < T; ++t) {
        MotionParameters& q = m.parameters[t];
        q.transX = o.motionMm * weight[0] * all[0][t];
        q.transY = o.motionMm * weight[1] * all[1][t];
        q.transZ = o.motionMm * weight[2] * all[2][t];
        q.rotX = rotPeak * weight[3] * all[3][t];
        q.rotY = rotPeak * weight[4] * all[4][t];
        q.rotZ = rotPeak * weight[5] * all[5][t];
    }
    return m;
}

Vec3 gridCentre(const Mat4& A, const Dims& d) {
    return transformPoint(A, {0.5 * static_cast<double>(d[0] - 1), 0.5 * static_cast<double>(d[1] - 1),
                              0.5 * static_cast<double>(d[2] - 1)});
}

Json motionJson(const SimulateOptions& o, const MotionModel& m, const Vec3& centre) {
    Json j = Json::object();
    j.set("peakTranslationMm", o.motionMm);
    j.set("peakRotationDegrees", o.motionDeg);
    j.set("conventions", "fMRIPrep's: trans_* mm along world x, y, z (RAS); rot_* radians about world x, y, z through "
                         "the functional grid's centre; a still point p moves to R(p - c) + c + t, R = Rz*Ry*Rx");
    j.set("centreMm", vec3Json(centre));
    j.set("model", "per parameter: onset * (at each block onset a jump that settles, exp(-volumes / " + toString(kMotionSettleVolumes) +
                       ")) + offset * (the same at each block end) + walk * (a random walk), the jumps smoothed (sigma " +
                       toString(kMotionSmoothVolumes) + " volumes), the walk smoothed (sigma " + toString(kMotionWalkSmoothVolumes) +
                       " volumes), each term and the sum at peak 1, times weight (the largest of each group's three is 1) times "
                       "the group's peak");
    j.set("edgeFraction", o.motionEdgeFraction);
    j.set("spinHistory", o.motionSpinHistory);
    j.set("realignedResidual", "realigned run = still head + edgeFraction * (-grad I . d) + spinHistory * |grad I| * |d|^2 / mm, "
                               "d the voxel's displacement (mm), grad I the baseline's world gradient");
    Json mixes = Json::object();
    for (int p = 0; p < 6; ++p) {
        Json x = Json::object();
        x.set("onset", m.mix[p].onset);
        x.set("offset", m.mix[p].offset);
        x.set("walk", m.mix[p].walk);
        x.set("weight", m.mix[p].weight);
        mixes.set(kMotionParameterNames[static_cast<size_t>(p)], x);
    }
    j.set("mix", mixes);
    Json params = Json::object();
    for (int p = 0; p < 6; ++p) {
        std::vector<double> col(m.parameters.size());
        for (size_t t = 0; t < col.size(); ++t) {
            const MotionParameters& q = m.parameters[t];
            const double v[6] = {q.transX, q.transY, q.transZ, q.rotX, q.rotY, q.rotZ};
            col[t] = v[p];
        }
        params.set(kMotionParameterNames[static_cast<size_t>(p)], Json::arrayOf(col));
    }
    j.set("parameters", params);
    return j;
}

}  // namespace sim
}  // namespace boldcast

// The simulator's task: the block design, its predicted BOLD response, and the
// regions that respond (the activation map and the truth map).
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "simulate_internal.h"

namespace boldcast {
namespace sim {

namespace {

struct Region {
    const char* name;
    Vec3 centre;
    double radiusMm;
    double sign;
    double amplitudeScale;  // of activationPercent
};

constexpr double kRegionEdgeMm = 2.0;  // the weight tapers (cosine) over radius ± this

const Region kRegions[] = {
    {"left primary motor cortex", {-38.0, -22.0, 56.0}, 8.0, 1.0, 1.0},
    {"right visual cortex", {12.0, -88.0, 4.0}, 8.0, 1.0, 1.0},
    {"posterior cingulate (default mode)", {0.0, -52.0, 28.0}, 8.0, -1.0, 0.75},
};

double regionWeight(double r, double radius) {
    if (r <= radius - kRegionEdgeMm) return 1.0;
    if (r >= radius + kRegionEdgeMm) return 0.0;
    return 0.5 * (1.0 + std::cos(kPi * (r - (radius - kRegionEdgeMm)) / (2.0 * kRegionEdgeMm)));
}

}  // namespace

std::vector<Event> blockEvents(const FunctionalGeometry& g) {
    std::vector<Event> events;
    const double runSeconds = static_cast<double>(g.timepoints) * g.tr;
    for (int b = 0;; ++b) {
        // Rounded to the microsecond so that 3 * 21.6 prints as 64.8.
        const double onset = std::round((g.firstOnset + 2.0 * g.blockSeconds * b) * 1e6) / 1e6;
        if (onset + g.blockSeconds > runSeconds + 1e-9) break;
        Event e;
        e.onset = onset;
        e.duration = g.blockSeconds;
        e.trialType = "task";
        e.line = static_cast<size_t>(b) + 2;  // events.tsv: header on line 1
        events.push_back(e);
    }
    return events;
}

// The boxcar at TR/16 convolved with the canonical HRF, normalised to peak 1.
std::vector<double> blockResponse(const std::vector<Event>& events, int64_t timepoints, double tr) {
    const int micro = 16;
    const double dt = tr / micro;
    const size_t bins = static_cast<size_t>(timepoints) * micro;
    std::vector<double> box(bins, 0.0);
    for (const Event& e : events)
        for (size_t b = 0; b < bins; ++b) {
            const double t = static_cast<double>(b) * dt;
            if (t >= e.onset - 1e-9 && t < e.onset + e.duration - 1e-9) box[b] = 1.0;
        }
    const std::vector<double> hrf = canonicalHrf(dt);
    std::vector<double> out(static_cast<size_t>(timepoints), 0.0);
    double peak = 0.0;
    for (int64_t t = 0; t < timepoints; ++t) {
        const size_t b = static_cast<size_t>(t) * micro;
        double acc = 0.0;
        for (size_t m = 0; m < hrf.size() && m <= b; ++m) acc += hrf[m] * box[b - m];
        out[static_cast<size_t>(t)] = acc;
        peak = std::max(peak, acc);
    }
    if (peak > 0.0)
        for (double& v : out) v /= peak;
    return out;
}

void activationMaps(const Mat4& A, const Dims& fd, double activationPercent, std::vector<float>& activation, FloatVolume& truth) {
    activation.assign(voxelCount(fd), 0.0f);
    truth = FloatVolume(Grid{fd, A}, 0.0f);
    tbb::parallel_for(tbb::blocked_range<int64_t>(0, fd[2]), [&](const tbb::blocked_range<int64_t>& range) {
        for (int64_t k = range.begin(); k != range.end(); ++k)
            for (int64_t j = 0; j < fd[1]; ++j)
                for (int64_t i = 0; i < fd[0]; ++i) {
                    const size_t v = static_cast<size_t>(i + fd[0] * (j + fd[1] * k));
                    const Vec3 w = transformPoint(A, {static_cast<double>(i), static_cast<double>(j), static_cast<double>(k)});
                    double act = 0.0;
                    float inside = 0.0f;
                    for (const Region& r : kRegions) {
                        const double dx = w[0] - r.centre[0], dy = w[1] - r.centre[1], dz = w[2] - r.centre[2];
                        const double dist = std::sqrt(dx * dx + dy * dy + dz * dz);
                        act += r.sign * r.amplitudeScale * regionWeight(dist, r.radiusMm);
                        if (dist <= r.radiusMm) inside = static_cast<float>(r.sign);
                    }
                    activation[v] = static_cast<float>(act * activationPercent / 100.0);
                    // A null run (no activation) has nothing to find.
                    truth.voxels[v] = activationPercent != 0.0 ? inside : 0.0f;
                }
    });
}

Json designJson(const FunctionalGeometry& g, const std::vector<Event>& events) {
    Json design = Json::object();
    design.set("trialType", "task");
    design.set("blockSeconds", g.blockSeconds);
    design.set("restSeconds", g.blockSeconds);
    design.set("blockVolumes", static_cast<int64_t>(std::llround(g.blockSeconds / g.tr)));
    design.set("firstOnsetSeconds", g.firstOnset);
    Json onsets = Json::array();
    for (const Event& e : events) onsets.push(e.onset);
    design.set("onsetsSeconds", onsets);
    design.set("response", "boxcar (TR/16) convolved with the canonical HRF, sampled at t*TR, peak 1");
    return design;
}

Json regionsJson(const Mat4& A, const Dims& fd, double activationPercent) {
    Json regions = Json::array();
    for (const Region& r : kRegions) {
        Json j = Json::object();
        j.set("name", r.name);
        j.set("centreMm", vec3Json(r.centre));
        j.set("radiusMm", r.radiusMm);
        j.set("edgeMm", kRegionEdgeMm);
        j.set("sign", static_cast<int>(r.sign));
        j.set("amplitudePercent", r.sign * r.amplitudeScale * activationPercent);
        int64_t count = 0;
        for (int64_t k = 0; k < fd[2]; ++k)
            for (int64_t jj = 0; jj < fd[1]; ++jj)
                for (int64_t i = 0; i < fd[0]; ++i) {
                    const Vec3 w = transformPoint(A, {static_cast<double>(i), static_cast<double>(jj), static_cast<double>(k)});
                    const double dx = w[0] - r.centre[0], dy = w[1] - r.centre[1], dz = w[2] - r.centre[2];
                    if (activationPercent != 0.0 && std::sqrt(dx * dx + dy * dy + dz * dz) <= r.radiusMm) ++count;
                }
        j.set("truthVoxels", count);
        regions.push(j);
    }
    return regions;
}

}  // namespace sim
}  // namespace boldcast

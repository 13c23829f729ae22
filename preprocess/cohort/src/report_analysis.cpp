// What a run's .bcv says for its report: the peak step and voxel, the time course there,
// and prep's censoring and motion records.
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "boldcast/error.h"
#include "boldcast/view.h"
#include "report_parts.h"

namespace boldcast::report {

namespace {

// prep's censoring and motion records; the motion plot needs one displacement a step.
FileMotion motionRecords(const BcvFile& file) {
    FileMotion m = fileMotion(file);
    if (m.hasMotion && static_cast<int64_t>(m.framewiseDisplacement.size()) != file.timesteps())
        throw FormatError(file.path(), "metadata motion.framewise_displacement", std::to_string(m.framewiseDisplacement.size()) + " values",
                          "must have one value per step (" + std::to_string(file.timesteps()) + ")");
    return m;
}

// One step's share of the pass: its supra-threshold count and its largest |activity|.
struct StepPeak {
    uint64_t count = 0;
    float magnitude = 0.0f, value = 0.0f;
    uint64_t voxel = 0;
};

}  // namespace

RunAnalysis analyseRun(const BcvFile& file, bool timeCourse) {
    RunAnalysis r;
    r.timesteps = file.timesteps();
    if (r.timesteps < 1) throw FormatError(file.path(), "metadata functional.timesteps", "0", "a report needs the run's activity");
    r.tr = file.trSeconds();
    const Json* act = file.metadata().find("activity");
    const Json* units = act && act->isObject() ? act->find("units") : nullptr;
    r.units = units && units->isString() ? units->asString() : "";
    // The thresholds the pictures use: the file's defaults, as the renderer resolves them.
    RenderSettings probe;
    probe.mode = file.hasStructural() ? shared::kModeCombined : shared::kModeActivity;
    const RenderSettings resolved = resolveSettings(file, probe);
    r.thresholdPos = resolved.thresholdPos;
    r.thresholdNeg = resolved.thresholdNeg;
    r.events = fileEvents(file);
    r.motion = motionRecords(file);

    const float thrPos = static_cast<float>(r.thresholdPos), thrNeg = static_cast<float>(r.thresholdNeg);
    std::vector<StepPeak> steps(static_cast<size_t>(r.timesteps));
    tbb::parallel_for(int64_t{0}, r.timesteps, [&](int64_t t) {
        const FloatVolume a = file.stepActivity(t);
        StepPeak& p = steps[static_cast<size_t>(t)];
        for (size_t i = 0; i < a.voxels.size(); ++i) {
            const float v = a.voxels[i];
            p.count += (v >= thrPos || -v >= thrNeg) ? 1 : 0;
            if (std::fabs(v) > p.magnitude) {
                p.magnitude = std::fabs(v);
                p.value = v;
                p.voxel = i;
            }
        }
    });
    r.suprathreshold.resize(steps.size());
    float best = 0.0f;
    uint64_t mostCount = 0;
    for (size_t t = 0; t < steps.size(); ++t) {
        r.suprathreshold[t] = steps[t].count;
        if (steps[t].count > mostCount) {
            mostCount = steps[t].count;
            r.peakStep = static_cast<int64_t>(t);
        }
        if (steps[t].magnitude > best) {
            best = steps[t].magnitude;
            r.hasPeak = true;
            r.peakValueStep = static_cast<int64_t>(t);
        }
    }
    // Nothing past the thresholds anywhere: the cut-away shows the step of the peak.
    if (mostCount == 0) r.peakStep = r.peakValueStep;
    if (!r.hasPeak) return r;

    const uint64_t voxel = steps[static_cast<size_t>(r.peakValueStep)].voxel;
    const Grid& g = file.functionalGrid();
    r.peakVoxel = {static_cast<int64_t>(voxel % static_cast<uint64_t>(g.dims[0])),
                   static_cast<int64_t>(voxel / static_cast<uint64_t>(g.dims[0]) % static_cast<uint64_t>(g.dims[1])),
                   static_cast<int64_t>(voxel / (static_cast<uint64_t>(g.dims[0]) * static_cast<uint64_t>(g.dims[1])))};
    r.peakWorld = transformPoint(g.indexToWorld, {static_cast<double>(r.peakVoxel[0]), static_cast<double>(r.peakVoxel[1]),
                                                  static_cast<double>(r.peakVoxel[2])});
    r.peakValue = steps[static_cast<size_t>(r.peakValueStep)].value;
    if (!timeCourse) return r;
    r.timeCourse.resize(steps.size());
    tbb::parallel_for(int64_t{0}, r.timesteps, [&](int64_t t) {
        r.timeCourse[static_cast<size_t>(t)] = file.stepActivity(t).voxels[voxel];
    });
    return r;
}

}  // namespace boldcast::report

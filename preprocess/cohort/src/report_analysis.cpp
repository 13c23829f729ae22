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

// activity.censored: the steps prep left out of its estimates (indices of the file's
// steps), sorted and each once.
std::vector<int64_t> censoredSteps(const BcvFile& file) {
    std::vector<int64_t> out;
    const Json* act = file.metadata().find("activity");
    const Json* c = act && act->isObject() ? act->find("censored") : nullptr;
    if (!c || c->isNull()) return out;
    if (!c->isArray()) throw FormatError(file.path(), "metadata activity.censored", c->dump(), "must be an array of step indices");
    for (size_t i = 0; i < c->size(); ++i) {
        const Json& v = (*c)[i];
        const std::string field = "metadata activity.censored[" + std::to_string(i) + "]";
        if (!v.isNumber() || v.asNumber() != std::floor(v.asNumber()))
            throw FormatError(file.path(), field, v.dump(), "must be a whole step index");
        if (v.asNumber() < 0 || v.asNumber() >= static_cast<double>(file.timesteps()))
            throw FormatError(file.path(), field, v.dump(),
                              "lies outside the run's steps 0.." + std::to_string(file.timesteps() - 1));
        out.push_back(v.asInt());
    }
    std::sort(out.begin(), out.end());
    out.erase(std::unique(out.begin(), out.end()), out.end());
    return out;
}

// metadata `motion`: {framewise_displacement: [one a step, null for n/a], fd_censor_mm:
// number | null, confound_columns: [names]}.
bool motionRecord(const BcvFile& file, RunMotion& m) {
    const Json* mo = file.metadata().find("motion");
    if (!mo || mo->isNull()) return false;
    const std::string& path = file.path();
    if (!mo->isObject()) throw FormatError(path, "metadata motion", mo->dump(), "must be an object");
    const Json* fd = mo->find("framewise_displacement");
    if (!fd || !fd->isArray())
        throw FormatError(path, "metadata motion.framewise_displacement", fd ? fd->dump() : "", "must be an array, one value a step");
    if (static_cast<int64_t>(fd->size()) != file.timesteps())
        throw FormatError(path, "metadata motion.framewise_displacement", std::to_string(fd->size()) + " values",
                          "must have one value per step (" + std::to_string(file.timesteps()) + ")");
    for (size_t i = 0; i < fd->size(); ++i) {
        const Json& v = (*fd)[i];
        if (v.isNull()) {
            m.fd.push_back(std::numeric_limits<double>::quiet_NaN());
        } else if (v.isNumber() && v.asNumber() >= 0) {
            m.fd.push_back(v.asNumber());
        } else {
            throw FormatError(path, "metadata motion.framewise_displacement[" + std::to_string(i) + "]", v.dump(),
                              "must be a distance in mm (>= 0) or null");
        }
    }
    if (const Json* c = mo->find("fd_censor_mm"); c && !c->isNull()) {
        if (!c->isNumber() || !(c->asNumber() > 0))
            throw FormatError(path, "metadata motion.fd_censor_mm", c->dump(), "must be a distance in mm (> 0) or null");
        m.hasFdCensor = true;
        m.fdCensorMm = c->asNumber();
    }
    if (const Json* cols = mo->find("confound_columns"); cols && !cols->isNull()) {
        if (!cols->isArray()) throw FormatError(path, "metadata motion.confound_columns", cols->dump(), "must be an array of names");
        for (const Json& n : cols->items()) {
            if (!n.isString()) throw FormatError(path, "metadata motion.confound_columns", n.dump(), "must be a column name");
            m.confoundColumns.push_back(n.asString());
        }
    }
    return true;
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
    r.censored = censoredSteps(file);
    r.hasMotion = motionRecord(file, r.motion);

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

#include "first_view.h"

#include <algorithm>
#include <cmath>

#include <glm/glm.hpp>

#include "boldcast/transfer.h"
#include "boldcast/view.h"

namespace boldcast::app {

namespace {

glm::dvec3 toGlm(const Vec3& v) { return {v[0], v[1], v[2]}; }

// The step with the largest positive activity, else (none positive) the most negative.
int64_t strongestStep(const BcvFile& file, bool& positive) {
    int64_t best = 0;
    float bestPos = 0.0f, bestNeg = 0.0f;
    int64_t bestNegStep = 0;
    for (int64_t t = 0; t < file.timesteps(); ++t) {
        const bcv::StepInfo& info = file.stepInfo(t);
        if (info.maxValue > bestPos) {
            bestPos = info.maxValue;
            best = t;
        }
        if (-info.minValue > bestNeg) {
            bestNeg = -info.minValue;
            bestNegStep = t;
        }
    }
    positive = bestPos > 0.0f || !(bestNeg > 0.0f);
    return positive ? best : bestNegStep;
}

// World position of the step's strongest voxel of that sign.
glm::dvec3 peakOf(const BcvFile& file, int64_t t, bool positive) {
    const FloatVolume a = file.stepActivity(t);
    size_t best = 0;
    for (size_t i = 1; i < a.voxels.size(); ++i)
        if (positive ? a.voxels[i] > a.voxels[best] : a.voxels[i] < a.voxels[best]) best = i;
    const auto& d = a.grid.dims;
    const int64_t n = static_cast<int64_t>(best);
    const double i = static_cast<double>(n % d[0]), j = static_cast<double>((n / d[0]) % d[1]), k = static_cast<double>(n / (d[0] * d[1]));
    return toGlm(transformPoint(a.grid.indexToWorld, {i, j, k}));
}

}  // namespace

FirstView firstView(const BcvFile& file, const RenderSettings& scene) {
    FirstView v;
    v.scene = scene;
    if (file.timesteps() < 1) return v;
    bool positive = true;
    const int64_t t = strongestStep(file, positive);
    const glm::dvec3 peak = peakOf(file, t, positive);
    const Grid& g = file.brickSpace();
    const double nx = static_cast<double>(g.dims[0]), ny = static_cast<double>(g.dims[1]), nz = static_cast<double>(g.dims[2]);
    const glm::dvec3 centre = toGlm(transformPoint(g.indexToWorld, {(nx - 1) / 2.0, (ny - 1) / 2.0, (nz - 1) / 2.0}));
    RenderSettings& s = v.scene;
    s.time = t;
    s.tf = presetTf("brain");
    s.blend = shared::kBlendActivityOverAnatomy;
    // The camera on the peak's side of the superior axis (a positive azimuth turns the
    // viewer toward +x, the subject's right in RAS).
    s.camera.azimuthDeg = peak.x < centre.x ? -kFirstViewAzimuthDeg : kFirstViewAzimuthDeg;
    s.camera.elevationDeg = kFirstViewElevationDeg;
    // The cut-away plane faces the viewer (PlayerState::frameSettings); through the peak,
    // it opens the activity's section.
    const shared::ViewRays rays = viewRays(file, resolveSettings(file, s));
    const glm::dvec3 eye = toGlm(transformPoint(g.indexToWorld, {rays.eye[0], rays.eye[1], rays.eye[2]}));
    const glm::dvec3 toViewer = (eye - centre) / glm::length(eye - centre);
    v.cut = true;
    v.cutDepthMm = glm::dot(toViewer, peak - centre);
    return v;
}

std::pair<int, int> firstWindowSize(int workWidth, int workHeight) {
    if (workWidth < 1 || workHeight < 1) return {1280, 800};
    return {std::max(640, static_cast<int>(workWidth * 0.85)), std::max(480, static_cast<int>(workHeight * 0.85))};
}

WindowLayout windowLayout(int framebufferWidth, int panelWidth, bool panelShown) {
    WindowLayout l;
    l.panelWidth = panelShown ? std::clamp(panelWidth, 0, static_cast<int>(framebufferWidth * 0.4)) : 0;
    l.volumeX = l.panelWidth;
    l.volumeWidth = std::max(1, framebufferWidth - l.panelWidth);
    return l;
}

}  // namespace boldcast::app

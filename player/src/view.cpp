// Settings resolution, camera rays and frame tables shared by the CPU and GL backends.
#include "boldcast/view.h"

#include <algorithm>
#include <cmath>

#include <glm/glm.hpp>
#include <glm/gtc/constants.hpp>

#include "boldcast/affine.h"
#include "boldcast/error.h"

namespace boldcast {

namespace {

// formats' Mat4 is row-major (m[row][col]); GLM's matrices are column-major (m[col][row]).
glm::dmat4 columnMajor(const Mat4& m) {
    glm::dmat4 r(0.0);
    for (int row = 0; row < 4; ++row)
        for (int col = 0; col < 4; ++col) r[col][row] = m[static_cast<size_t>(row)][static_cast<size_t>(col)];
    return r;
}
glm::dvec3 dvec(const Vec3& v) { return {v[0], v[1], v[2]}; }
// An affine map's linear part times v, then its translation: the sums in the order of
// formats' transformPoint (GLM's dmat4 · dvec4 adds the columns pairwise, which rounds differently).
glm::dvec3 linear(const glm::dmat4& m, const glm::dvec3& v) { return glm::dmat3(m) * v; }
glm::dvec3 point(const glm::dmat4& m, const glm::dvec3& p) { return linear(m, p) + glm::dvec3(m[3]); }
// v / |v|, divided (glm::normalize multiplies by an inverse square root, which rounds differently).
glm::dvec3 unit(const glm::dvec3& v) { return v / glm::length(v); }
double radians(double degrees) { return degrees * glm::pi<double>() / 180.0; }

// The file's display window: prep's, else the structural value range.
void fileWindow(const BcvFile& f, double& lo, double& hi) {
    lo = 0;
    hi = 1;
    if (!f.hasStructural()) return;
    const Json& meta = f.metadata();
    const Json* w = meta.find("display") ? meta["display"].find("window") : nullptr;
    if (w && w->isArray() && w->size() == 2) {
        lo = (*w)[0].asNumber();
        hi = (*w)[1].asNumber();
    } else {
        const Json& r = meta["structural"]["value_range"];
        lo = r[0].asNumber();
        hi = r[1].asNumber();
    }
    if (!(hi > lo)) hi = lo + 1;
}

}  // namespace

void checkSettings(const RenderSettings& s) {
    if (s.width < 1 || s.width > 16384) throw SettingsError("", "RenderSettings::width", toString(s.width), "each side must be 1..16384 pixels");
    if (s.height < 1 || s.height > 16384)
        throw SettingsError("", "RenderSettings::height", toString(s.height), "each side must be 1..16384 pixels");
    if (!(s.step > 0.01) || s.step > 16) throw SettingsError("", "RenderSettings::step", toString(s.step), "must be 0.01..16 voxels");
    if (!(s.ert > 0) || s.ert > 1) throw SettingsError("", "RenderSettings::ert", toString(s.ert), "must be in (0, 1]");
    if (!(s.activityOpacity >= 0) || s.activityOpacity > 4)
        throw SettingsError("", "RenderSettings::activityOpacity", toString(s.activityOpacity), "must be 0..4");
    if (s.clips.size() > static_cast<size_t>(kMaxClipPlanes))
        throw SettingsError("", "RenderSettings::clips", toString(s.clips.size()) + " planes", "at most " + toString(kMaxClipPlanes));
    // Both 0 stands for the file's window, which resolveSettings() makes sound.
    if (!(s.windowLo == 0 && s.windowHi == 0) && !(s.windowHi > s.windowLo))
        throw SettingsError("", "RenderSettings::windowLo/windowHi", toString(s.windowLo) + "," + toString(s.windowHi), "needs LO < HI");
    if (s.mode < shared::kModeCombined || s.mode > shared::kModeMinIp)
        throw SettingsError("", "RenderSettings::mode", toString(s.mode), "unknown mode");
    if (!(std::abs(s.camera.eyeOffsetMm) <= kMaxEyeOffsetMm))
        throw SettingsError("", "Camera::eyeOffsetMm", toString(s.camera.eyeOffsetMm), "must be -" + toString(kMaxEyeOffsetMm) + ".." + toString(kMaxEyeOffsetMm) + " mm");
    // Parallel rays see the same image from any eye position: no parallax, no pair.
    if (s.camera.eyeOffsetMm != 0 && !s.camera.perspective)
        throw SettingsError("", "Camera::eyeOffsetMm", toString(s.camera.eyeOffsetMm),
                            "a stereo eye needs the perspective camera (orthographic projection has no parallax)");
}

RenderSettings resolveSettings(const BcvFile& f, const RenderSettings& in) {
    checkSettings(in);
    RenderSettings s = in;
    const bool hasStruct = f.hasStructural(), hasFunc = f.timesteps() > 0;
    if (s.windowLo == 0 && s.windowHi == 0) fileWindow(f, s.windowLo, s.windowHi);
    if (s.tf.table.empty()) s.tf = presetTf("translucent");
    if (s.lut.name.empty()) s.lut = builtinLut("gray");
    if (s.posLut.name.empty()) s.posLut = builtinLut("warm");
    if (s.negLut.name.empty()) s.negLut = builtinLut("cool");
    if (hasFunc) {
        const Json& act = f.metadata()["activity"];
        const double def = act.find("default_threshold") ? act["default_threshold"].asNumber() : 1.0;
        const double floorThr = act.find("floor_threshold") ? act["floor_threshold"].asNumber() : 0.0;
        if (s.thresholdPos < 0) s.thresholdPos = def;
        if (s.thresholdNeg < 0) s.thresholdNeg = s.thresholdPos;
        // The player never goes below prep's floor: below it, prep zeroed the data anyway.
        s.thresholdPos = std::max(s.thresholdPos, floorThr);
        s.thresholdNeg = std::max(s.thresholdNeg, floorThr);
        if (!(s.thresholdPos > 0) || !(s.thresholdNeg > 0))
            throw SettingsError("", "RenderSettings::thresholdPos/thresholdNeg", toString(s.thresholdPos) + "," + toString(s.thresholdNeg),
                                "must be > 0");
        if (s.time < 0 || s.time >= f.timesteps())
            throw SettingsError("", "RenderSettings::time", toString(s.time), "outside 0.." + toString(f.timesteps() - 1));
    }
    if (!hasStruct && (s.mode == shared::kModeStructural || s.mode == shared::kModeMip || s.mode == shared::kModeMinIp))
        throw SettingsError(f.path(), "RenderSettings::mode",
                            s.mode == shared::kModeStructural ? "structural" : (s.mode == shared::kModeMip ? "mip" : "minip"),
                            "needs a structural volume, and this file has none (functional only)");
    if (!hasFunc && s.mode == shared::kModeActivity)
        throw SettingsError(f.path(), "RenderSettings::mode", "activity", "needs activity, and this file has none (structural only)");
    return s;
}

ViewRays viewRays(const BcvFile& f, const RenderSettings& s) {
    const Grid& space = f.brickSpace();
    const glm::dmat4 i2w = columnMajor(space.indexToWorld);
    const glm::dmat4 w2i = columnMajor(inverseAffine(space.indexToWorld));
    const double nx = static_cast<double>(space.dims[0]), ny = static_cast<double>(space.dims[1]),
                 nz = static_cast<double>(space.dims[2]);
    // Orbit about the box centre at the distance where the bounding sphere fills the field of view.
    const glm::dvec3 centre = point(i2w, {(nx - 1) / 2.0, (ny - 1) / 2.0, (nz - 1) / 2.0});
    double radius = 0;
    for (int c = 0; c < 8; ++c) {
        const glm::dvec3 corner = point(i2w, {c & 1 ? nx - 0.5 : -0.5, c & 2 ? ny - 0.5 : -0.5, c & 4 ? nz - 0.5 : -0.5});
        radius = std::max(radius, glm::length(corner - centre));
    }
    const double az = radians(s.camera.azimuthDeg);
    const double el = radians(std::clamp(s.camera.elevationDeg, -89.9, 89.9));
    const glm::dvec3 back = {std::sin(az) * std::cos(el), std::cos(az) * std::cos(el), std::sin(el)};  // centre -> eye
    const glm::dvec3 forward = -back;
    const glm::dvec3 right = unit(glm::cross(forward, {0.0, 0.0, 1.0}));
    const glm::dvec3 up = glm::cross(right, forward);
    const double halfFov = s.camera.fovDeg * glm::pi<double>() / 360.0;
    const double dist = radius / std::sin(halfFov);
    // A stereo eye: moved along the right, its image plane shifted back by the same amount
    // at the orbit distance, so that each pixel's ray meets the mono one on the plane
    // through the centre facing the camera (an off-axis frustum; the axis stays parallel).
    const double eyeOffset = s.camera.eyeOffsetMm;
    const glm::dvec3 eye = centre + back * dist + right * eyeOffset;
    const double zoom = s.camera.zoom > 0 ? s.camera.zoom : 1.0;
    const double halfH = s.camera.perspective ? std::tan(halfFov) / zoom : radius / zoom;
    const double aspect = static_cast<double>(s.width) / s.height;

    ViewRays v{};
    const glm::dvec3 eyeIdx = point(w2i, eye);
    const glm::dvec3 fwdIdx = linear(w2i, forward);
    v.base = glm::vec3(s.camera.perspective ? fwdIdx - linear(w2i, right * (eyeOffset / dist)) : eyeIdx);
    v.du = glm::vec3(linear(w2i, right * halfH));
    v.dv = glm::vec3(linear(w2i, up * halfH));
    v.eye = glm::vec3(eyeIdx);
    v.dir = glm::vec3(unit(fwdIdx));
    v.perspective = s.camera.perspective ? 1 : 0;
    v.uScale = static_cast<float>(2.0 / s.width * aspect);
    v.uOffset = static_cast<float>((1.0 / s.width - 1.0) * aspect + s.camera.panX);
    v.vScale = static_cast<float>(-2.0 / s.height);
    v.vOffset = static_cast<float>(1.0 - 1.0 / s.height + s.camera.panY);
    for (int a = 0; a < 3; ++a) v.boxHi[a] = static_cast<float>(space.dims[static_cast<size_t>(a)]) - 0.5f;
    // Clip planes in brick-index space: (Lᵀn)·p <= offset - n·T, for index -> world p ↦ L·p + T.
    const glm::dmat3 L(i2w);
    const glm::dvec3 T(i2w[3]);
    for (const ClipPlane& cp : s.clips) {
        const glm::dvec3 n = dvec(cp.normal), nw = unit(n);
        // nw · L, a row vector times L, is Lᵀn.
        v.planes[v.planeCount++] = glm::vec4(glm::vec3(nw * L), static_cast<float>(cp.offset / glm::length(n) - glm::dot(nw, T)));
    }
    v.hasFunc = f.timesteps() > 0 ? 1 : 0;
    const Mat4 toFunc = v.hasFunc ? multiply(inverseAffine(f.functionalGrid().indexToWorld), space.indexToWorld) : Mat4{};
    for (size_t i = 0; i < 3; ++i)
        for (size_t j = 0; j < 4; ++j) v.toFunc[i][static_cast<int>(j)] = static_cast<float>(toFunc[i][j]);
    return v;
}

int maxLatticeSteps(const std::array<int64_t, 3>& n, double step) {
    const double diag = std::sqrt(static_cast<double>(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]));
    return static_cast<int>(std::ceil(diag / step)) + 8;
}

FrameScalars frameScalars(const RenderSettings& s, const std::array<int64_t, 3>& n) {
    FrameScalars f;
    f.winLo = static_cast<float>(s.windowLo);
    f.winInv = shared::windowInverse(f.winLo, static_cast<float>(s.windowHi));
    f.thrPos = static_cast<float>(s.thresholdPos);
    f.thrNeg = static_cast<float>(s.thresholdNeg);
    f.dt = static_cast<float>(s.step);
    f.invDt = 1.0f / f.dt;
    f.ert = s.useErt ? static_cast<float>(s.ert) : shared::kErtOff;
    f.actGain = static_cast<float>(s.activityOpacity);
    f.maxSteps = maxLatticeSteps(n, s.step);
    return f;
}

void frameTables(const RenderSettings& s, FrameTables& t) {
    const float dt = static_cast<float>(s.step);
    for (int i = 0; i < shared::kTfSize; ++i) {
        const size_t e = static_cast<size_t>(i);
        for (size_t c = 0; c < 3; ++c) {
            t.lut[i][c] = s.lut.rgb[e][c] / 255.0f;
            t.pos[i][c] = s.posLut.rgb[e][c] / 255.0f;
            t.neg[i][c] = s.negLut.rgb[e][c] / 255.0f;
        }
        const float alpha = shared::correctOpacity(s.tf.table[e], dt);
        for (size_t c = 0; c < 3; ++c) t.structural[i][c] = alpha * t.lut[i][c];
        t.structural[i][3] = alpha;
    }
}

}  // namespace boldcast

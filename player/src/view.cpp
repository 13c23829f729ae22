// Settings resolution, camera rays and frame tables shared by the CPU and GL backends.
#include "boldcast/view.h"

#include <algorithm>
#include <cmath>

#include "boldcast/affine.h"
#include "boldcast/error.h"

namespace boldcast {

namespace {

constexpr double kPi = 3.14159265358979323846;

double dot3(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
Vec3 cross3(const Vec3& a, const Vec3& b) {
    return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
Vec3 normalize3(const Vec3& a) {
    const double n = std::sqrt(dot3(a, a));
    return {a[0] / n, a[1] / n, a[2] / n};
}
Vec3 linear(const Mat4& m, const Vec3& v) {
    return {m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2], m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
            m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2]};
}
void put(float out[3], const Vec3& v) {
    for (int a = 0; a < 3; ++a) out[a] = static_cast<float>(v[static_cast<size_t>(a)]);
}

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
    const Mat4& i2w = space.indexToWorld;
    const Mat4 w2i = inverseAffine(i2w);
    const double nx = static_cast<double>(space.dims[0]), ny = static_cast<double>(space.dims[1]),
                 nz = static_cast<double>(space.dims[2]);
    // Orbit about the box centre at the distance where the bounding sphere fills the field of view.
    const Vec3 centre = transformPoint(i2w, {(nx - 1) / 2.0, (ny - 1) / 2.0, (nz - 1) / 2.0});
    double radius = 0;
    for (int c = 0; c < 8; ++c) {
        const Vec3 corner = transformPoint(i2w, {c & 1 ? nx - 0.5 : -0.5, c & 2 ? ny - 0.5 : -0.5, c & 4 ? nz - 0.5 : -0.5});
        const Vec3 d = {corner[0] - centre[0], corner[1] - centre[1], corner[2] - centre[2]};
        radius = std::max(radius, std::sqrt(dot3(d, d)));
    }
    const double az = s.camera.azimuthDeg * kPi / 180.0;
    const double el = std::clamp(s.camera.elevationDeg, -89.9, 89.9) * kPi / 180.0;
    const Vec3 back = {std::sin(az) * std::cos(el), std::cos(az) * std::cos(el), std::sin(el)};  // centre -> eye
    const Vec3 forward = {-back[0], -back[1], -back[2]};
    const Vec3 right = normalize3(cross3(forward, {0, 0, 1}));
    const Vec3 up = cross3(right, forward);
    const double halfFov = s.camera.fovDeg * kPi / 360.0;
    const double dist = radius / std::sin(halfFov);
    const Vec3 eye = {centre[0] + back[0] * dist, centre[1] + back[1] * dist, centre[2] + back[2] * dist};
    const double zoom = s.camera.zoom > 0 ? s.camera.zoom : 1.0;
    const double halfH = s.camera.perspective ? std::tan(halfFov) / zoom : radius / zoom;
    const double aspect = static_cast<double>(s.width) / s.height;

    ViewRays v;
    const Vec3 eyeIdx = transformPoint(w2i, eye);
    const Vec3 fwdIdx = linear(w2i, forward);
    put(v.base, s.camera.perspective ? fwdIdx : eyeIdx);
    put(v.du, linear(w2i, {right[0] * halfH, right[1] * halfH, right[2] * halfH}));
    put(v.dv, linear(w2i, {up[0] * halfH, up[1] * halfH, up[2] * halfH}));
    put(v.eye, eyeIdx);
    put(v.dir, normalize3(fwdIdx));
    v.perspective = s.camera.perspective;
    v.uScale = static_cast<float>(2.0 / s.width * aspect);
    v.uOffset = static_cast<float>((1.0 / s.width - 1.0) * aspect + s.camera.panX);
    v.vScale = static_cast<float>(-2.0 / s.height);
    v.vOffset = static_cast<float>(1.0 - 1.0 / s.height + s.camera.panY);
    for (int a = 0; a < 3; ++a) v.boxHi[a] = static_cast<float>(space.dims[static_cast<size_t>(a)]) - 0.5f;
    // Clip planes in brick-index space: (Lᵀn)·p <= offset - n·T.
    for (const ClipPlane& cp : s.clips) {
        const Vec3 nw = normalize3(cp.normal);
        Vec3 ni{};
        for (int a = 0; a < 3; ++a) ni[a] = i2w[0][a] * nw[0] + i2w[1][a] * nw[1] + i2w[2][a] * nw[2];
        const double c = cp.offset / std::sqrt(dot3(cp.normal, cp.normal)) - (nw[0] * i2w[0][3] + nw[1] * i2w[1][3] + nw[2] * i2w[2][3]);
        IndexPlane p;
        put(p.n, ni);
        p.c = static_cast<float>(c);
        v.planes.push_back(p);
    }
    v.hasFunc = f.timesteps() > 0;
    const Mat4 toFunc = v.hasFunc ? multiply(inverseAffine(f.functionalGrid().indexToWorld), i2w) : Mat4{};
    for (size_t i = 0; i < 3; ++i)
        for (size_t j = 0; j < 4; ++j) v.toFunc[i][j] = static_cast<float>(toFunc[i][j]);
    return v;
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

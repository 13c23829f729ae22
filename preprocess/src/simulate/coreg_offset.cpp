// The simulator's known func -> struct misalignment: the functional headers are written moved
// by a rigid transform (the data are not), as a scanner's or converter's header can be off, so
// that coregistration has a known answer to find.
#include <cmath>
#include <vector>

#include "boldcast/error.h"
#include "boldcast/realign.h"
#include "simulate_internal.h"

namespace boldcast {
namespace sim {

namespace {

// A unit vector uniform on the sphere from two hashes of the seed.
Vec3 direction(uint64_t seed, uint64_t which) {
    const double z = 2.0 * uniformOpen(counterHash(seed, kStreamCoregOffset, which, 0)) - 1.0;
    const double phi = 2.0 * kPi * uniformOpen(counterHash(seed, kStreamCoregOffset, which, 1));
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    return {r * std::cos(phi), r * std::sin(phi), z};
}

void check(const char* field, double v) {
    if (!(v >= 0.0) || !(v <= 30.0))
        throw Error(std::string("simulate: ") + field + " = " + toString(v) + ": must be between 0 and 30");
}

}  // namespace

CoregOffset coregOffset(const SimulateOptions& o, const Vec3& c) {
    check("coregOffsetMm", o.coregOffsetMm);
    check("coregOffsetDeg", o.coregOffsetDeg);
    CoregOffset out;
    out.centre = c;
    out.on = o.coregOffsetMm > 0.0 || o.coregOffsetDeg > 0.0;
    if (!out.on) return out;
    out.translationDirection = direction(o.seed, 0);
    out.rotationAxis = direction(o.seed, 1);
    // Rodrigues: R = cos θ I + sin θ [k]x + (1 - cos θ) k kᵀ, about c, then the translation.
    const Vec3& k = out.rotationAxis;
    const double th = o.coregOffsetDeg * kPi / 180.0, cs = std::cos(th), sn = std::sin(th);
    const double cross[3][3] = {{0, -k[2], k[1]}, {k[2], 0, -k[0]}, {-k[1], k[0], 0}};
    Mat4& e = out.error;
    for (int r = 0; r < 3; ++r) {
        for (int q = 0; q < 3; ++q) e[r][q] = (r == q ? cs : 0.0) + sn * cross[r][q] + (1.0 - cs) * k[r] * k[q];
        double off = c[r] + o.coregOffsetMm * out.translationDirection[r];
        for (int q = 0; q < 3; ++q) off -= e[r][q] * c[q];
        e[r][3] = off;
    }
    return out;
}

MotionModel motionInHeaderWorld(const MotionModel& m, const CoregOffset& offset, const Vec3& written) {
    MotionModel out = m;
    if (!offset.on || !m.on) return out;
    const Mat4 inv = inverseAffine(offset.error);
    for (size_t t = 0; t < out.parameters.size(); ++t)
        out.parameters[t] =
            rigidParameters(multiply(offset.error, multiply(rigidTransform(m.parameters[t], offset.centre), inv)), written);
    return out;
}

Json coregistrationJson(const SimulateOptions& o, const CoregOffset& offset, const Mat4& trueAffine, const Vec3& written) {
    const MotionParameters c = rigidParameters(inverseAffine(offset.error), written);
    Json j = Json::object();
    j.set("offsetMm", o.coregOffsetMm);
    j.set("offsetDegrees", o.coregOffsetDeg);
    j.set("conventions", "the correction C (world -> world) from the functional header's world as written to the structural's, "
                         "as coregistration should find it: C(p) = R(p - c) + c + t, R = Rz*Ry*Rx, c = centre_mm (the written "
                         "functional grid's centre); trans_* mm, rot_* radians; the true affine is C times the written one");
    j.set("trans_x", c.transX);
    j.set("trans_y", c.transY);
    j.set("trans_z", c.transZ);
    j.set("rot_x", c.rotX);
    j.set("rot_y", c.rotY);
    j.set("rot_z", c.rotZ);
    j.set("centre_mm", vec3Json(written));
    j.set("offsetTranslationDirection", vec3Json(offset.translationDirection));
    j.set("offsetRotationAxis", vec3Json(offset.rotationAxis));
    j.set("trueAffine", affineRows(trueAffine));
    return j;
}

}  // namespace sim
}  // namespace boldcast

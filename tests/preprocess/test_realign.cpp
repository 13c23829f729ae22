// Rigid realignment: closed-form cases on an analytic head (sampled exactly at the moved
// positions, so only the fit's own error remains), the rigid Jacobian against finite
// differences, the simulator's motion truth recovered from its raw run, identical results at
// 1 and 2 threads, and bad input.
#include <catch2/catch.hpp>

#include <tbb/global_control.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <vector>

#include "boldcast/error.h"
#include "boldcast/realign.h"
#include "boldcast/simulate.h"

namespace {

using namespace boldcast;

const double kPi = 3.14159265358979323846;
const double kDeg = kPi / 180.0;

// A 40x40x24 oblique grid of 3x3x4 mm.
RealignGrid testGrid() {
    RealignGrid g;
    g.dims = {40, 40, 24};
    const double c = std::cos(10 * kDeg), s = std::sin(10 * kDeg);
    g.affine = identity4();
    g.affine[0] = {3.0, 0.0, 0.0, -60.0};
    g.affine[1] = {0.0, 3.0 * c, -4.0 * s, -55.0};
    g.affine[2] = {0.0, 3.0 * s, 4.0 * c, -40.0};
    return g;
}

// A smooth analytic "head" in world mm: an ellipsoid shell with blobs inside.
double head(const Vec3& p) {
    const double r = std::sqrt(p[0] * p[0] / (45.0 * 45.0) + p[1] * p[1] / (55.0 * 55.0) + p[2] * p[2] / (40.0 * 40.0));
    double v = 1000.0 / (1.0 + std::exp((r - 1.0) / 0.15));
    const double blobs[4][4] = {{15, 10, 5, 400}, {-20, -15, 10, -300}, {5, -30, -10, 250}, {-10, 25, -15, 350}};
    for (const auto& b : blobs) {
        const double d2 = (p[0] - b[0]) * (p[0] - b[0]) + (p[1] - b[1]) * (p[1] - b[1]) + (p[2] - b[2]) * (p[2] - b[2]);
        v += b[3] * std::exp(-d2 / (2.0 * 10.0 * 10.0));
    }
    return v;
}

// The head seen in a volume whose motion is m: a still point p is at M p, so the volume at x shows head(M⁻¹ x).
std::vector<float> movedHead(const RealignGrid& g, const MotionParameters& m) {
    const Mat4 Minv = inverseAffine(rigidTransform(m, realignCentre(g)));
    std::vector<float> v(static_cast<size_t>(g.dims[0] * g.dims[1] * g.dims[2]));
    for (int64_t k = 0; k < g.dims[2]; ++k)
        for (int64_t j = 0; j < g.dims[1]; ++j)
            for (int64_t i = 0; i < g.dims[0]; ++i) {
                const Vec3 x = transformPoint(g.affine, {double(i), double(j), double(k)});
                v[static_cast<size_t>(i + g.dims[0] * (j + g.dims[1] * k))] = static_cast<float>(head(transformPoint(Minv, x)));
            }
    return v;
}

std::vector<uint8_t> headMask(const RealignGrid& g) {
    const std::vector<float> still = movedHead(g, {});
    std::vector<uint8_t> m(still.size());
    for (size_t v = 0; v < m.size(); ++v) m[v] = still[v] > 300.0f ? 1 : 0;
    return m;
}

double translationError(const MotionParameters& a, const MotionParameters& b) {
    return std::max({std::fabs(a.transX - b.transX), std::fabs(a.transY - b.transY), std::fabs(a.transZ - b.transZ)});
}
double rotationErrorDeg(const MotionParameters& a, const MotionParameters& b) {
    return std::max({std::fabs(a.rotX - b.rotX), std::fabs(a.rotY - b.rotY), std::fabs(a.rotZ - b.rotZ)}) / kDeg;
}

}  // namespace

TEST_CASE("rigidTransform and rigidParameters invert each other, and the Jacobian matches finite differences", "[realign]") {
    const Vec3 c{2.0, -5.0, 7.0};
    const MotionParameters m{1.2, -0.7, 2.5, 3 * kDeg, -4 * kDeg, 6 * kDeg};
    const MotionParameters back = rigidParameters(rigidTransform(m, c), c);
    CHECK(translationError(back, m) < 1e-12);
    CHECK(rotationErrorDeg(back, m) < 1e-10);
    // The simulator's convention: a point p moves to R(p - c) + c + t, so the centre moves by t alone.
    const Vec3 moved = transformPoint(rigidTransform(m, c), c);
    CHECK(std::fabs(moved[0] - c[0] - m.transX) < 1e-12);

    const Vec3 p{40.0, 30.0, -20.0};
    for (const MotionParameters& at : {MotionParameters{}, m}) {
        const auto J = rigidPointJacobian(at, c, p);
        for (int k = 0; k < 6; ++k) {
            const double h = 1e-6;
            MotionParameters lo = at, hi = at;
            double* lop[6] = {&lo.transX, &lo.transY, &lo.transZ, &lo.rotX, &lo.rotY, &lo.rotZ};
            double* hip[6] = {&hi.transX, &hi.transY, &hi.transZ, &hi.rotX, &hi.rotY, &hi.rotZ};
            *lop[k] -= h;
            *hip[k] += h;
            const Vec3 a = transformPoint(rigidTransform(lo, c), p), b = transformPoint(rigidTransform(hi, c), p);
            for (int r = 0; r < 3; ++r) {
                INFO("parameter " << k << ", row " << r);
                CHECK(std::fabs((b[r] - a[r]) / (2 * h) - J[r][k]) < 1e-6);
            }
        }
    }
    // At zero the rotation columns are e_a × (p - c): about z, x -> y.
    const auto J0 = rigidPointJacobian({}, c, p);
    CHECK(std::fabs(J0[1][5] - (p[0] - c[0])) < 1e-12);
    CHECK(std::fabs(J0[0][5] + (p[1] - c[1])) < 1e-12);
}

TEST_CASE("registerRigid: the identity, a sub-voxel translation and a rotation, closed form", "[realign]") {
    const RealignGrid g = testGrid();
    const std::vector<uint8_t> mask = headMask(g);
    const std::vector<float> ref = movedHead(g, {});
    RealignOptions o;

    const RigidFit still = registerRigid(ref.data(), ref.data(), g, mask.data(), o);
    CHECK(translationError(still.motion, {}) < 1e-6);
    CHECK(rotationErrorDeg(still.motion, {}) < 1e-6);
    CHECK(std::fabs(still.scale - 1.0) < 1e-9);

    // What remains is trilinear interpolation's bias at the head's edge (about 3 mm wide on 3-4 mm
    // voxels): measured 0.014 mm / 0.031° for the shift, 0.021 mm / 0.046° for the rotation (the
    // identity is exact). A convention or sign error would be off by the motion itself (0.5-3 mm / °).
    // Under half a voxel on every axis (voxels 3 and 4 mm).
    const MotionParameters shift{0.7, -1.1, 0.45, 0, 0, 0};
    const std::vector<float> shifted = movedHead(g, shift);
    const RigidFit s = registerRigid(ref.data(), shifted.data(), g, mask.data(), o);
    INFO("translation error " << translationError(s.motion, shift) << " mm, rotation " << rotationErrorDeg(s.motion, shift));
    CHECK(translationError(s.motion, shift) < 0.03);
    CHECK(rotationErrorDeg(s.motion, shift) < 0.06);

    const MotionParameters turn{-0.8, 0.5, 1.2, 2.0 * kDeg, -1.5 * kDeg, 3.0 * kDeg};
    const std::vector<float> turned = movedHead(g, turn);
    const RigidFit r = registerRigid(ref.data(), turned.data(), g, mask.data(), o);
    INFO("translation error " << translationError(r.motion, turn) << " mm, rotation " << rotationErrorDeg(r.motion, turn));
    CHECK(translationError(r.motion, turn) < 0.03);
    CHECK(rotationErrorDeg(r.motion, turn) < 0.06);
}

TEST_CASE("registerRigid with cubic interpolation: the same cases, closer", "[realign]") {
    const RealignGrid g = testGrid();
    const std::vector<uint8_t> mask = headMask(g);
    const std::vector<float> ref = movedHead(g, {});
    RealignOptions o;
    o.interpolation = RealignInterpolation::Cubic;
    const RigidFit still = registerRigid(ref.data(), ref.data(), g, mask.data(), o);
    CHECK(translationError(still.motion, {}) < 1e-6);
    CHECK(rotationErrorDeg(still.motion, {}) < 1e-6);
    // Measured 0.008 mm / 0.021° (shift) and 0.005 mm / 0.020° (rotation), under trilinear's.
    for (const MotionParameters& m : {MotionParameters{0.7, -1.1, 0.45, 0, 0, 0},
                                      MotionParameters{-0.8, 0.5, 1.2, 2.0 * kDeg, -1.5 * kDeg, 3.0 * kDeg}}) {
        const std::vector<float> moved = movedHead(g, m);
        const RigidFit f = registerRigid(ref.data(), moved.data(), g, mask.data(), o);
        INFO("translation error " << translationError(f.motion, m) << " mm, rotation " << rotationErrorDeg(f.motion, m));
        CHECK(translationError(f.motion, m) < 0.015);
        CHECK(rotationErrorDeg(f.motion, m) < 0.03);
    }
}

TEST_CASE("registerRigid: bounds, non-convergence and an empty mask name the volume", "[realign]") {
    const RealignGrid g = testGrid();
    const std::vector<uint8_t> mask = headMask(g);
    const std::vector<float> ref = movedHead(g, {});
    const std::vector<float> moved = movedHead(g, {1.5, 0, 0, 0, 0, 0});
    RealignOptions tight;
    tight.maxTranslationMm = 0.5;
    CHECK_THROWS_WITH(registerRigid(ref.data(), moved.data(), g, mask.data(), tight, 7),
                      Catch::Contains("volume 7") && Catch::Contains("beyond the bound of 0.5 mm"));
    RealignOptions once;
    once.maxIterations = 1;
    once.toleranceMm = 1e-9;
    CHECK_THROWS_WITH(registerRigid(ref.data(), moved.data(), g, mask.data(), once, 3),
                      Catch::Contains("volume 3") && Catch::Contains("did not converge in 1 iterations"));
    // The bottom two slices alone (the head is cut by the grid's lowest face), the head moved 10 mm
    // down the slices, out of the grid: the fit runs away, and stops at the bound naming the volume.
    std::vector<uint8_t> bottom(mask.size(), 0);
    const size_t slice = static_cast<size_t>(g.dims[0] * g.dims[1]);
    for (size_t v = 0; v < 2 * slice; ++v) bottom[v] = mask[v];
    REQUIRE(std::count(bottom.begin(), bottom.end(), 1) > 100);
    const double down[3] = {-g.affine[0][2] / 4.0 * 10.0, -g.affine[1][2] / 4.0 * 10.0, -g.affine[2][2] / 4.0 * 10.0};
    const std::vector<float> lowered = movedHead(g, {down[0], down[1], down[2], 0, 0, 0});
    CHECK_THROWS_WITH(registerRigid(ref.data(), lowered.data(), g, bottom.data(), RealignOptions{}, 9),
                      Catch::Contains("volume 9") && Catch::Contains("beyond the bound of 20 mm / 20 degrees"));
    const std::vector<uint8_t> empty(mask.size(), 0);
    CHECK_THROWS_WITH(registerRigid(ref.data(), moved.data(), g, empty.data(), RealignOptions{}),
                      Catch::Contains("the mask is empty"));
    // A constant volume holds no contrast: singular, not NaN.
    const std::vector<float> flat(ref.size(), 100.0f);
    CHECK_THROWS_WITH(registerRigid(flat.data(), flat.data(), g, mask.data(), RealignOptions{}, 2),
                      Catch::Contains("volume 2") && Catch::Contains("singular"));
}

TEST_CASE("realignRun: too short a run, a reference outside it", "[realign]") {
    const RealignGrid g = testGrid();
    const std::vector<float> ref = movedHead(g, {});
    const VolumeReader read = [&](int64_t, float* out) { std::copy(ref.begin(), ref.end(), out); };
    CHECK_THROWS_WITH(realignRun(read, 2, g, nullptr, RealignOptions{}), Catch::Contains("the run has 2 volumes"));
    RealignOptions o;
    o.reference = RealignReference::Volume;
    o.referenceVolume = 5;
    CHECK_THROWS_WITH(realignRun(read, 4, g, nullptr, o), Catch::Contains("reference volume 5 is outside the run's 4 volumes"));
}

TEST_CASE("realignRun recovers the simulator's motion, identically at 1 and 2 threads", "[realign]") {
    SimulateOptions so;
    so.motionMm = 2.0;
    so.motionDeg = 2.0;
    const SimulatedRun run = simulateRun(so);  // over Colin27 where installed, else the analytic head
    const NiftiImage mask = functionalBrainMask(run);
    const RealignOptions o;  // the mean after a first pass to volume 0

    RealignResult one, two;
    {
        tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
        one = realignRun(run.raw, mask.bytes(), o);
    }
    {
        tbb::global_control c(tbb::global_control::max_allowed_parallelism, 2);
        two = realignRun(run.raw, mask.bytes(), o);
    }
    REQUIRE(one.motion.size() == run.motion.size());
    CHECK(std::memcmp(one.motion.data(), two.motion.data(), one.motion.size() * sizeof(MotionParameters)) == 0);
    CHECK(std::memcmp(one.framewiseDisplacement.data(), two.framewiseDisplacement.data(),
                      one.framewiseDisplacement.size() * sizeof(double)) == 0);

    // The first pass aligns to volume 0, so the mean is in its frame: there the truth is M_t·M_0⁻¹
    // (ref(p) = still(M_0⁻¹ p), volume t at M p = still(M_t⁻¹ M p)).
    RealignGrid g;
    for (int a = 0; a < 3; ++a) g.dims[a] = run.raw.header.dims[static_cast<size_t>(a)];
    g.affine = run.raw.header.bestAffine();
    const Vec3 c = realignCentre(g);
    const Mat4 M0inv = inverseAffine(rigidTransform(run.motion[0], c));
    // RMS over the three translations (mm) and the three rotations (degrees).
    auto rmsError = [&](const std::vector<MotionParameters>& estimate) {
        double sumT = 0.0, sumR = 0.0;
        for (size_t t = 0; t < run.motion.size(); ++t) {
            const MotionParameters truth = rigidParameters(multiply(rigidTransform(run.motion[t], c), M0inv), c);
            const MotionParameters& e = estimate[t];
            sumT += (e.transX - truth.transX) * (e.transX - truth.transX) + (e.transY - truth.transY) * (e.transY - truth.transY) +
                    (e.transZ - truth.transZ) * (e.transZ - truth.transZ);
            sumR += (e.rotX - truth.rotX) * (e.rotX - truth.rotX) + (e.rotY - truth.rotY) * (e.rotY - truth.rotY) +
                    (e.rotZ - truth.rotZ) * (e.rotZ - truth.rotZ);
        }
        const double n = 3.0 * static_cast<double>(run.motion.size());
        return std::array<double, 2>{std::sqrt(sumT / n), std::sqrt(sumR / n) / kDeg};
    };
    const auto rms = rmsError(one.motion);
    // The goal; measured 0.052 mm / 0.040° over Colin27, 0.085 mm / 0.049° over the analytic head
    // (nipy's Realign4d: 0.074 mm / 0.069° over Colin27).
    INFO("RMS error " << rms[0] << " mm, " << rms[1] << " degrees");
    CHECK(rms[0] < 0.1);
    CHECK(rms[1] < 0.1);
    CHECK(std::all_of(one.framewiseDisplacement.begin(), one.framewiseDisplacement.end(), [](double fd) { return std::isfinite(fd); }));

    // The robust weight is what keeps activation (and the face of the slab) from pulling the fit:
    // to volume 0, measured 0.032 mm / 0.038° with it, 0.083 mm / 0.069° without (Colin27).
    RealignOptions first;
    first.reference = RealignReference::First;
    RealignOptions plain = first;
    plain.robustScale = 0.0;
    const auto robust = rmsError(realignRun(run.raw, mask.bytes(), first).motion);
    const auto leastSquares = rmsError(realignRun(run.raw, mask.bytes(), plain).motion);
    INFO("to volume 0: robust " << robust[0] << " mm, " << robust[1] << " degrees; least squares " << leastSquares[0] << " mm, "
                                << leastSquares[1] << " degrees");
    CHECK(robust[0] < 0.8 * leastSquares[0]);
    CHECK(robust[1] < 0.8 * leastSquares[1]);
}

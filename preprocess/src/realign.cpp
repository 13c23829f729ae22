// Rigid realignment (boldcast/realign.h). The Jacobian comes from the reference, not from each
// volume: with compositional updates M <- M·ΔM(δ), d vol(M·ΔM(δ)·p)/dδ at δ = 0 is close to
// a·∇ref(p)·d(ΔM p)/dδ once vol∘M matches a·ref, so it is computed once per level and each
// iteration costs one trilinear sample per mask point (as SPM's spm_realign).
#include "boldcast/realign.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "boldcast/atomic_file.h"
#include "boldcast/error.h"
#include "boldcast/filters.h"
#include "trilinear.h"

namespace boldcast {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kParams = 7;  // trans_x .. rot_z, then the intensity scale
constexpr int64_t kMeanBlock = 16;  // volumes resampled at once for the mean (memory, not results)

using Dims = std::array<int64_t, 3>;

Mat3 rotationAbout(int axis, double radians) {
    Mat3 r{};
    for (int i = 0; i < 3; ++i) r[i][i] = 1.0;
    const double cs = std::cos(radians), sn = std::sin(radians);
    const int a = (axis + 1) % 3, b = (axis + 2) % 3;  // x: y->z, y: z->x, z: x->y
    r[a][a] = cs;
    r[a][b] = -sn;
    r[b][a] = sn;
    r[b][b] = cs;
    return r;
}

// d rotationAbout(axis, radians) / d radians.
Mat3 rotationDerivative(int axis, double radians) {
    Mat3 r{};
    const double cs = std::cos(radians), sn = std::sin(radians);
    const int a = (axis + 1) % 3, b = (axis + 2) % 3;
    r[a][a] = -sn;
    r[a][b] = -cs;
    r[b][a] = cs;
    r[b][b] = -sn;
    return r;
}

Mat3 mul3(const Mat3& x, const Mat3& y) {
    Mat3 r{};
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            for (int k = 0; k < 3; ++k) r[i][j] += x[i][k] * y[k][j];
    return r;
}

size_t voxelCount(const Dims& d) { return static_cast<size_t>(d[0] * d[1] * d[2]); }

std::array<double, 3> voxelSizes(const Mat4& a) {
    std::array<double, 3> s{};
    for (int c = 0; c < 3; ++c) s[c] = std::sqrt(a[0][c] * a[0][c] + a[1][c] * a[1][c] + a[2][c] * a[2][c]);
    return s;
}

// Keys' cubic convolution weights (a = -0.5, Catmull-Rom) for taps at -1, 0, 1, 2 from the base.
void keysWeights(double f, double w[4]) {
    const double f2 = f * f, f3 = f2 * f;
    w[0] = -0.5 * f3 + f2 - 0.5 * f;
    w[1] = 1.5 * f3 - 2.5 * f2 + 1.0;
    w[2] = -1.5 * f3 + 2.0 * f2 + 0.5 * f;
    w[3] = 0.5 * f3 - 0.5 * f2;
}

// Cubic convolution at index (x, y, z), the taps past a face repeating it; false outside [0, dim - 1].
bool sampleCubic(const float* v, const Dims& d, double x, double y, double z, double& out) {
    const double q[3] = {x, y, z};
    int64_t at[3][4];
    double w[3][4];
    for (int a = 0; a < 3; ++a) {
        const double hi = static_cast<double>(d[a] - 1);
        if (!(q[a] >= 0.0 && q[a] <= hi)) return false;
        const int64_t base = d[a] == 1 ? 0 : std::min(static_cast<int64_t>(q[a]), d[a] - 2);
        keysWeights(q[a] - static_cast<double>(base), w[a]);
        for (int k = 0; k < 4; ++k) at[a][k] = std::clamp<int64_t>(base - 1 + k, 0, d[a] - 1);
    }
    double sum = 0.0;
    for (int kz = 0; kz < 4; ++kz) {
        double plane = 0.0;
        for (int ky = 0; ky < 4; ++ky) {
            const float* row = v + d[0] * (at[1][ky] + d[1] * at[2][kz]);
            double line = 0.0;
            for (int kx = 0; kx < 4; ++kx) line += w[0][kx] * row[at[0][kx]];
            plane += w[1][ky] * line;
        }
        sum += w[2][kz] * plane;
    }
    out = sum;
    return true;
}

bool sample(RealignInterpolation interp, const float* v, const Dims& d, double x, double y, double z, double& out) {
    return interp == RealignInterpolation::Cubic ? sampleCubic(v, d, x, y, z, out) : sampleLinear(v, d, x, y, z, out);
}

void smoothCopy(const float* in, const Dims& d, const Mat4& affine, double fwhmMm, std::vector<float>& out) {
    out.assign(in, in + voxelCount(d));
    if (fwhmMm > 0.0) smoothGaussian3D(out.data(), d, fwhmToSigmaVoxels(fwhmMm, voxelSizes(affine)));
}

// One level's sample points (mask voxels on its subsampling lattice) with the reference's value
// and the rigid part of the Jacobian row.
struct Level {
    double fwhmMm = 0.0;
    std::vector<std::array<double, 3>> index;  // voxel index of each point
    std::vector<float> ref;
    std::vector<std::array<double, 6>> jacobian;
    double radiusMm = 0.0;  // the farthest point from the centre
};

Level buildLevel(const float* reference, const RealignGrid& g, const uint8_t* mask, const Vec3& centre,
                 const std::array<int64_t, 3>& step, double fwhmMm) {
    Level L;
    L.fwhmMm = fwhmMm;
    std::vector<float> r;
    smoothCopy(reference, g.dims, g.affine, fwhmMm, r);
    const Dims& d = g.dims;
    const Mat4 inv = inverseAffine(g.affine);
    for (int64_t k = 0; k < d[2]; k += step[2])
        for (int64_t j = 0; j < d[1]; j += step[1])
            for (int64_t i = 0; i < d[0]; i += step[0]) {
                const size_t v = static_cast<size_t>(i + d[0] * (j + d[1] * k));
                if (mask && !mask[v]) continue;
                // Index-space gradient by central differences (one-sided at the faces).
                const int64_t at[3] = {i, j, k};
                const int64_t stride[3] = {1, d[0], d[0] * d[1]};
                double gi[3];
                for (int a = 0; a < 3; ++a) {
                    const int64_t lo = at[a] > 0 ? -1 : 0, hi = at[a] + 1 < d[a] ? 1 : 0;
                    gi[a] = hi == lo ? 0.0
                                     : (static_cast<double>(r[v + static_cast<size_t>(hi * stride[a])]) -
                                        static_cast<double>(r[v + static_cast<size_t>(lo * stride[a])])) /
                                           static_cast<double>(hi - lo);
                }
                // World gradient: index = inv·p, so ∇_p = inv_linearᵀ·∇_index.
                Vec3 gw{};
                for (int c = 0; c < 3; ++c)
                    for (int a = 0; a < 3; ++a) gw[c] += inv[a][c] * gi[a];
                const Vec3 p = transformPoint(g.affine, {static_cast<double>(i), static_cast<double>(j), static_cast<double>(k)});
                const Vec3 q{p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]};
                // Translations: the gradient; rotations about each axis at 0: ∇·(e_a × q) = e_a·(q × ∇).
                std::array<double, 6> row{gw[0], gw[1], gw[2], q[1] * gw[2] - q[2] * gw[1], q[2] * gw[0] - q[0] * gw[2],
                                          q[0] * gw[1] - q[1] * gw[0]};
                L.index.push_back({static_cast<double>(i), static_cast<double>(j), static_cast<double>(k)});
                L.ref.push_back(r[v]);
                L.jacobian.push_back(row);
                L.radiusMm = std::max(L.radiusMm, std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2]));
            }
    return L;
}

// Solves the symmetric positive definite system a·x = b (Cholesky); false when not positive definite.
bool solveSpd(std::array<std::array<double, kParams>, kParams> a, std::array<double, kParams>& x) {
    for (int j = 0; j < kParams; ++j) {
        double s = a[j][j];
        for (int k = 0; k < j; ++k) s -= a[j][k] * a[j][k];
        if (!(s > 0.0) || !std::isfinite(s)) return false;
        a[j][j] = std::sqrt(s);
        for (int i = j + 1; i < kParams; ++i) {
            double t = a[i][j];
            for (int k = 0; k < j; ++k) t -= a[i][k] * a[j][k];
            a[i][j] = t / a[j][j];
        }
    }
    for (int i = 0; i < kParams; ++i) {
        double t = x[i];
        for (int k = 0; k < i; ++k) t -= a[i][k] * x[k];
        x[i] = t / a[i][i];
    }
    for (int i = kParams - 1; i >= 0; --i) {
        double t = x[i];
        for (int k = i + 1; k < kParams; ++k) t -= a[k][i] * x[k];
        x[i] = t / a[i][i];
    }
    return true;
}

MotionParameters scaled(const std::array<double, kParams>& d, double f) {
    return {f * d[0], f * d[1], f * d[2], f * d[3], f * d[4], f * d[5]};
}

std::string volumeName(int64_t volume) { return "realign: volume " + toString(volume); }

struct Levels {
    std::vector<Level> levels;
    Vec3 centre{};
};

Levels buildLevels(const float* reference, const RealignGrid& g, const uint8_t* mask, const RealignOptions& o) {
    Levels out;
    out.centre = realignCentre(g);
    const auto size = voxelSizes(g.affine);
    std::array<int64_t, 3> coarse{}, native{1, 1, 1};
    for (int a = 0; a < 3; ++a) coarse[a] = std::max<int64_t>(1, std::llround(o.coarseMm / size[a]));
    out.levels.push_back(buildLevel(reference, g, mask, out.centre, coarse, o.coarseFwhmMm));
    out.levels.push_back(buildLevel(reference, g, mask, out.centre, native, o.nativeFwhmMm));
    if (out.levels.back().index.empty()) throw Error("realign: the mask is empty (no voxel of the grid is in it)");
    return out;
}

void checkOptions(const RealignOptions& o) {
    auto bad = [](const char* field, double v, const char* want) {
        throw Error(std::string("realign: ") + field + " = " + toString(v) + ": " + want);
    };
    if (!(o.coarseMm > 0.0) || !std::isfinite(o.coarseMm)) bad("coarseMm", o.coarseMm, "must be finite and > 0");
    if (!(o.coarseFwhmMm >= 0.0) || !std::isfinite(o.coarseFwhmMm)) bad("coarseFwhmMm", o.coarseFwhmMm, "must be finite and >= 0");
    if (!(o.nativeFwhmMm >= 0.0) || !std::isfinite(o.nativeFwhmMm)) bad("nativeFwhmMm", o.nativeFwhmMm, "must be finite and >= 0");
    if (o.maxIterations < 1) bad("maxIterations", o.maxIterations, "must be >= 1");
    if (!(o.toleranceMm > 0.0) || !std::isfinite(o.toleranceMm)) bad("toleranceMm", o.toleranceMm, "must be finite and > 0");
    if (!(o.robustScale >= 0.0) || !std::isfinite(o.robustScale)) bad("robustScale", o.robustScale, "must be finite and >= 0");
    if (!(o.maxTranslationMm > 0.0)) bad("maxTranslationMm", o.maxTranslationMm, "must be > 0");
    if (!(o.maxRotationDegrees > 0.0)) bad("maxRotationDegrees", o.maxRotationDegrees, "must be > 0");
}

void checkGrid(const RealignGrid& g) {
    for (int a = 0; a < 3; ++a)
        if (g.dims[a] < 1)
            throw Error("realign: grid dimension " + toString(a) + " = " + toString(g.dims[a]) + ": must be >= 1");
}

RigidFit fit(const Levels& levels, const float* moving, const RealignGrid& g, const RealignOptions& o, int64_t volume) {
    const Mat4 inv = inverseAffine(g.affine);
    Mat4 M = identity4();  // world: reference point -> the volume's point
    double scale = 1.0;
    RigidFit out;
    std::vector<float> mov;
    std::vector<double> residual, absResidual;
    std::vector<uint8_t> valid;
    const double hi[3] = {static_cast<double>(g.dims[0] - 1), static_cast<double>(g.dims[1] - 1),
                          static_cast<double>(g.dims[2] - 1)};
    for (size_t li = 0; li < levels.levels.size(); ++li) {
        const Level& L = levels.levels[li];
        const bool last = li + 1 == levels.levels.size();
        smoothCopy(moving, g.dims, g.affine, L.fwhmMm, mov);
        const size_t n = L.index.size();
        residual.resize(n);
        valid.resize(n);
        bool converged = false;
        double c2 = 0.0;  // Geman–McClure scale², 0: unweighted
        for (int it = 0; it < o.maxIterations && !converged; ++it) {
            const Mat4 Q = multiply(inv, multiply(M, g.affine));  // reference index -> volume index
            size_t inside = 0;
            absResidual.clear();
            for (size_t s = 0; s < n; ++s) {
                const auto& x = L.index[s];
                const double qi = Q[0][0] * x[0] + Q[0][1] * x[1] + Q[0][2] * x[2] + Q[0][3];
                const double qj = Q[1][0] * x[0] + Q[1][1] * x[1] + Q[1][2] * x[2] + Q[1][3];
                const double qk = Q[2][0] * x[0] + Q[2][1] * x[1] + Q[2][2] * x[2] + Q[2][3];
                double v = 0.0;
                if (it == 0) {
                    valid[s] = sample(o.interpolation, mov.data(), g.dims, qi, qj, qk, v);
                    if (!valid[s]) continue;
                } else {
                    // The points are those inside at the level's first iteration; one that leaves
                    // later reads the nearest face, so the cost stays continuous and the fit settles
                    // (a point set that changes under it can cycle).
                    if (!valid[s]) continue;
                    sample(o.interpolation, mov.data(), g.dims, std::clamp(qi, 0.0, hi[0]), std::clamp(qj, 0.0, hi[1]),
                           std::clamp(qk, 0.0, hi[2]), v);
                }
                ++inside;
                residual[s] = v - scale * static_cast<double>(L.ref[s]);
                absResidual.push_back(std::fabs(residual[s]));
            }
            if (it == 0 && inside * 2 < n)
                throw Error(volumeName(volume) + ": only " + toString(inside) + " of the mask's " + toString(n) +
                            " sample points fall inside the grid after the motion (too little overlap to fit)");
            // The robust σ is set at each level's first iteration: re-estimating it every iteration
            // moves the weights under the fit, which then creeps instead of converging.
            if (it == 0) c2 = 0.0;
            if (o.robustScale > 0.0 && it == 0) {
                const size_t mid = absResidual.size() / 2;
                std::nth_element(absResidual.begin(), absResidual.begin() + static_cast<std::ptrdiff_t>(mid), absResidual.end());
                const double sigma = 1.4826 * absResidual[mid];
                c2 = (o.robustScale * sigma) * (o.robustScale * sigma);
            }
            std::array<std::array<double, kParams>, kParams> H{};
            std::array<double, kParams> b{};
            for (size_t s = 0; s < n; ++s) {
                if (!valid[s]) continue;
                const double e = residual[s];
                double w = 1.0;
                if (c2 > 0.0) {
                    const double u = 1.0 + e * e / c2;
                    w = 1.0 / (u * u);
                }
                double J[kParams];
                for (int p = 0; p < 6; ++p) J[p] = scale * L.jacobian[s][p];
                J[6] = -static_cast<double>(L.ref[s]);
                for (int p = 0; p < kParams; ++p) {
                    const double wj = w * J[p];
                    b[p] -= wj * e;
                    for (int q = 0; q <= p; ++q) H[p][q] += wj * J[q];
                }
            }
            for (int p = 0; p < kParams; ++p)
                for (int q = p + 1; q < kParams; ++q) H[p][q] = H[q][p];
            std::array<double, kParams> delta = b;
            if (!solveSpd(H, delta))
                throw Error(volumeName(volume) + ": the fit is singular at iteration " + toString(out.iterations + 1) +
                            " (the mask holds no contrast to align)");
            M = multiply(M, rigidTransform(scaled(delta, 1.0), levels.centre));
            scale += delta[6];
            ++out.iterations;
            const double rot = std::sqrt(delta[3] * delta[3] + delta[4] * delta[4] + delta[5] * delta[5]);
            out.lastStepMm = std::sqrt(delta[0] * delta[0] + delta[1] * delta[1] + delta[2] * delta[2]) + rot * L.radiusMm;
            if (!std::isfinite(out.lastStepMm) || !std::isfinite(scale))
                throw Error(volumeName(volume) + ": the fit diverged (a non-finite step) at iteration " + toString(out.iterations));
            const MotionParameters m = rigidParameters(M, levels.centre);
            const double tmax = std::max({std::fabs(m.transX), std::fabs(m.transY), std::fabs(m.transZ)});
            const double rmax = std::max({std::fabs(m.rotX), std::fabs(m.rotY), std::fabs(m.rotZ)}) * 180.0 / kPi;
            if (tmax > o.maxTranslationMm || rmax > o.maxRotationDegrees)
                throw Error(volumeName(volume) + ": the estimate reached " + toString(tmax) + " mm / " + toString(rmax) +
                            " degrees, beyond the bound of " + toString(o.maxTranslationMm) + " mm / " +
                            toString(o.maxRotationDegrees) + " degrees (diverged, or the volume is not this head)");
            converged = out.lastStepMm < o.toleranceMm;
        }
        if (last && !converged)
            throw Error(volumeName(volume) + ": did not converge in " + toString(o.maxIterations) +
                        " iterations at native resolution (the last step moved a mask point " + toString(out.lastStepMm) +
                        " mm, tolerance " + toString(o.toleranceMm) + " mm)");
    }
    out.motion = rigidParameters(M, levels.centre);
    out.scale = scale;
    return out;
}

// Runs `work(t)` for every volume in parallel; the error of the lowest failing volume is thrown,
// so the message does not depend on the schedule.
template <class Work>
void forEachVolume(int64_t first, int64_t last, const Work& work) {
    std::vector<std::string> errors(static_cast<size_t>(last - first));
    tbb::parallel_for(tbb::blocked_range<int64_t>(first, last, 1), [&](const tbb::blocked_range<int64_t>& r) {
        for (int64_t t = r.begin(); t != r.end(); ++t) {
            try {
                work(t);
            } catch (const std::exception& e) {
                errors[static_cast<size_t>(t - first)] = e.what();
            }
        }
    });
    for (const std::string& e : errors)
        if (!e.empty()) throw Error(e);
}

std::vector<RigidFit> fitAll(const VolumeReader& read, int64_t T, const RealignGrid& g, const Levels& levels,
                             const RealignOptions& o) {
    std::vector<RigidFit> fits(static_cast<size_t>(T));
    const size_t V = voxelCount(g.dims);
    forEachVolume(0, T, [&](int64_t t) {
        std::vector<float> vol(V);
        read(t, vol.data());
        fits[static_cast<size_t>(t)] = fit(levels, vol.data(), g, o, t);
    });
    return fits;
}

// The mean of the volumes resampled onto the reference by the fits (each voxel over the volumes
// whose moved position falls inside the grid), summed in volume order.
std::vector<float> resampledMean(const VolumeReader& read, int64_t T, const RealignGrid& g, const std::vector<RigidFit>& fits,
                                 const Vec3& centre, RealignInterpolation interp) {
    const size_t V = voxelCount(g.dims);
    const Dims& d = g.dims;
    std::vector<double> sum(V, 0.0);
    std::vector<uint32_t> count(V, 0);
    const Mat4 inv = inverseAffine(g.affine);
    for (int64_t first = 0; first < T; first += kMeanBlock) {
        const int64_t last = std::min(T, first + kMeanBlock);
        std::vector<std::vector<float>> block(static_cast<size_t>(last - first));
        forEachVolume(first, last, [&](int64_t t) {
            std::vector<float> vol(V);
            read(t, vol.data());
            const Mat4 Q = multiply(inv, multiply(rigidTransform(fits[static_cast<size_t>(t)].motion, centre), g.affine));
            std::vector<float>& out = block[static_cast<size_t>(t - first)];
            out.assign(V, std::nanf(""));
            for (int64_t k = 0; k < d[2]; ++k)
                for (int64_t j = 0; j < d[1]; ++j)
                    for (int64_t i = 0; i < d[0]; ++i) {
                        const double x = static_cast<double>(i), y = static_cast<double>(j), z = static_cast<double>(k);
                        double v;
                        if (sample(interp, vol.data(), d, Q[0][0] * x + Q[0][1] * y + Q[0][2] * z + Q[0][3],
                                   Q[1][0] * x + Q[1][1] * y + Q[1][2] * z + Q[1][3],
                                   Q[2][0] * x + Q[2][1] * y + Q[2][2] * z + Q[2][3], v))
                            out[static_cast<size_t>(i + d[0] * (j + d[1] * k))] = static_cast<float>(v);
                    }
        });
        tbb::parallel_for(tbb::blocked_range<size_t>(0, V), [&](const tbb::blocked_range<size_t>& r) {
            for (size_t v = r.begin(); v != r.end(); ++v)
                for (const std::vector<float>& b : block)
                    if (!std::isnan(b[v])) {
                        sum[v] += b[v];
                        ++count[v];
                    }
        });
    }
    std::vector<float> mean(V, 0.0f);
    for (size_t v = 0; v < V; ++v)
        if (count[v] > 0) mean[v] = static_cast<float>(sum[v] / count[v]);
    return mean;
}

}  // namespace

Mat4 rigidTransform(const MotionParameters& m, const Vec3& c) {
    const Mat3 R = mul3(rotationAbout(2, m.rotZ), mul3(rotationAbout(1, m.rotY), rotationAbout(0, m.rotX)));
    Mat4 out = identity4();
    const double t[3] = {m.transX, m.transY, m.transZ};
    for (int r = 0; r < 3; ++r) {
        double off = c[r] + t[r];
        for (int k = 0; k < 3; ++k) {
            out[r][k] = R[r][k];
            off -= R[r][k] * c[k];
        }
        out[r][3] = off;
    }
    return out;
}

MotionParameters rigidParameters(const Mat4& a, const Vec3& c) {
    MotionParameters m;
    m.rotY = std::asin(std::clamp(-a[2][0], -1.0, 1.0));
    m.rotX = std::atan2(a[2][1], a[2][2]);
    m.rotZ = std::atan2(a[1][0], a[0][0]);
    const Vec3 moved = transformPoint(a, c);  // R(c - c) + c + t
    m.transX = moved[0] - c[0];
    m.transY = moved[1] - c[1];
    m.transZ = moved[2] - c[2];
    return m;
}

std::array<std::array<double, 6>, 3> rigidPointJacobian(const MotionParameters& m, const Vec3& c, const Vec3& p) {
    const Mat3 rx = rotationAbout(0, m.rotX), ry = rotationAbout(1, m.rotY), rz = rotationAbout(2, m.rotZ);
    const Mat3 d[3] = {mul3(rz, mul3(ry, rotationDerivative(0, m.rotX))), mul3(rz, mul3(rotationDerivative(1, m.rotY), rx)),
                       mul3(rotationDerivative(2, m.rotZ), mul3(ry, rx))};
    const double q[3] = {p[0] - c[0], p[1] - c[1], p[2] - c[2]};
    std::array<std::array<double, 6>, 3> J{};
    for (int r = 0; r < 3; ++r) {
        J[r][r] = 1.0;
        for (int a = 0; a < 3; ++a)
            for (int k = 0; k < 3; ++k) J[r][3 + a] += d[a][r][k] * q[k];
    }
    return J;
}

Vec3 realignCentre(const RealignGrid& g) {
    return transformPoint(g.affine, {0.5 * static_cast<double>(g.dims[0] - 1), 0.5 * static_cast<double>(g.dims[1] - 1),
                                     0.5 * static_cast<double>(g.dims[2] - 1)});
}

RigidFit registerRigid(const float* reference, const float* moving, const RealignGrid& grid, const uint8_t* mask,
                       const RealignOptions& options, int64_t volume) {
    if (!reference || !moving) throw Error("registerRigid: a volume is null");
    checkGrid(grid);
    checkOptions(options);
    const Levels levels = buildLevels(reference, grid, mask, options);
    return fit(levels, moving, grid, options, volume);
}

void resampleRigid(const float* volume, const RealignGrid& g, const MotionParameters& motion, RealignInterpolation interp,
                   float* out, uint8_t* outside) {
    checkGrid(g);
    const Dims& d = g.dims;
    const Mat4 Q = multiply(inverseAffine(g.affine), multiply(rigidTransform(motion, realignCentre(g)), g.affine));
    const auto held = [](double x, int64_t n, bool& past) {
        const double hi = static_cast<double>(n - 1);
        if (x < -0.5 || x > hi + 0.5) past = true;
        return std::clamp(x, 0.0, hi);
    };
    for (int64_t k = 0; k < d[2]; ++k)
        for (int64_t j = 0; j < d[1]; ++j)
            for (int64_t i = 0; i < d[0]; ++i) {
                const double x = static_cast<double>(i), y = static_cast<double>(j), z = static_cast<double>(k);
                bool past = false;
                const double sx = held(Q[0][0] * x + Q[0][1] * y + Q[0][2] * z + Q[0][3], d[0], past);
                const double sy = held(Q[1][0] * x + Q[1][1] * y + Q[1][2] * z + Q[1][3], d[1], past);
                const double sz = held(Q[2][0] * x + Q[2][1] * y + Q[2][2] * z + Q[2][3], d[2], past);
                double v = 0.0;
                sample(interp, volume, d, sx, sy, sz, v);
                const size_t n = static_cast<size_t>(i + d[0] * (j + d[1] * k));
                out[n] = static_cast<float>(v);
                if (past && outside) outside[n] = 1;
            }
}

MotionRegressors motionRegressors(const std::vector<MotionParameters>& motion, int count) {
    if (count != 6 && count != 24) throw Error("motion regressors: " + toString(count) + " columns; expected 6 or 24");
    const size_t T = motion.size();
    MotionRegressors out;
    std::vector<std::vector<double>> base(6, std::vector<double>(T));
    for (size_t t = 0; t < T; ++t) {
        const std::array<double, 6> v = motionValues(motion[t]);
        for (size_t p = 0; p < 6; ++p) base[p][t] = v[p];
    }
    for (int p = 0; p < 6; ++p) {
        out.names.emplace_back(kMotionParameterNames[static_cast<size_t>(p)]);
        out.columns.push_back(base[static_cast<size_t>(p)]);
    }
    if (count == 6) return out;
    for (int p = 0; p < 6; ++p) {
        const std::vector<double>& x = base[static_cast<size_t>(p)];
        std::vector<double> d(T, 0.0), x2(T), d2(T);
        for (size_t t = 1; t < T; ++t) d[t] = x[t] - x[t - 1];
        for (size_t t = 0; t < T; ++t) {
            x2[t] = x[t] * x[t];
            d2[t] = d[t] * d[t];
        }
        const std::string n = kMotionParameterNames[static_cast<size_t>(p)];
        out.names.insert(out.names.end(), {n + "_derivative1", n + "_power2", n + "_derivative1_power2"});
        out.columns.push_back(std::move(d));
        out.columns.push_back(std::move(x2));
        out.columns.push_back(std::move(d2));
    }
    return out;
}

void writeMotionTsv(const std::string& path, const std::vector<MotionParameters>& motion, const std::vector<double>& fd,
                    size_t skipped) {
    if (fd.size() != motion.size())
        throw Error(path + ": " + toString(fd.size()) + " framewise displacements for " + toString(motion.size()) + " volumes");
    std::string text = "trans_x\ttrans_y\ttrans_z\trot_x\trot_y\trot_z\tframewise_displacement\n";
    for (size_t t = 0; t < skipped; ++t) text += "n/a\tn/a\tn/a\tn/a\tn/a\tn/a\tn/a\n";
    char line[320];
    for (size_t t = 0; t < motion.size(); ++t) {
        const MotionParameters& m = motion[t];
        // %.9g: a round trip of the mm to a nanometre and the radians to 1e-9.
        const int n = std::snprintf(line, sizeof line, "%.9g\t%.9g\t%.9g\t%.9g\t%.9g\t%.9g\t", m.transX, m.transY, m.transZ,
                                    m.rotX, m.rotY, m.rotZ);
        text.append(line, static_cast<size_t>(n));
        if (t == 0) text += "n/a\n";
        else {
            const int k = std::snprintf(line, sizeof line, "%.9g\n", fd[t]);
            text.append(line, static_cast<size_t>(k));
        }
    }
    AtomicFile::writeWhole(path, text);
}

std::vector<double> powerFramewiseDisplacement(const std::vector<MotionParameters>& m) {
    std::vector<double> fd(m.size(), 0.0);
    for (size_t t = 1; t < m.size(); ++t) {
        const MotionParameters &a = m[t - 1], &b = m[t];
        fd[t] = std::fabs(b.transX - a.transX) + std::fabs(b.transY - a.transY) + std::fabs(b.transZ - a.transZ) +
                50.0 * (std::fabs(b.rotX - a.rotX) + std::fabs(b.rotY - a.rotY) + std::fabs(b.rotZ - a.rotZ));
    }
    return fd;
}

RealignResult realignRun(const VolumeReader& read, int64_t T, const RealignGrid& g, const uint8_t* mask,
                         const RealignOptions& o) {
    checkGrid(g);
    checkOptions(o);
    if (T < 3) throw Error("realign: the run has " + toString(T) + " volumes; realignment needs at least 3");
    const bool byIndex = o.reference != RealignReference::First;
    const int64_t refIndex = byIndex ? o.referenceVolume : 0;
    if (refIndex < 0 || refIndex >= T)
        throw Error("realign: reference volume " + toString(refIndex) + " is outside the run's " + toString(T) + " volumes");
    RealignResult out;
    out.reference.resize(voxelCount(g.dims));
    read(refIndex, out.reference.data());
    Levels levels = buildLevels(out.reference.data(), g, mask, o);
    if (o.reference == RealignReference::Mean) {
        // The first pass only places the volumes for the mean, which the coarse level does to a
        // fraction of a voxel (the mean's blur from that is far below the smoothing the levels
        // apply); the native level's work is spent once, on the pass that counts.
        Levels coarse = levels;
        coarse.levels.resize(1);
        out.fits = fitAll(read, T, g, coarse, o);
    } else {
        out.fits = fitAll(read, T, g, levels, o);
    }
    if (o.reference == RealignReference::Mean) {
        out.reference = resampledMean(read, T, g, out.fits, levels.centre, o.interpolation);
        levels = buildLevels(out.reference.data(), g, mask, o);
        out.fits = fitAll(read, T, g, levels, o);
    }
    for (const RigidFit& f : out.fits) out.motion.push_back(f.motion);
    out.framewiseDisplacement = powerFramewiseDisplacement(out.motion);
    return out;
}

RealignResult realignRun(const NiftiImage& run, const uint8_t* mask, const RealignOptions& options) {
    const NiftiHeader& h = run.header;
    RealignGrid g;
    for (int a = 0; a < 3; ++a) g.dims[a] = h.dims[static_cast<size_t>(a)];
    g.affine = h.bestAffine();
    const uint64_t V = h.voxelsPerVolume();
    return realignRun([&](int64_t t, float* out) { run.valuesToFloat(out, static_cast<uint64_t>(t) * V, V); }, h.timepoints(), g,
                      mask, options);
}

}  // namespace boldcast

// Rigid coregistration by normalized mutual information (boldcast/coregister.h).
// The joint histogram: each mask point's functional value in one bin (the functional does not
// move), the structural's trilinear sample spread over four bins by a cubic B-spline (Parzen
// window), so the cost is continuous in the parameters and smooth between the structural's
// voxels, which Powell's line searches need. A point whose sample falls outside the structural
// counts as its lowest bin (the background), so the point set never changes under the search.
#include "boldcast/coregister.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "boldcast/error.h"
#include "boldcast/filters.h"
#include "boldcast/realign.h"

namespace boldcast {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kRefined = 2;  // the best coarse starts refined at the native level
constexpr double kRounding = 1e-12;  // an NMI no more than this above the headers' is no better (rounding)

using Dims = std::array<int64_t, 3>;
using Params = std::array<double, 6>;  // trans_x..z mm, then rot_x..z times the mask's radius (mm at its edge)

std::array<double, 3> voxelSizes(const Mat4& a) {
    std::array<double, 3> s{};
    for (int c = 0; c < 3; ++c) s[c] = std::sqrt(a[0][c] * a[0][c] + a[1][c] * a[1][c] + a[2][c] * a[2][c]);
    return s;
}

// The q-quantile (nearest rank) of values, over every k-th of them when there are more than
// about 2^20 (a robust range needs no more, and a 1 mm structural has 7 million).
float quantile(const std::vector<float>& all, double q) {
    const size_t stride = std::max<size_t>(1, all.size() >> 20);
    std::vector<float> values;
    values.reserve(all.size() / stride + 1);
    for (size_t i = 0; i < all.size(); i += stride) values.push_back(all[i]);
    const size_t at = std::min(values.size() - 1, static_cast<size_t>(q * static_cast<double>(values.size() - 1) + 0.5));
    std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(at), values.end());
    return values[at];
}

// Intensity -> continuous bin coordinate in [0, bins - 1] between the robust range [lo, hi].
struct Binning {
    double lo = 0.0, scale = 1.0, top = 0.0;
    Binning(double low, double high, int bins) : lo(low), top(bins - 1) {
        scale = high > low ? static_cast<double>(bins - 1) / (high - low) : 0.0;
    }
    double operator()(double v) const { return std::clamp((v - lo) * scale, 0.0, top); }
};

// Entropies of a bins x bins joint histogram (joint[a * bins + b]): (H(A) + H(B)) / H(A, B);
// 1 when H(A, B) is 0 (both images constant), which no alignment can improve.
double nmiOfHistogram(const std::vector<double>& joint, int bins) {
    double total = 0.0;
    for (double v : joint) total += v;
    if (!(total > 0.0)) return 1.0;
    std::vector<double> pa(static_cast<size_t>(bins), 0.0), pb(static_cast<size_t>(bins), 0.0);
    double hab = 0.0;
    for (int a = 0; a < bins; ++a)
        for (int b = 0; b < bins; ++b) {
            const double p = joint[static_cast<size_t>(a * bins + b)] / total;
            pa[static_cast<size_t>(a)] += p;
            pb[static_cast<size_t>(b)] += p;
            if (p > 0.0) hab -= p * std::log(p);
        }
    double ha = 0.0, hb = 0.0;
    for (int k = 0; k < bins; ++k) {
        if (pa[static_cast<size_t>(k)] > 0.0) ha -= pa[static_cast<size_t>(k)] * std::log(pa[static_cast<size_t>(k)]);
        if (pb[static_cast<size_t>(k)] > 0.0) hb -= pb[static_cast<size_t>(k)] * std::log(pb[static_cast<size_t>(k)]);
    }
    return hab > 0.0 ? (ha + hb) / hab : 1.0;
}

// Trilinear sample at index (x, y, z) of a volume; false beyond the outer voxel centres.
bool sampleLinear(const float* v, const Dims& d, double x, double y, double z, double& out) {
    const double q[3] = {x, y, z};
    int64_t base[3];
    double f[3];
    for (int a = 0; a < 3; ++a) {
        if (!(q[a] >= 0.0 && q[a] <= static_cast<double>(d[a] - 1))) return false;
        base[a] = d[a] == 1 ? 0 : std::min(static_cast<int64_t>(q[a]), d[a] - 2);
        f[a] = d[a] == 1 ? 0.0 : q[a] - static_cast<double>(base[a]);
    }
    const int64_t si = d[0] > 1 ? 1 : 0, sj = d[1] > 1 ? d[0] : 0, sk = d[2] > 1 ? d[0] * d[1] : 0;
    const float* p = v + base[0] + d[0] * (base[1] + d[1] * base[2]);
    const double c00 = p[0] + f[0] * (p[si] - p[0]);
    const double c10 = p[sj] + f[0] * (p[sj + si] - p[sj]);
    const double c01 = p[sk] + f[0] * (p[sk + si] - p[sk]);
    const double c11 = p[sk + sj] + f[0] * (p[sk + sj + si] - p[sk + sj]);
    const double c0 = c00 + f[1] * (c10 - c00), c1 = c01 + f[1] * (c11 - c01);
    out = c0 + f[2] * (c1 - c0);
    return true;
}

// One level: the structural (block-averaged to the level's scale, smoothed) and the functional's
// mask points on the level's lattice.
struct Level {
    std::vector<float> structural;
    Dims structDims{};
    Mat4 structInverse = identity4();  // structural world -> the level's structural index
    std::vector<std::array<double, 3>> index;  // functional voxel index of each point
    std::vector<int> funcBin;                  // each point's functional bin
};

struct Problem {
    int bins = 32;
    Dims structDims{};
    Mat4 funcAffine = identity4();
    Mat4 structInverse = identity4();  // structural world -> index
    Vec3 centre{};
    double radiusMm = 1.0;  // the farthest mask point from the centre
    Binning structBinning{0.0, 1.0, 2};
};

MotionParameters toMotion(const Params& x, double radius) {
    return {x[0], x[1], x[2], x[3] / radius, x[4] / radius, x[5] / radius};
}

// The NMI of one level at the parameters; serial, so that starts can run in parallel.
double levelNmi(const Problem& P, const Level& L, const Params& x, std::vector<double>& joint) {
    const int bins = P.bins;
    joint.assign(static_cast<size_t>(bins * bins), 0.0);
    const Mat4 Q = multiply(L.structInverse, multiply(rigidTransform(toMotion(x, P.radiusMm), P.centre), P.funcAffine));
    const float* s = L.structural.data();
    for (size_t n = 0; n < L.index.size(); ++n) {
        const auto& p = L.index[n];
        double v;
        double u = 0.0;  // outside the structural: its lowest bin
        if (sampleLinear(s, L.structDims, Q[0][0] * p[0] + Q[0][1] * p[1] + Q[0][2] * p[2] + Q[0][3],
                         Q[1][0] * p[0] + Q[1][1] * p[1] + Q[1][2] * p[2] + Q[1][3],
                         Q[2][0] * p[0] + Q[2][1] * p[1] + Q[2][2] * p[2] + Q[2][3], v))
            u = P.structBinning(v);
        // Cubic B-spline weights of the taps floor(u) - 1 .. floor(u) + 2; taps past an end fold onto it.
        const double fl = std::floor(u), f = u - fl;
        const double w[4] = {(1 - f) * (1 - f) * (1 - f) / 6.0, (3 * f * f * f - 6 * f * f + 4) / 6.0,
                             (-3 * f * f * f + 3 * f * f + 3 * f + 1) / 6.0, f * f * f / 6.0};
        double* row = joint.data() + static_cast<size_t>(L.funcBin[n] * bins);
        const int b0 = static_cast<int>(fl) - 1;
        for (int k = 0; k < 4; ++k) row[std::clamp(b0 + k, 0, bins - 1)] += w[k];
    }
    return nmiOfHistogram(joint, bins);
}

// The cost Powell minimises, -NMI, counting evaluations.
struct Cost {
    const Problem& P;
    const Level& L;
    int evaluations = 0;
    std::vector<double> joint;
    double operator()(const Params& x) {
        ++evaluations;
        return -levelNmi(P, L, x, joint);
    }
};

Params along(const Params& x, const Params& d, double a) {
    Params y;
    for (int i = 0; i < 6; ++i) y[i] = x[i] + a * d[i];
    return y;
}

double norm(const Params& d) {
    double s = 0.0;
    for (double v : d) s += v * v;
    return std::sqrt(s);
}

// Minimises cost along d from x (Numerical Recipes' mnbrak and Brent), to within tol mm of
// movement; x and fx become the minimum found.
void lineMinimise(Cost& cost, Params& x, double& fx, const Params& d, double stepMm, double tolMm) {
    const double dn = norm(d);
    if (!(dn > 0.0)) return;
    auto g = [&](double a) { return cost(along(x, d, a)); };
    constexpr double kGold = 1.618033988749895, kLimit = 20.0, kTiny = 1e-20;
    double a = 0.0, b = stepMm / dn, fa = fx, fb = g(b);
    if (fb > fa) {
        std::swap(a, b);
        std::swap(fa, fb);
    }
    double c = b + kGold * (b - a), fc = g(c);
    const double reach = 4.0 * stepMm / dn * kLimit;  // no bracket wider than this
    while (fb > fc && std::fabs(c) < reach) {
        const double r = (b - a) * (fb - fc), q = (b - c) * (fb - fa);
        const double denom = 2.0 * std::copysign(std::max(std::fabs(q - r), kTiny), q - r);
        double u = b - ((b - c) * q - (b - a) * r) / denom, fu;
        const double ulim = b + kLimit * (c - b);
        if ((b - u) * (u - c) > 0.0) {
            fu = g(u);
            if (fu < fc) {
                a = b, fa = fb, b = u, fb = fu;
                break;
            }
            if (fu > fb) {
                c = u, fc = fu;
                break;
            }
            u = c + kGold * (c - b);
            fu = g(u);
        } else if ((c - u) * (u - ulim) > 0.0) {
            fu = g(u);
            if (fu < fc) {
                b = c, c = u, u = c + kGold * (c - b);
                fb = fc, fc = fu, fu = g(u);
            }
        } else {
            u = c + kGold * (c - b);
            fu = g(u);
        }
        a = b, b = c, c = u;
        fa = fb, fb = fc, fc = fu;
    }
    // Brent on the bracket (a, b, c), fb the least of the three unless the reach stopped it.
    constexpr double kCGold = 0.3819660112501051;
    double lo = std::min(a, c), hi = std::max(a, c);
    double xb = b, w = b, v = b, fxb = fb, fw = fb, fv = fb;
    if (fc < fxb) xb = w = v = c, fxb = fw = fv = fc;
    double e = 0.0, step = 0.0;
    const double tol = 0.5 * tolMm / dn;
    for (int it = 0; it < 60; ++it) {
        const double mid = 0.5 * (lo + hi), tol2 = 2.0 * tol;
        if (std::fabs(xb - mid) <= tol2 - 0.5 * (hi - lo)) break;
        bool golden = true;
        if (std::fabs(e) > tol) {
            const double r = (xb - w) * (fxb - fv);
            double q = (xb - v) * (fxb - fw), p = (xb - v) * q - (xb - w) * r;
            q = 2.0 * (q - r);
            if (q > 0.0) p = -p;
            q = std::fabs(q);
            const double eOld = e;
            e = step;
            if (!(std::fabs(p) >= std::fabs(0.5 * q * eOld) || p <= q * (lo - xb) || p >= q * (hi - xb))) {
                step = p / q;
                const double u = xb + step;
                if (u - lo < tol2 || hi - u < tol2) step = std::copysign(tol, mid - xb);
                golden = false;
            }
        }
        if (golden) {
            e = xb >= mid ? lo - xb : hi - xb;
            step = kCGold * e;
        }
        const double u = std::fabs(step) >= tol ? xb + step : xb + std::copysign(tol, step);
        const double fu = g(u);
        if (fu <= fxb) {
            (u >= xb ? lo : hi) = xb;
            v = w, fv = fw, w = xb, fw = fxb, xb = u, fxb = fu;
        } else {
            (u < xb ? lo : hi) = u;
            if (fu <= fw || w == xb) {
                v = w, fv = fw, w = u, fw = fu;
            } else if (fu <= fv || v == xb || v == w) {
                v = u, fv = fu;
            }
        }
    }
    if (fxb < fx) {
        x = along(x, d, xb);
        fx = fxb;
    }
}

struct Search {
    Params x{};
    double cost = 0.0;
    bool converged = false;
};

// Powell's direction-set method from x: stops when an iteration moves no mask point more than
// tolMm (translation plus rotation at the mask's radius) or after maxEvaluations.
Search powell(Cost& cost, Params x, double stepMm, double tolMm, int maxEvaluations) {
    std::array<Params, 6> dirs{};
    for (int i = 0; i < 6; ++i) dirs[static_cast<size_t>(i)][static_cast<size_t>(i)] = 1.0;
    Search s;
    s.cost = cost(x);
    const int first = cost.evaluations;
    while (cost.evaluations - first < maxEvaluations) {
        const Params x0 = x;
        const double f0 = s.cost;
        double drop = 0.0;
        int biggest = 0;
        for (int i = 0; i < 6; ++i) {
            const double before = s.cost;
            lineMinimise(cost, x, s.cost, dirs[static_cast<size_t>(i)], stepMm, tolMm);
            if (before - s.cost > drop) drop = before - s.cost, biggest = i;
        }
        Params moved;
        for (int i = 0; i < 6; ++i) moved[static_cast<size_t>(i)] = x[static_cast<size_t>(i)] - x0[static_cast<size_t>(i)];
        const double tMove = std::sqrt(moved[0] * moved[0] + moved[1] * moved[1] + moved[2] * moved[2]);
        const double rMove = std::sqrt(moved[3] * moved[3] + moved[4] * moved[4] + moved[5] * moved[5]);
        if (tMove + rMove < tolMm) {
            s.converged = true;
            break;
        }
        // Replace the direction of the largest drop by the iteration's net move when that helps.
        const Params extrapolated = along(x, moved, 1.0);
        const double fe = cost(extrapolated);
        if (fe < f0) {
            const double t = 2.0 * (f0 - 2.0 * s.cost + fe) * (f0 - s.cost - drop) * (f0 - s.cost - drop) - drop * (f0 - fe) * (f0 - fe);
            if (t < 0.0) {
                lineMinimise(cost, x, s.cost, moved, stepMm, tolMm);
                dirs[static_cast<size_t>(biggest)] = dirs[5];
                dirs[5] = moved;
            }
        }
    }
    s.x = x;
    return s;
}

std::string name(const std::string& what) { return "coregister " + what; }

void checkOptions(const CoregisterOptions& o, const std::string& what) {
    auto bad = [&](const char* field, double v, const char* want) {
        throw Error(name(what) + ": " + field + " = " + toString(v) + ": " + want);
    };
    if (o.bins < 4 || o.bins > 256) bad("bins", o.bins, "must be 4 to 256");
    if (!(o.coarseMm > 0.0) || !std::isfinite(o.coarseMm)) bad("coarseMm", o.coarseMm, "must be finite and > 0");
    if (!(o.coarseFwhmMm >= 0.0) || !std::isfinite(o.coarseFwhmMm)) bad("coarseFwhmMm", o.coarseFwhmMm, "must be finite and >= 0");
    if (!(o.nativeFwhmMm >= 0.0) || !std::isfinite(o.nativeFwhmMm)) bad("nativeFwhmMm", o.nativeFwhmMm, "must be finite and >= 0");
    if (!(o.toleranceMm > 0.0) || !std::isfinite(o.toleranceMm)) bad("toleranceMm", o.toleranceMm, "must be finite and > 0");
    if (o.maxEvaluations < 1) bad("maxEvaluations", o.maxEvaluations, "must be >= 1");
    if (!(o.maxTranslationMm > 0.0)) bad("maxTranslationMm", o.maxTranslationMm, "must be > 0");
    if (!(o.maxRotationDegrees > 0.0)) bad("maxRotationDegrees", o.maxRotationDegrees, "must be > 0");
    if (o.startRotationsDegrees.empty()) throw Error(name(what) + ": startRotationsDegrees is empty (at least one start is needed)");
    for (const auto& r : o.startRotationsDegrees)
        for (double v : r)
            if (!std::isfinite(v)) bad("startRotationsDegrees", v, "must be finite");
}

void checkVolume(const FloatVolume& v, const char* which, const std::string& what) {
    for (int a = 0; a < 3; ++a)
        if (v.grid.dims[a] < 1)
            throw Error(name(what) + ": the " + which + "'s dimension " + toString(a) + " = " + toString(v.grid.dims[a]) +
                        ": must be >= 1");
    if (v.voxels.size() != v.grid.voxelCount())
        throw Error(name(what) + ": the " + which + " holds " + toString(v.voxels.size()) + " values for a grid of " +
                    toString(v.grid.voxelCount()) + " voxels");
}

std::vector<float> smoothed(const FloatVolume& v, double fwhmMm) {
    std::vector<float> out = v.voxels;
    if (fwhmMm > 0.0) smoothGaussian3D(out.data(), v.grid.dims, fwhmToSigmaVoxels(fwhmMm, voxelSizes(v.grid.indexToWorld)));
    return out;
}

// The mean of each block of f[0] x f[1] x f[2] voxels, f the most voxels of an axis that fit in
// spacingMm (at least 1), on the grid of the blocks' centres (a partial block at the far faces
// is left out). A level smoothed to several mm loses nothing by it, and its samples then come
// from a volume a few MB in size instead of the 1 mm structural's 28.
FloatVolume blockMean(const FloatVolume& v, double spacingMm) {
    const auto size = voxelSizes(v.grid.indexToWorld);
    std::array<int64_t, 3> f{};
    Dims d{};
    for (int a = 0; a < 3; ++a) {
        f[a] = std::max<int64_t>(1, static_cast<int64_t>(std::floor(spacingMm / size[a] + 1e-9)));
        d[a] = std::max<int64_t>(1, v.grid.dims[a] / f[a]);
        if (d[a] * f[a] > v.grid.dims[a]) f[a] = 1, d[a] = v.grid.dims[a];
    }
    if (f[0] == 1 && f[1] == 1 && f[2] == 1) return v;
    Mat4 toFine = identity4();  // block index -> fine index of the block's centre
    for (int a = 0; a < 3; ++a) {
        toFine[a][a] = static_cast<double>(f[a]);
        toFine[a][3] = 0.5 * static_cast<double>(f[a] - 1);
    }
    FloatVolume out(Grid{d, multiply(v.grid.indexToWorld, toFine)});
    const double inv = 1.0 / static_cast<double>(f[0] * f[1] * f[2]);
    tbb::parallel_for(tbb::blocked_range<int64_t>(0, d[2]), [&](const tbb::blocked_range<int64_t>& range) {
        for (int64_t k = range.begin(); k != range.end(); ++k)
            for (int64_t j = 0; j < d[1]; ++j)
                for (int64_t i = 0; i < d[0]; ++i) {
                    double sum = 0.0;
                    for (int64_t c = 0; c < f[2]; ++c)
                        for (int64_t b = 0; b < f[1]; ++b)
                            for (int64_t a = 0; a < f[0]; ++a) sum += v.at(i * f[0] + a, j * f[1] + b, k * f[2] + c);
                    out.at(i, j, k) = static_cast<float>(sum * inv);
                }
    });
    return out;
}

// The level's points: mask voxels every `step` voxels along each axis, binned from the
// (smoothed) functional between the robust range of the unsmoothed mask values; the structural
// block-averaged to about half the level's FWHM, then smoothed to it.
Level buildLevel(const FloatVolume& func, const std::vector<uint8_t>& mask, const FloatVolume& structural, const Problem& P,
                 const Binning& funcBinning, const std::array<int64_t, 3>& step, double fwhmMm) {
    Level L;
    const FloatVolume coarser = blockMean(structural, 0.5 * fwhmMm);
    L.structural = smoothed(coarser, fwhmMm);
    L.structDims = coarser.grid.dims;
    L.structInverse = inverseAffine(coarser.grid.indexToWorld);
    const std::vector<float> f = smoothed(func, fwhmMm);
    const Dims& d = func.grid.dims;
    for (int64_t k = 0; k < d[2]; k += step[2])
        for (int64_t j = 0; j < d[1]; j += step[1])
            for (int64_t i = 0; i < d[0]; i += step[0]) {
                const size_t v = func.grid.index(i, j, k);
                if (!mask.empty() && !mask[v]) continue;
                L.index.push_back({static_cast<double>(i), static_cast<double>(j), static_cast<double>(k)});
                L.funcBin.push_back(std::min(P.bins - 1, static_cast<int>(funcBinning(f[v]) + 0.5)));
            }
    return L;
}

// Centre of mass (world mm) of the voxels above `floor` (in the mask), each weighted by its excess over it;
// the grid's centre when none is.
Vec3 centreOfMass(const FloatVolume& v, const std::vector<uint8_t>& mask, double floor) {
    double sum = 0.0, c[3] = {0, 0, 0};
    const Dims& d = v.grid.dims;
    for (int64_t k = 0; k < d[2]; ++k)
        for (int64_t j = 0; j < d[1]; ++j)
            for (int64_t i = 0; i < d[0]; ++i) {
                const size_t at = v.grid.index(i, j, k);
                if (!mask.empty() && !mask[at]) continue;
                const double w = static_cast<double>(v.voxels[at]) - floor;
                if (!(w > 0.0)) continue;
                sum += w;
                c[0] += w * static_cast<double>(i), c[1] += w * static_cast<double>(j), c[2] += w * static_cast<double>(k);
            }
    if (!(sum > 0.0)) return realignCentre(RealignGrid{d, v.grid.indexToWorld});
    return transformPoint(v.grid.indexToWorld, {c[0] / sum, c[1] / sum, c[2] / sum});
}

double degrees(double radians) { return radians * 180.0 / kPi; }

}  // namespace

double normalizedMutualInformation(const float* a, const float* b, size_t n, int bins) {
    if (bins < 2) throw Error("normalizedMutualInformation: bins = " + toString(bins) + ": must be >= 2");
    if (n == 0) throw Error("normalizedMutualInformation: no values");
    if (!a || !b) throw Error("normalizedMutualInformation: a series is null");
    auto range = [&](const float* x) {
        const auto mm = std::minmax_element(x, x + n);
        return Binning(*mm.first, *mm.second, bins);
    };
    const Binning ba = range(a), bb = range(b);
    std::vector<double> joint(static_cast<size_t>(bins * bins), 0.0);
    for (size_t i = 0; i < n; ++i) {
        const int ia = std::min(bins - 1, static_cast<int>(ba(a[i])));
        const int ib = std::min(bins - 1, static_cast<int>(bb(b[i])));
        joint[static_cast<size_t>(ia * bins + ib)] += 1.0;
    }
    return nmiOfHistogram(joint, bins);
}

CoregisterResult coregisterRigid(const FloatVolume& functionalMean, const std::vector<uint8_t>& mask,
                                 const FloatVolume& structural, const CoregisterOptions& o, const std::string& what) {
    checkOptions(o, what);
    checkVolume(functionalMean, "functional mean", what);
    checkVolume(structural, "structural", what);
    const Grid& fg = functionalMean.grid;
    if (!mask.empty() && mask.size() != fg.voxelCount())
        throw Error(name(what) + ": the mask holds " + toString(mask.size()) + " voxels, the functional grid " +
                    toString(fg.voxelCount()));
    for (float v : functionalMean.voxels)
        if (!std::isfinite(v)) throw Error(name(what) + ": the functional mean holds a non-finite value (" + toString(v) + ")");
    for (float v : structural.voxels)
        if (!std::isfinite(v)) throw Error(name(what) + ": the structural holds a non-finite value (" + toString(v) + ")");

    Problem P;
    P.bins = o.bins;
    P.structDims = structural.grid.dims;
    P.funcAffine = fg.indexToWorld;
    P.structInverse = inverseAffine(structural.grid.indexToWorld);
    P.centre = realignCentre(RealignGrid{fg.dims, fg.indexToWorld});

    // The mask's values, its radius, and how many of its points the headers put inside the structural.
    std::vector<float> inMask;
    size_t inside = 0;
    double radius2 = 0.0;
    const Mat4 toStruct = multiply(P.structInverse, P.funcAffine);
    for (int64_t k = 0; k < fg.dims[2]; ++k)
        for (int64_t j = 0; j < fg.dims[1]; ++j)
            for (int64_t i = 0; i < fg.dims[0]; ++i) {
                const size_t v = fg.index(i, j, k);
                if (!mask.empty() && !mask[v]) continue;
                inMask.push_back(functionalMean.voxels[v]);
                const Vec3 x{static_cast<double>(i), static_cast<double>(j), static_cast<double>(k)};
                const Vec3 w = transformPoint(fg.indexToWorld, x);
                double r2 = 0.0;
                for (int a = 0; a < 3; ++a) r2 += (w[a] - P.centre[a]) * (w[a] - P.centre[a]);
                radius2 = std::max(radius2, r2);
                const Vec3 s = transformPoint(toStruct, x);
                bool in = true;
                for (int a = 0; a < 3; ++a) in = in && s[a] >= -0.5 && s[a] <= static_cast<double>(P.structDims[a]) - 0.5;
                inside += in;
            }
    if (inMask.empty()) throw Error(name(what) + ": the mask is empty (no voxel of the functional grid is in it)");
    if (inside == 0)
        throw Error(name(what) + ": none of the mask's " + toString(inMask.size()) +
                    " voxels lies inside the structural's grid through the headers (the two do not overlap)");
    P.radiusMm = std::max(1.0, std::sqrt(radius2));

    const Binning funcBinning(quantile(inMask, 0.01), quantile(inMask, 0.99), o.bins);
    const double structLo = quantile(structural.voxels, 0.01), structHi = quantile(structural.voxels, 0.99);
    P.structBinning = Binning(structLo, structHi, o.bins);

    // The coarse lattice: every ceil(coarseMm / voxel) voxels, so that points are at least coarseMm apart.
    const auto size = voxelSizes(fg.indexToWorld);
    std::array<int64_t, 3> coarse{}, native{1, 1, 1};
    for (int a = 0; a < 3; ++a) coarse[a] = std::max<int64_t>(1, static_cast<int64_t>(std::ceil(o.coarseMm / size[a] - 1e-9)));
    const Level coarseLevel = buildLevel(functionalMean, mask, structural, P, funcBinning, coarse, o.coarseFwhmMm);
    const Level nativeLevel = buildLevel(functionalMean, mask, structural, P, funcBinning, native, o.nativeFwhmMm);

    // Starts: each rotation with the headers' translation and with the one that brings the
    // functional's centre of mass (in the mask) onto the structural head's (the voxels above a
    // tenth of its robust range).
    const Vec3 comFunc = centreOfMass(functionalMean, mask, 0.0);
    const Vec3 comStruct = centreOfMass(structural, {}, structLo + 0.1 * (structHi - structLo));
    std::vector<Params> starts;
    for (const auto& r : o.startRotationsDegrees) {
        const MotionParameters m{0, 0, 0, r[0] * kPi / 180.0, r[1] * kPi / 180.0, r[2] * kPi / 180.0};
        Params x{0, 0, 0, m.rotX * P.radiusMm, m.rotY * P.radiusMm, m.rotZ * P.radiusMm};
        starts.push_back(x);
        const Vec3 moved = transformPoint(rigidTransform(m, P.centre), comFunc);  // R(com - c) + c
        for (int a = 0; a < 3; ++a) x[static_cast<size_t>(a)] = comStruct[a] - moved[a];
        starts.push_back(x);
    }

    // Coarse searches in parallel over the starts (each serial: the result does not depend on the schedule).
    // The coarse level only has to hand the native one a start in its basin: an eighth of its spacing.
    const double coarseTol = std::max(o.toleranceMm, o.coarseMm / 8.0);
    std::vector<Search> coarseSearch(starts.size());
    std::vector<int> coarseEvals(starts.size(), 0);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, starts.size(), 1), [&](const tbb::blocked_range<size_t>& range) {
        for (size_t s = range.begin(); s != range.end(); ++s) {
            Cost cost{P, coarseLevel, 0, {}};
            coarseSearch[s] = powell(cost, starts[s], 2.0, coarseTol, o.maxEvaluations);
            coarseEvals[s] = cost.evaluations;
        }
    });
    std::vector<size_t> order(starts.size());
    for (size_t s = 0; s < order.size(); ++s) order[s] = s;
    std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return coarseSearch[a].cost < coarseSearch[b].cost; });
    const size_t refined = std::min<size_t>(kRefined, order.size());

    std::vector<Search> nativeSearch(refined);
    std::vector<int> nativeEvals(refined, 0);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, refined, 1), [&](const tbb::blocked_range<size_t>& range) {
        for (size_t r = range.begin(); r != range.end(); ++r) {
            Cost cost{P, nativeLevel, 0, {}};
            nativeSearch[r] = powell(cost, coarseSearch[order[r]].x, 0.5, o.toleranceMm, o.maxEvaluations);
            nativeEvals[r] = cost.evaluations;
        }
    });
    size_t best = 0;
    for (size_t r = 1; r < refined; ++r)
        if (nativeSearch[r].cost < nativeSearch[best].cost) best = r;

    CoregisterResult out;
    for (int e : coarseEvals) out.evaluations += e;
    for (int e : nativeEvals) out.evaluations += e;
    std::vector<double> joint;
    out.nmiHeaders = levelNmi(P, nativeLevel, Params{}, joint);
    out.nmi = -nativeSearch[best].cost;
    if (!nativeSearch[best].converged)
        throw Error(name(what) + ": the native-level search did not converge in " + toString(o.maxEvaluations) +
                    " evaluations (NMI " + toString(out.nmi) + ")");
    if (!(out.nmi > out.nmiHeaders + kRounding)) {
        // The headers are at least as good: keep them.
        out.nmi = out.nmiHeaders;
        out.improved = false;
        return out;
    }
    out.improved = true;
    out.correction = toMotion(nativeSearch[best].x, P.radiusMm);
    out.worldCorrection = rigidTransform(out.correction, P.centre);
    const MotionParameters& m = out.correction;
    const double tmax = std::max({std::fabs(m.transX), std::fabs(m.transY), std::fabs(m.transZ)});
    const double rmax = degrees(std::max({std::fabs(m.rotX), std::fabs(m.rotY), std::fabs(m.rotZ)}));
    if (tmax > o.maxTranslationMm || rmax > o.maxRotationDegrees)
        throw Error(name(what) + ": the correction reached " + toString(tmax) + " mm / " + toString(rmax) +
                    " degrees, beyond the bound of " + toString(o.maxTranslationMm) + " mm / " + toString(o.maxRotationDegrees) +
                    " degrees (the headers are far off, or the structural is not this head)");
    return out;
}

}  // namespace boldcast

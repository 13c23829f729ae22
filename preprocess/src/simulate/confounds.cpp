// The confounds fMRIPrep would write for a simulated run (desc-confounds_timeseries.tsv
// and its sidecar), computed from the realigned run, the tissue classes and the motion.
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "boldcast/error.h"
#include "simulate_internal.h"

namespace boldcast {

namespace {

constexpr double kNa = std::numeric_limits<double>::quiet_NaN();
constexpr int kCompCorComponents = 6;
constexpr double kFdRadiusMm = 50.0;  // Power et al. (2012): rotations as arc length on a 50 mm sphere
constexpr int kSubspaceBlock = 10;    // vectors iterated for the leading six
constexpr int kSubspaceIterations = 300;

int16_t sampleAt(const NiftiImage& f, size_t v, size_t t, size_t V) {
    int16_t x;
    std::memcpy(&x, f.bytes() + (t * V + v) * sizeof(int16_t), sizeof x);
    return x;
}

// Eigenvalues and vectors of a small symmetric matrix (cyclic Jacobi), descending.
void jacobiEigen(std::vector<double> a, int n, std::vector<double>& values, std::vector<double>& vectors) {
    vectors.assign(static_cast<size_t>(n * n), 0.0);
    for (int i = 0; i < n; ++i) vectors[static_cast<size_t>(i * n + i)] = 1.0;
    auto at = [n](std::vector<double>& m, int r, int c) -> double& { return m[static_cast<size_t>(r * n + c)]; };
    for (int sweep = 0; sweep < 100; ++sweep) {
        double off = 0.0;
        for (int r = 0; r < n; ++r)
            for (int c = r + 1; c < n; ++c) off += at(a, r, c) * at(a, r, c);
        if (off < 1e-30) break;
        for (int p = 0; p < n; ++p)
            for (int q = p + 1; q < n; ++q) {
                const double apq = at(a, p, q);
                if (std::fabs(apq) < 1e-300) continue;
                const double theta = (at(a, q, q) - at(a, p, p)) / (2.0 * apq);
                const double t = (theta >= 0 ? 1.0 : -1.0) / (std::fabs(theta) + std::sqrt(theta * theta + 1.0));
                const double c = 1.0 / std::sqrt(t * t + 1.0), s = t * c;
                for (int k = 0; k < n; ++k) {
                    const double akp = at(a, k, p), akq = at(a, k, q);
                    at(a, k, p) = c * akp - s * akq;
                    at(a, k, q) = s * akp + c * akq;
                }
                for (int k = 0; k < n; ++k) {
                    const double apk = at(a, p, k), aqk = at(a, q, k);
                    at(a, p, k) = c * apk - s * aqk;
                    at(a, q, k) = s * apk + c * aqk;
                }
                for (int k = 0; k < n; ++k) {
                    const double vkp = at(vectors, k, p), vkq = at(vectors, k, q);
                    at(vectors, k, p) = c * vkp - s * vkq;
                    at(vectors, k, q) = s * vkp + c * vkq;
                }
            }
    }
    std::vector<int> order(static_cast<size_t>(n));
    for (int i = 0; i < n; ++i) order[static_cast<size_t>(i)] = i;
    std::stable_sort(order.begin(), order.end(), [&](int x, int y) { return at(a, x, x) > at(a, y, y); });
    values.resize(static_cast<size_t>(n));
    std::vector<double> sorted(static_cast<size_t>(n * n));
    for (int c = 0; c < n; ++c) {
        const int src = order[static_cast<size_t>(c)];
        values[static_cast<size_t>(c)] = at(a, src, src);
        for (int r = 0; r < n; ++r) sorted[static_cast<size_t>(r * n + c)] = at(vectors, r, src);
    }
    vectors = std::move(sorted);
}

// Modified Gram-Schmidt on the k columns (each of length T) of V, column-major.
void orthonormalise(std::vector<double>& V, size_t T, int k) {
    for (int c = 0; c < k; ++c) {
        double* vc = V.data() + static_cast<size_t>(c) * T;
        for (int p = 0; p < c; ++p) {
            const double* vp = V.data() + static_cast<size_t>(p) * T;
            double dot = 0.0;
            for (size_t t = 0; t < T; ++t) dot += vc[t] * vp[t];
            for (size_t t = 0; t < T; ++t) vc[t] -= dot * vp[t];
        }
        double norm = 0.0;
        for (size_t t = 0; t < T; ++t) norm += vc[t] * vc[t];
        norm = std::sqrt(norm);
        if (norm > 0)
            for (size_t t = 0; t < T; ++t) vc[t] /= norm;
    }
}

struct CompCor {
    std::vector<std::vector<double>> components;  // [c][t], unit norm
    std::vector<double> singularValues, varianceExplained;
    size_t voxels = 0, used = 0;
};

// The leading left singular vectors of the WM and CSF voxels' series (T x n), each series
// detrended (a quadratic, least squares): subspace iteration on X·Xᵀ with a final
// Rayleigh-Ritz step, a fixed number of iterations (the result does not depend on threads).
CompCor aCompCor(const SimulatedRun& run, size_t V, size_t T) {
    CompCor out;
    std::vector<size_t> voxels;
    for (size_t v = 0; v < V; ++v)
        if (run.tissue[v] == Tissue::White || run.tissue[v] == Tissue::Csf) voxels.push_back(v);
    out.voxels = voxels.size();
    // At most ~4e9 / T² voxels (the Gram matrix's cost), evenly spaced, between 2000 and 20000.
    const size_t cap = std::clamp<size_t>(static_cast<size_t>(4e9 / static_cast<double>(T * T)), 2000, 20000);
    if (voxels.size() > cap) {
        std::vector<size_t> kept;
        for (size_t i = 0; i < cap; ++i) kept.push_back(voxels[i * voxels.size() / cap]);
        voxels = std::move(kept);
    }
    const size_t n = voxels.size();
    out.used = n;
    const int k = static_cast<int>(std::min<size_t>({static_cast<size_t>(kSubspaceBlock), T, n}));
    if (k == 0) return out;
    // Orthonormal basis of 1, τ, τ² over the run (for the detrending).
    std::vector<double> basis(3 * T);
    for (size_t t = 0; t < T; ++t) {
        const double tau = T > 1 ? 2.0 * static_cast<double>(t) / static_cast<double>(T - 1) - 1.0 : 0.0;
        basis[t] = 1.0;
        basis[T + t] = tau;
        basis[2 * T + t] = tau * tau;
    }
    orthonormalise(basis, T, 3);
    std::vector<double> X(n * T);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i != r.end(); ++i) {
            double* x = X.data() + i * T;
            for (size_t t = 0; t < T; ++t) x[t] = sampleAt(run.functional, voxels[i], t, V);
            for (int b = 0; b < 3; ++b) {
                const double* e = basis.data() + static_cast<size_t>(b) * T;
                double dot = 0.0;
                for (size_t t = 0; t < T; ++t) dot += x[t] * e[t];
                for (size_t t = 0; t < T; ++t) x[t] -= dot * e[t];
            }
        }
    });
    // C = X·Xᵀ (T x T), by rows of C in parallel.
    std::vector<double> C(T * T, 0.0);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, T), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t a = r.begin(); a != r.end(); ++a)
            for (size_t b = 0; b <= a; ++b) {
                double acc = 0.0;
                for (size_t i = 0; i < n; ++i) acc += X[i * T + a] * X[i * T + b];
                C[a * T + b] = acc;
            }
    });
    for (size_t a = 0; a < T; ++a)
        for (size_t b = a + 1; b < T; ++b) C[a * T + b] = C[b * T + a];
    double trace = 0.0;
    for (size_t a = 0; a < T; ++a) trace += C[a * T + a];

    // Start from fixed vectors (cosines of increasing frequency), iterate V <- orth(C·V).
    std::vector<double> Vm(static_cast<size_t>(k) * T), W(Vm.size());
    for (int c = 0; c < k; ++c)
        for (size_t t = 0; t < T; ++t)
            Vm[static_cast<size_t>(c) * T + t] = std::cos(sim::kPi * (c + 0.5) * (static_cast<double>(t) + 0.5) / static_cast<double>(T)) +
                                                 1e-3 * static_cast<double>((t * 7 + static_cast<size_t>(c) * 13) % 11);
    orthonormalise(Vm, T, k);
    auto applyC = [&](const std::vector<double>& in, std::vector<double>& res) {
        tbb::parallel_for(tbb::blocked_range<size_t>(0, T), [&](const tbb::blocked_range<size_t>& r) {
            for (size_t a = r.begin(); a != r.end(); ++a)
                for (int c = 0; c < k; ++c) {
                    const double* v = in.data() + static_cast<size_t>(c) * T;
                    double acc = 0.0;
                    for (size_t b = 0; b < T; ++b) acc += C[a * T + b] * v[b];
                    res[static_cast<size_t>(c) * T + a] = acc;
                }
        });
    };
    for (int it = 0; it < kSubspaceIterations; ++it) {
        applyC(Vm, W);
        std::swap(Vm, W);
        orthonormalise(Vm, T, k);
    }
    // Rayleigh-Ritz: B = Vᵀ·C·V, rotated to its eigenvectors.
    applyC(Vm, W);
    std::vector<double> B(static_cast<size_t>(k * k));
    for (int r = 0; r < k; ++r)
        for (int c = 0; c < k; ++c) {
            double acc = 0.0;
            for (size_t t = 0; t < T; ++t) acc += Vm[static_cast<size_t>(r) * T + t] * W[static_cast<size_t>(c) * T + t];
            B[static_cast<size_t>(r * k + c)] = acc;
        }
    for (int r = 0; r < k; ++r)
        for (int c = r + 1; c < k; ++c) {
            const double m = 0.5 * (B[static_cast<size_t>(r * k + c)] + B[static_cast<size_t>(c * k + r)]);
            B[static_cast<size_t>(r * k + c)] = B[static_cast<size_t>(c * k + r)] = m;
        }
    std::vector<double> values, vectors;
    jacobiEigen(B, k, values, vectors);
    const int keep = std::min(k, kCompCorComponents);
    for (int c = 0; c < keep; ++c) {
        std::vector<double> u(T, 0.0);
        for (int r = 0; r < k; ++r) {
            const double w = vectors[static_cast<size_t>(r * k + c)];
            for (size_t t = 0; t < T; ++t) u[t] += w * Vm[static_cast<size_t>(r) * T + t];
        }
        // A fixed sign: the entry largest in magnitude is positive.
        size_t big = 0;
        for (size_t t = 0; t < T; ++t)
            if (std::fabs(u[t]) > std::fabs(u[big])) big = t;
        if (u[big] < 0)
            for (double& x : u) x = -x;
        out.components.push_back(u);
        const double lambda = std::max(0.0, values[static_cast<size_t>(c)]);
        out.singularValues.push_back(std::sqrt(lambda));
        out.varianceExplained.push_back(trace > 0 ? lambda / trace : 0.0);
    }
    return out;
}

double quantile(std::vector<double>& x, double q) {
    std::sort(x.begin(), x.end());
    const double pos = q * static_cast<double>(x.size() - 1);
    const size_t lo = static_cast<size_t>(std::floor(pos));
    const size_t hi = std::min(lo + 1, x.size() - 1);
    return x[lo] + (pos - static_cast<double>(lo)) * (x[hi] - x[lo]);
}

std::string formatNumber(double v) {
    if (std::isnan(v)) return "n/a";
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.10g", v == 0.0 ? 0.0 : v);
    return buf;
}

}  // namespace

SimulatedConfounds simulatedConfounds(const SimulatedRun& run) {
    const NiftiImage& f = run.functional;
    const size_t V = f.header.voxelsPerVolume();
    const size_t T = static_cast<size_t>(f.header.timepoints());
    if (run.tissue.size() != V || run.motion.size() != T)
        throw Error("simulate: confounds: the run's tissue map (" + std::to_string(run.tissue.size()) + " voxels) or motion (" +
                    std::to_string(run.motion.size()) + " volumes) does not match its functional (" + std::to_string(V) +
                    " voxels, " + std::to_string(T) + " volumes)");
    std::vector<size_t> brain;
    for (size_t v = 0; v < V; ++v)
        if (run.tissue[v] != Tissue::Outside) brain.push_back(v);
    if (brain.empty()) throw Error("simulate: confounds: the functional grid has no brain voxels");

    // Means over the brain, CSF and white matter, per volume.
    std::vector<double> global(T), csf(T), wm(T);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, T), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t t = r.begin(); t != r.end(); ++t) {
            double sb = 0, sc = 0, sw = 0;
            size_t nb = 0, nc = 0, nw = 0;
            for (size_t v = 0; v < V; ++v) {
                const Tissue c = run.tissue[v];
                if (c == Tissue::Outside) continue;
                const double x = sampleAt(f, v, t, V);
                sb += x;
                ++nb;
                if (c == Tissue::Csf) sc += x, ++nc;
                if (c == Tissue::White) sw += x, ++nw;
            }
            global[t] = sb / static_cast<double>(nb);
            csf[t] = nc ? sc / static_cast<double>(nc) : kNa;
            wm[t] = nw ? sw / static_cast<double>(nw) : kNa;
        }
    });

    // DVARS over the brain, and its standardised form (Nichols: divided by the value expected
    // from each voxel's robust σ, IQR/1.349, and lag-1 autocorrelation).
    std::vector<double> dvars(T, kNa), stdDvars(T, kNa);
    {
        std::vector<double> expected(brain.size(), 0.0);
        std::vector<double> sumSq(T, 0.0);
        tbb::parallel_for(tbb::blocked_range<size_t>(0, brain.size()), [&](const tbb::blocked_range<size_t>& r) {
            std::vector<double> x(T), copy;
            for (size_t i = r.begin(); i != r.end(); ++i) {
                double mean = 0.0;
                for (size_t t = 0; t < T; ++t) mean += x[t] = sampleAt(f, brain[i], t, V);
                mean /= static_cast<double>(T);
                copy = x;
                const double sd = (quantile(copy, 0.75) - quantile(copy, 0.25)) / 1.349;
                double num = 0.0, den = 0.0;
                for (size_t t = 0; t < T; ++t) {
                    const double c = x[t] - mean;
                    den += c * c;
                    if (t > 0) num += c * (x[t - 1] - mean);
                }
                const double ar1 = den > 0 ? num / den : 0.0;
                expected[i] = sd * std::sqrt(std::max(0.0, 2.0 * (1.0 - ar1)));
            }
        });
        for (size_t t = 1; t < T; ++t) {
            double acc = 0.0;
            for (size_t v : brain) {
                const double d = static_cast<double>(sampleAt(f, v, t, V)) - sampleAt(f, v, t - 1, V);
                acc += d * d;
            }
            sumSq[t] = acc;
        }
        double meanExpected = 0.0;
        size_t count = 0;
        for (double e : expected)
            if (e > 0) meanExpected += e, ++count;
        meanExpected = count ? meanExpected / static_cast<double>(count) : 0.0;
        for (size_t t = 1; t < T; ++t) {
            dvars[t] = std::sqrt(sumSq[t] / static_cast<double>(brain.size()));
            stdDvars[t] = meanExpected > 0 ? dvars[t] / meanExpected : kNa;
        }
    }

    const CompCor cc = aCompCor(run, V, T);

    SimulatedConfounds table;
    std::vector<std::vector<double>> cols;
    auto add = [&](const std::string& name, std::vector<double> values) {
        table.columns.push_back(name);
        cols.push_back(std::move(values));
    };
    add("global_signal", global);
    add("csf", csf);
    add("white_matter", wm);
    add("std_dvars", stdDvars);
    add("dvars", dvars);
    std::vector<double> fd(T, kNa);
    for (size_t t = 1; t < T; ++t) {
        const MotionParameters& a = run.motion[t - 1];
        const MotionParameters& b = run.motion[t];
        fd[t] = std::fabs(b.transX - a.transX) + std::fabs(b.transY - a.transY) + std::fabs(b.transZ - a.transZ) +
                kFdRadiusMm * (std::fabs(b.rotX - a.rotX) + std::fabs(b.rotY - a.rotY) + std::fabs(b.rotZ - a.rotZ));
    }
    add("framewise_displacement", fd);
    char name[32];
    for (size_t c = 0; c < cc.components.size(); ++c) {
        std::snprintf(name, sizeof name, "a_comp_cor_%02zu", c);
        add(name, cc.components[c]);
    }
    for (int p = 0; p < 6; ++p) {
        std::vector<double> x(T), d(T, kNa), x2(T), d2(T, kNa);
        for (size_t t = 0; t < T; ++t) {
            const std::array<double, 6> v = motionValues(run.motion[t]);
            x[t] = v[static_cast<size_t>(p)];
            x2[t] = v[static_cast<size_t>(p)] * v[static_cast<size_t>(p)];
        }
        for (size_t t = 1; t < T; ++t) {
            d[t] = x[t] - x[t - 1];
            d2[t] = d[t] * d[t];
        }
        const std::string base = kMotionParameterNames[static_cast<size_t>(p)];
        add(base, x);
        add(base + "_derivative1", d);
        add(base + "_power2", x2);
        add(base + "_derivative1_power2", d2);
    }
    table.rows.assign(T, std::vector<double>(cols.size()));
    for (size_t t = 0; t < T; ++t)
        for (size_t c = 0; c < cols.size(); ++c) table.rows[t][c] = cols[c][t];

    Json d = Json::object();
    double cumulative = 0.0;
    for (size_t c = 0; c < cc.components.size(); ++c) {
        std::snprintf(name, sizeof name, "a_comp_cor_%02zu", c);
        cumulative += cc.varianceExplained[c];
        Json e = Json::object();
        e.set("Method", "aCompCor");
        e.set("Mask", "combined");
        e.set("SingularValue", cc.singularValues[c]);
        e.set("VarianceExplained", cc.varianceExplained[c]);
        e.set("CumulativeVarianceExplained", cumulative);
        e.set("Retained", true);
        e.set("Description", "a left singular vector of the white-matter and CSF voxels' series (" + std::to_string(cc.used) +
                                 " of " + std::to_string(cc.voxels) + " voxels, evenly spaced), each detrended by a quadratic");
        d.set(name, e);
    }
    Json fdj = Json::object();
    fdj.set("Description", "Power's framewise displacement: the sum of |Δtrans_*| and 50 mm times the sum of |Δrot_*|");
    fdj.set("Units", "mm");
    d.set("framewise_displacement", fdj);
    Json dv = Json::object();
    dv.set("Description", "the RMS over the brain of the volume-to-volume change, in the run's intensity units");
    d.set("dvars", dv);
    Json sdv = Json::object();
    sdv.set("Description", "dvars over its expected value, the brain's mean of sqrt(2 (1 - AR1)) times the robust SD (IQR / 1.349)");
    d.set("std_dvars", sdv);
    table.description = d;
    return table;
}

std::string confoundsTsv(const SimulatedConfounds& table) {
    std::string out;
    for (size_t c = 0; c < table.columns.size(); ++c) out += (c ? "\t" : "") + table.columns[c];
    out += "\n";
    for (const std::vector<double>& row : table.rows) {
        for (size_t c = 0; c < row.size(); ++c) out += (c ? "\t" : "") + formatNumber(row[c]);
        out += "\n";
    }
    return out;
}

NiftiImage functionalBrainMask(const SimulatedRun& run) {
    NiftiHeader h = sim::functionalVolumeHeader(run, DataType::UInt8, "boldcast simulate: brain mask");
    std::vector<uint8_t> bytes(run.tissue.size());
    for (size_t v = 0; v < bytes.size(); ++v) bytes[v] = run.tissue[v] != Tissue::Outside ? 1 : 0;
    return NiftiImage(std::move(h), std::move(bytes));
}

}  // namespace boldcast

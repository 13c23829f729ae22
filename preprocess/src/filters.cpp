// Signal processing stages of `boldcast prep` (see boldcast/filters.h).
//
// Smoothing works on whole rows of voxels at a time so the inner loops run over
// contiguous memory and vectorise: along i each row is one line; along j and k
// a block of neighbouring lines (a run of i, or of i and j) is convolved
// together. Every output value is computed by the same sequence of double
// operations whichever thread runs it, so results do not depend on the number
// of threads.
#include "boldcast/filters.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>
#include <memory>
#include <string>

#include "boldcast/error.h"

namespace boldcast {
namespace {

using Dims = std::array<int64_t, 3>;

// 2·sqrt(2·ln 2): FWHM of a Gaussian in units of its σ.
const double kFwhmPerSigma = 2.0 * std::sqrt(2.0 * std::log(2.0));

// Columns of a strided axis convolved together by one task.
constexpr int64_t kBlockWidth = 128;

[[noreturn]] void fail(const char* function, const std::string& what) { throw Error(std::string(function) + ": " + what); }

double dbl(int64_t v) { return static_cast<double>(v); }

void checkSigma(const char* function, const std::string& name, double sigma) {
    if (!std::isfinite(sigma) || sigma < 0.0) fail(function, name + " = " + toString(sigma) + ": must be finite and >= 0");
}

std::string dimsText(const Dims& d) { return toString(d[0]) + "x" + toString(d[1]) + "x" + toString(d[2]); }

// Validates dims and returns the voxel count.
size_t voxelCount(const char* function, const Dims& dims) {
    uint64_t n = 1;
    for (int64_t d : dims) {
        if (d < 1) fail(function, "dims = " + dimsText(dims) + ": each dimension must be >= 1");
        if (static_cast<uint64_t>(d) > std::numeric_limits<uint64_t>::max() / n)
            fail(function, "dims = " + dimsText(dims) + ": too many voxels");
        n *= static_cast<uint64_t>(d);
    }
    if (n > std::numeric_limits<size_t>::max() / sizeof(float) || n > static_cast<uint64_t>(std::numeric_limits<int64_t>::max()))
        fail(function, "dims = " + dimsText(dims) + ": too many voxels");
    return static_cast<size_t>(n);
}

// A sampled Gaussian over |d| <= radius, normalised to unit sum. The radius is
// ceil(3σ), clipped to maxRadius: taps further out than the line is long never
// reach a voxel of it, and every use renormalises over the taps it uses.
struct Kernel {
    int64_t radius = 0;
    std::vector<double> w;  // 2·radius + 1 taps; w[radius] is the centre
    double operator[](int64_t d) const { return w[static_cast<size_t>(d + radius)]; }
};

Kernel makeKernel(double sigma, int64_t maxRadius) {
    Kernel k;
    const double full = std::ceil(3.0 * sigma);
    k.radius = full < dbl(maxRadius) ? static_cast<int64_t>(full) : maxRadius;
    k.w.assign(static_cast<size_t>(2 * k.radius + 1), 0.0);
    if (k.radius == 0) {
        k.w[0] = 1.0;
        return k;
    }
    double sum = 0.0;
    for (int64_t d = -k.radius; d <= k.radius; ++d) {
        const double x = dbl(d) / sigma;  // (d/σ)², not d²/σ²: σ² may underflow
        const double v = std::exp(-0.5 * x * x);
        k.w[static_cast<size_t>(d + k.radius)] = v;
        sum += v;
    }
    for (double& v : k.w) v /= sum;
    return k;
}

// 1 / (sum of the taps that land inside a line of length L), per position.
std::vector<double> lineNorms(const Kernel& k, int64_t L) {
    std::vector<double> norm(static_cast<size_t>(L));
    for (int64_t p = 0; p < L; ++p) {
        double s = 0.0;
        for (int64_t d = std::max(-k.radius, -p); d <= std::min(k.radius, L - 1 - p); ++d) s += k[d];
        norm[static_cast<size_t>(p)] = 1.0 / s;
    }
    return norm;
}

// out[p] = scale[p] · Σ_d w[d]·in[p + d] over 0 <= p + d < L (scale 1 when
// null). in and out must not overlap; acc holds L doubles.
void convolveLine(const float* in, float* out, int64_t L, const Kernel& k, const double* scale, double* acc) {
    std::fill(acc, acc + L, 0.0);
    for (int64_t d = -k.radius; d <= k.radius; ++d) {
        const double wd = k[d];
        const int64_t lo = std::max<int64_t>(0, -d), hi = std::min(L, L - d);
        for (int64_t p = lo; p < hi; ++p) acc[p] += wd * static_cast<double>(in[p + d]);
    }
    if (scale)
        for (int64_t p = 0; p < L; ++p) out[p] = static_cast<float>(acc[p] * scale[p]);
    else
        for (int64_t p = 0; p < L; ++p) out[p] = static_cast<float>(acc[p]);
}

// Convolves, in place, columns [c0, c1) of block o of data viewed as
// [outer][L][inner], along L.
void convolveBlock(float* data, int64_t L, int64_t inner, int64_t o, int64_t c0, int64_t c1, const Kernel& k,
                   const double* scale, std::vector<float>& copy, std::vector<double>& acc) {
    const int64_t w = c1 - c0;
    float* base = data + (o * L * inner + c0);
    copy.resize(static_cast<size_t>(L * w));
    acc.resize(static_cast<size_t>(w));
    for (int64_t p = 0; p < L; ++p) std::copy(base + p * inner, base + p * inner + w, copy.data() + p * w);
    double* a = acc.data();
    for (int64_t p = 0; p < L; ++p) {
        std::fill(a, a + w, 0.0);
        for (int64_t d = std::max(-k.radius, -p); d <= std::min(k.radius, L - 1 - p); ++d) {
            const double wd = k[d];
            const float* row = copy.data() + (p + d) * w;
            for (int64_t x = 0; x < w; ++x) a[x] += wd * static_cast<double>(row[x]);
        }
        const double s = scale ? scale[p] : 1.0;
        float* out = base + p * inner;
        for (int64_t x = 0; x < w; ++x) out[x] = static_cast<float>(a[x] * s);
    }
}

// One separable pass along `axis`, in place, in parallel over lines.
void smoothAxis(float* data, const Dims& dims, int axis, const Kernel& k, const double* scale) {
    const int64_t L = dims[static_cast<size_t>(axis)];
    if (axis == 0) {
        const int64_t rows = dims[1] * dims[2];
        tbb::parallel_for(tbb::blocked_range<int64_t>(0, rows), [&](const tbb::blocked_range<int64_t>& r) {
            std::vector<float> line(static_cast<size_t>(L));
            std::vector<double> acc(static_cast<size_t>(L));
            for (int64_t row = r.begin(); row < r.end(); ++row) {
                float* x = data + row * L;
                std::copy(x, x + L, line.data());
                convolveLine(line.data(), x, L, k, scale, acc.data());
            }
        });
        return;
    }
    const int64_t inner = axis == 1 ? dims[0] : dims[0] * dims[1];
    const int64_t outer = axis == 1 ? dims[2] : 1;
    const int64_t blocks = (inner + kBlockWidth - 1) / kBlockWidth;
    tbb::parallel_for(tbb::blocked_range<int64_t>(0, outer * blocks), [&](const tbb::blocked_range<int64_t>& r) {
        std::vector<float> copy;
        std::vector<double> acc;
        for (int64_t task = r.begin(); task < r.end(); ++task) {
            const int64_t o = task / blocks, c0 = (task % blocks) * kBlockWidth;
            convolveBlock(data, L, inner, o, c0, std::min(inner, c0 + kBlockWidth), k, scale, copy, acc);
        }
    });
}

// Scratch doubles for the per-series functions, reused across calls on a thread.
std::vector<double>& threadDoubles(size_t n) {
    thread_local std::vector<double> buffer;
    buffer.resize(n);
    return buffer;
}

// Median of v[0..n), reordering v.
double medianInPlace(float* v, size_t n) {
    const size_t mid = n / 2;
    std::nth_element(v, v + mid, v + n);
    const double hi = v[mid];
    if (n % 2 == 1) return hi;
    const double lo = *std::max_element(v, v + mid);
    return 0.5 * (lo + hi);
}

void checkSeries(const char* function, const float* series, size_t n) {
    if (!series && n > 0) fail(function, "series is null (n = " + toString(n) + ")");
}

}  // namespace

std::array<double, 3> fwhmToSigmaVoxels(double fwhmMm, const std::array<double, 3>& voxelSizeMm) {
    const char* fn = "fwhmToSigmaVoxels";
    if (!std::isfinite(fwhmMm) || fwhmMm < 0.0) fail(fn, "FWHM = " + toString(fwhmMm) + " mm: must be finite and >= 0");
    std::array<double, 3> sigma{};
    for (size_t a = 0; a < 3; ++a) {
        const double v = voxelSizeMm[a];
        if (!std::isfinite(v) || v <= 0.0)
            fail(fn, "voxel size[" + toString(a) + "] = " + toString(v) + " mm: must be finite and > 0");
        sigma[a] = fwhmMm / kFwhmPerSigma / v;
    }
    return sigma;
}

std::vector<float> gaussianKernel(double sigma) {
    const char* fn = "gaussianKernel";
    checkSigma(fn, "sigma", sigma);
    if (3.0 * sigma > 1e8) fail(fn, "sigma = " + toString(sigma) + ": kernel too long");
    const Kernel k = makeKernel(sigma, std::numeric_limits<int64_t>::max());
    std::vector<float> out(k.w.size());
    for (size_t i = 0; i < out.size(); ++i) out[i] = static_cast<float>(k.w[i]);
    return out;
}

void smoothGaussian3D(float* volume, const std::array<int64_t, 3>& dims, const std::array<double, 3>& sigmaVoxels,
                      const uint8_t* mask) {
    const char* fn = "smoothGaussian3D";
    const size_t n = voxelCount(fn, dims);
    if (!volume) fail(fn, "volume is null");
    for (size_t a = 0; a < 3; ++a) checkSigma(fn, "sigma[" + toString(a) + "]", sigmaVoxels[a]);

    Kernel kernels[3];
    bool any = false;
    for (size_t a = 0; a < 3; ++a) {
        kernels[a] = makeKernel(sigmaVoxels[a], dims[a] - 1);
        any = any || kernels[a].radius > 0;
    }
    if (!any) return;

    if (!mask) {
        // The valid part of the 3D kernel at any voxel is a box, so renormalising
        // each axis's pass over its in-volume taps renormalises the 3D kernel.
        for (int a = 0; a < 3; ++a) {
            const Kernel& k = kernels[a];
            if (k.radius == 0) continue;
            const std::vector<double> norm = lineNorms(k, dims[static_cast<size_t>(a)]);
            smoothAxis(volume, dims, a, k, norm.data());
        }
        return;
    }

    // Normalised convolution: smooth value·mask and mask with the plain kernel,
    // divide. At an in-mask voxel the denominator is at least the product of the
    // centre taps, never zero.
    // Uninitialised on purpose: every element is written first, in parallel.
    const std::unique_ptr<float[]> buffer(new float[2 * n]);
    float* num = buffer.get();
    float* den = num + n;
    const tbb::blocked_range<size_t> all(0, n, 4096);
    tbb::parallel_for(all, [&](const tbb::blocked_range<size_t>& r) {
        for (size_t v = r.begin(); v < r.end(); ++v) {
            num[v] = mask[v] ? volume[v] : 0.0f;
            den[v] = mask[v] ? 1.0f : 0.0f;
        }
    });
    for (int a = 0; a < 3; ++a) {
        const Kernel& k = kernels[a];
        if (k.radius == 0) continue;
        smoothAxis(num, dims, a, k, nullptr);
        smoothAxis(den, dims, a, k, nullptr);
    }
    tbb::parallel_for(all, [&](const tbb::blocked_range<size_t>& r) {
        for (size_t v = r.begin(); v < r.end(); ++v)
            if (mask[v] && den[v] > 0.0f)
                volume[v] = static_cast<float>(static_cast<double>(num[v]) / static_cast<double>(den[v]));
    });
}

void smoothGaussian1D(float* series, size_t n, double sigma, std::vector<float>& scratch) {
    const char* fn = "smoothGaussian1D";
    checkSeries(fn, series, n);
    checkSigma(fn, "sigma", sigma);
    if (n < 2 || sigma == 0.0) return;
    const int64_t L = static_cast<int64_t>(n);
    const Kernel k = makeKernel(sigma, L - 1);
    if (k.radius == 0) return;
    const std::vector<double> norm = lineNorms(k, L);
    scratch.assign(series, series + n);
    convolveLine(scratch.data(), series, L, k, norm.data(), threadDoubles(n).data());
}

int afniPolortOrder(size_t timepoints, double trSeconds) {
    const char* fn = "afniPolortOrder";
    if (timepoints == 0) fail(fn, "timepoints = 0: a run needs at least one volume");
    if (!std::isfinite(trSeconds) || trSeconds <= 0.0) fail(fn, "TR = " + toString(trSeconds) + " s: must be finite and > 0");
    const double blocks = static_cast<double>(timepoints) * trSeconds / 150.0;
    const double order = 1.0 + std::floor(blocks * (1.0 + 1e-6));
    if (order > static_cast<double>(std::numeric_limits<int>::max()))
        fail(fn, "timepoints = " + toString(timepoints) + ", TR = " + toString(trSeconds) + " s: order too large");
    return static_cast<int>(order);
}

PolynomialDetrender::PolynomialDetrender(size_t timepoints, int order) : n_(timepoints), order_(order) {
    const char* fn = "PolynomialDetrender";
    if (order < 0) fail(fn, "order = " + toString(order) + ": must be >= 0");
    if (timepoints < static_cast<size_t>(order) + 1)
        fail(fn, "timepoints = " + toString(timepoints) + ": an order-" + toString(order) + " polynomial needs at least " +
                     toString(order + 1) + " time points");
    const size_t rows = static_cast<size_t>(order) + 1;
    basis_.assign(rows * n_, 0.0);
    // Legendre polynomials P_0..P_order at x = 2t/(n-1) - 1 by the recurrence
    // (k+1)·P_{k+1} = (2k+1)·x·P_k - k·P_{k-1}.
    for (size_t t = 0; t < n_; ++t) {
        const double x = n_ > 1 ? 2.0 * static_cast<double>(t) / static_cast<double>(n_ - 1) - 1.0 : 0.0;
        double prev = 1.0, cur = x;
        basis_[t] = 1.0;
        if (rows > 1) basis_[n_ + t] = x;
        for (size_t k = 1; k + 1 < rows; ++k) {
            const double kk = static_cast<double>(k);
            const double next = ((2.0 * kk + 1.0) * x * cur - kk * prev) / (kk + 1.0);
            basis_[(k + 1) * n_ + t] = next;
            prev = cur;
            cur = next;
        }
    }
    // Modified Gram-Schmidt, two sweeps against the earlier rows, then unit norm.
    for (size_t k = 0; k < rows; ++k) {
        double* q = basis_.data() + k * n_;
        double before = 0.0;
        for (size_t t = 0; t < n_; ++t) before += q[t] * q[t];
        for (int sweep = 0; sweep < 2; ++sweep)
            for (size_t j = 0; j < k; ++j) {
                const double* p = basis_.data() + j * n_;
                double dot = 0.0;
                for (size_t t = 0; t < n_; ++t) dot += p[t] * q[t];
                for (size_t t = 0; t < n_; ++t) q[t] -= dot * p[t];
            }
        double norm = 0.0;
        for (size_t t = 0; t < n_; ++t) norm += q[t] * q[t];
        if (!(norm > 1e-24 * before))
            fail(fn, "timepoints = " + toString(timepoints) + ", order = " + toString(order) + ": degenerate polynomial basis");
        const double inv = 1.0 / std::sqrt(norm);
        for (size_t t = 0; t < n_; ++t) q[t] *= inv;
    }
}

void PolynomialDetrender::detrend(float* series, double* coefficients) const {
    if (!series) fail("PolynomialDetrender::detrend", "series is null");
    const size_t rows = static_cast<size_t>(order_) + 1;
    std::vector<double>& r = threadDoubles(n_);
    for (size_t t = 0; t < n_; ++t) r[t] = series[t];
    for (size_t k = 0; k < rows; ++k) {
        const double* q = basis_.data() + k * n_;
        double c = 0.0;
        for (size_t t = 0; t < n_; ++t) c += q[t] * r[t];
        for (size_t t = 0; t < n_; ++t) r[t] -= c * q[t];
        if (coefficients) coefficients[k] = c;
    }
    for (size_t t = 0; t < n_; ++t) series[t] = static_cast<float>(r[t]);
}

double PolynomialDetrender::evaluate(const double* coefficients, size_t t) const {
    const char* fn = "PolynomialDetrender::evaluate";
    if (!coefficients) fail(fn, "coefficients is null");
    if (t >= n_) fail(fn, "t = " + toString(t) + ": must be < " + toString(n_));
    double v = 0.0;
    for (size_t k = 0; k <= static_cast<size_t>(order_); ++k) v += coefficients[k] * basis_[k * n_ + t];
    return v;
}

void highpassFsl(float* series, size_t n, double cutoffSeconds, double trSeconds, std::vector<float>& scratch) {
    const char* fn = "highpassFsl";
    checkSeries(fn, series, n);
    if (!std::isfinite(cutoffSeconds) || cutoffSeconds <= 0.0)
        fail(fn, "cutoff = " + toString(cutoffSeconds) + " s: must be finite and > 0");
    if (!std::isfinite(trSeconds) || trSeconds <= 0.0) fail(fn, "TR = " + toString(trSeconds) + " s: must be finite and > 0");
    if (n < 2) return;
    const double sigma = cutoffSeconds / (2.0 * trSeconds);
    const int64_t L = static_cast<int64_t>(n);
    const double full = std::floor(3.0 * sigma);  // FSL: (int)(hp_sigma * 3)
    const int64_t r = full < dbl(L - 1) ? static_cast<int64_t>(full) : L - 1;
    if (r < 1) return;

    std::vector<double> w(static_cast<size_t>(2 * r + 1));
    for (int64_t d = -r; d <= r; ++d) {
        const double x = dbl(d) / sigma;
        w[static_cast<size_t>(d + r)] = std::exp(-0.5 * x * x);
    }
    scratch.assign(series, series + n);
    const float* x = scratch.data();
    double mean = 0.0;
    for (size_t t = 0; t < n; ++t) mean += x[t];
    mean /= static_cast<double>(n);

    // Where the whole window fits, Σw·d = 0 and the local line's value at the
    // centre is the weighted mean: a plain convolution, vectorised over t.
    std::vector<double>& acc = threadDoubles(n);
    const int64_t lo = r, hi = L - r;  // interior: [lo, hi)
    double wsum = 0.0;
    for (double v : w) wsum += v;
    if (lo < hi) {
        std::fill(acc.begin() + lo, acc.begin() + hi, 0.0);
        for (int64_t d = -r; d <= r; ++d) {
            const double wd = w[static_cast<size_t>(d + r)];
            for (int64_t t = lo; t < hi; ++t) acc[static_cast<size_t>(t)] += wd * static_cast<double>(x[t + d]);
        }
    }
    for (int64_t t = 0; t < L; ++t) {
        double fit;
        if (t >= lo && t < hi) {
            fit = acc[static_cast<size_t>(t)] / wsum;
        } else {
            // Weighted least-squares line over the clipped window (FSL's A..N).
            double A = 0, B = 0, C = 0, D = 0, N = 0;
            for (int64_t tt = std::max<int64_t>(t - r, 0); tt <= std::min(t + r, L - 1); ++tt) {
                const double d = dbl(tt - t), wd = w[static_cast<size_t>(tt - t + r)], v = x[tt];
                A += wd * d;
                B += wd * v;
                C += wd * d * d;
                D += wd * d * v;
                N += wd;
            }
            const double denom = C * N - A * A;
            fit = denom != 0.0 ? (C * B - A * D) / denom : mean;
        }
        series[t] = static_cast<float>(static_cast<double>(x[t]) - fit + mean);
    }
}

double median(const float* values, size_t n, std::vector<float>& scratch) {
    const char* fn = "median";
    if (n == 0) fail(fn, "n = 0: the median of no values is undefined");
    if (!values) fail(fn, "values is null");
    scratch.assign(values, values + n);
    return medianInPlace(scratch.data(), n);
}

double robustNoiseSigma(const float* series, size_t n, std::vector<float>& scratch) {
    const char* fn = "robustNoiseSigma";
    if (n < 2) fail(fn, "n = " + toString(n) + ": needs at least 2 time points");
    if (!series) fail(fn, "series is null");
    scratch.resize(n - 1);
    for (size_t t = 0; t + 1 < n; ++t)
        scratch[t] = static_cast<float>(std::fabs(static_cast<double>(series[t + 1]) - static_cast<double>(series[t])));
    return medianInPlace(scratch.data(), n - 1) / (0.6745 * std::sqrt(2.0));
}

uint64_t clusterCleanup(float* volume, const std::array<int64_t, 3>& dims, float floor, int64_t minVoxels) {
    const char* fn = "clusterCleanup";
    const size_t n = voxelCount(fn, dims);
    if (!volume) fail(fn, "volume is null");
    if (!std::isfinite(floor) || floor < 0.0f) fail(fn, "floor = " + toString(floor) + ": must be finite and >= 0");
    if (minVoxels < 0) fail(fn, "minVoxels = " + toString(minVoxels) + ": must be >= 0");

    for (size_t v = 0; v < n; ++v)
        if (!(std::fabs(volume[v]) >= floor)) volume[v] = 0.0f;  // NaN too

    const int64_t ni = dims[0], nj = dims[1], nk = dims[2], slice = ni * nj;
    std::vector<uint64_t> seen((n + 63) / 64, 0);
    auto isSeen = [&](size_t v) { return (seen[v >> 6] >> (v & 63)) & 1u; };
    auto markSeen = [&](size_t v) { seen[v >> 6] |= uint64_t{1} << (v & 63); };

    std::deque<int64_t> queue;
    std::vector<int64_t> members;  // the cluster's voxels, while it may still be too small
    uint64_t kept = 0;
    for (size_t seed = 0; seed < n; ++seed) {
        const float sv = volume[seed];
        if (sv == 0.0f || isSeen(seed)) continue;
        const bool positive = sv > 0.0f;
        markSeen(seed);
        queue.push_back(static_cast<int64_t>(seed));
        members.clear();
        int64_t size = 0;
        while (!queue.empty()) {
            const int64_t v = queue.front();
            queue.pop_front();
            ++size;
            if (size <= minVoxels) members.push_back(v);
            const int64_t k = v / slice, j = (v / ni) % nj, i = v % ni;
            for (int64_t dk = -1; dk <= 1; ++dk) {
                const int64_t kk = k + dk;
                if (kk < 0 || kk >= nk) continue;
                for (int64_t dj = -1; dj <= 1; ++dj) {
                    const int64_t jj = j + dj;
                    if (jj < 0 || jj >= nj) continue;
                    for (int64_t di = -1; di <= 1; ++di) {
                        const int64_t ii = i + di;
                        if (ii < 0 || ii >= ni) continue;
                        const size_t u = static_cast<size_t>(ii + ni * jj + slice * kk);
                        const float uv = volume[u];
                        if ((positive ? uv > 0.0f : uv < 0.0f) && !isSeen(u)) {
                            markSeen(u);
                            queue.push_back(static_cast<int64_t>(u));
                        }
                    }
                }
            }
        }
        if (size < minVoxels) {
            for (int64_t v : members) volume[v] = 0.0f;
        } else {
            kept += static_cast<uint64_t>(size);
        }
    }
    return kept;
}

}  // namespace boldcast

// The prep pipeline's signal processing stages, each checked against a
// closed-form truth or an independent brute-force computation: FWHM measured
// from a smoothed delta's second moment, constants that must stay constant,
// polynomials that must vanish exactly, FSL's -bptf loop written out directly,
// and a plain BFS flood fill for cluster labelling.
#include <catch2/catch.hpp>

#include <glm/gtc/constants.hpp>
#include <tbb/global_control.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <queue>
#include <random>
#include <vector>

#include "boldcast/error.h"
#include "boldcast/filters.h"

namespace {

using namespace boldcast;
using Dims = std::array<int64_t, 3>;

const double kFwhmPerSigma = 2.0 * std::sqrt(2.0 * std::log(2.0));
const double kPi = glm::pi<double>();

double dbl(int64_t v) { return static_cast<double>(v); }
double dbl(size_t v) { return static_cast<double>(v); }

size_t count(const Dims& d) { return static_cast<size_t>(d[0] * d[1] * d[2]); }
size_t at(const Dims& d, int64_t i, int64_t j, int64_t k) { return static_cast<size_t>(i + d[0] * (j + d[1] * k)); }

// Standard normal deviates from mt19937 by Box-Muller (portable across standard libraries).
class Gauss {
public:
    explicit Gauss(uint32_t seed) : rng_(seed) {}
    double operator()() {
        const double u1 = (static_cast<double>(rng_()) + 1.0) / 4294967297.0;
        const double u2 = static_cast<double>(rng_()) / 4294967296.0;
        return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * kPi * u2);
    }
    double uniform() { return static_cast<double>(rng_()) / 4294967296.0; }

private:
    std::mt19937 rng_;
};

std::vector<float> randomVolume(const Dims& d, uint32_t seed) {
    Gauss g(seed);
    std::vector<float> v(count(d));
    for (float& x : v) x = static_cast<float>(100.0 + 10.0 * g());
    return v;
}

// Direct 3D normalised convolution in double: at each (in-mask) voxel, the
// Gaussian-weighted mean over in-volume, in-mask voxels with the ceil(3σ) kernel.
std::vector<float> bruteSmooth(const std::vector<float>& v, const Dims& d, const std::array<double, 3>& s,
                               const uint8_t* mask) {
    std::array<std::vector<float>, 3> k;
    for (size_t a = 0; a < 3; ++a) k[a] = gaussianKernel(s[a]);
    std::vector<float> out = v;
    for (int64_t kk = 0; kk < d[2]; ++kk)
        for (int64_t jj = 0; jj < d[1]; ++jj)
            for (int64_t ii = 0; ii < d[0]; ++ii) {
                if (mask && !mask[at(d, ii, jj, kk)]) continue;
                const int64_t r0 = static_cast<int64_t>(k[0].size() / 2), r1 = static_cast<int64_t>(k[1].size() / 2),
                              r2 = static_cast<int64_t>(k[2].size() / 2);
                double num = 0, den = 0;
                for (int64_t c = -r2; c <= r2; ++c)
                    for (int64_t b = -r1; b <= r1; ++b)
                        for (int64_t a = -r0; a <= r0; ++a) {
                            const int64_t x = ii + a, y = jj + b, z = kk + c;
                            if (x < 0 || y < 0 || z < 0 || x >= d[0] || y >= d[1] || z >= d[2]) continue;
                            const size_t u = at(d, x, y, z);
                            if (mask && !mask[u]) continue;
                            const double w = static_cast<double>(k[0][static_cast<size_t>(a + r0)]) *
                                             k[1][static_cast<size_t>(b + r1)] * k[2][static_cast<size_t>(c + r2)];
                            num += w * v[u];
                            den += w;
                        }
                out[at(d, ii, jj, kk)] = static_cast<float>(num / den);
            }
    return out;
}

}  // namespace

TEST_CASE("fwhmToSigmaVoxels converts FWHM in mm to sigma in voxels per axis", "[filters]") {
    const auto s = fwhmToSigmaVoxels(6.0, {2.0, 2.5, 3.0});
    CHECK(s[0] == Approx(6.0 / kFwhmPerSigma / 2.0).epsilon(1e-14));
    CHECK(s[1] == Approx(6.0 / kFwhmPerSigma / 2.5).epsilon(1e-14));
    CHECK(s[2] == Approx(6.0 / kFwhmPerSigma / 3.0).epsilon(1e-14));
    CHECK(kFwhmPerSigma == Approx(2.35482).epsilon(1e-6));
    // FWHM = 2.35482 mm on 1 mm voxels is σ = 1 voxel.
    CHECK(fwhmToSigmaVoxels(kFwhmPerSigma, {1.0, 1.0, 1.0})[0] == Approx(1.0).epsilon(1e-15));
    CHECK(fwhmToSigmaVoxels(0.0, {1.0, 2.0, 3.0}) == std::array<double, 3>{0.0, 0.0, 0.0});
    CHECK_THROWS_AS(fwhmToSigmaVoxels(-1.0, {1.0, 1.0, 1.0}), Error);
    CHECK_THROWS_AS(fwhmToSigmaVoxels(NAN, {1.0, 1.0, 1.0}), Error);
    CHECK_THROWS_AS(fwhmToSigmaVoxels(4.0, {1.0, 0.0, 1.0}), Error);
    CHECK_THROWS_AS(fwhmToSigmaVoxels(4.0, {1.0, 1.0, -2.0}), Error);
}

TEST_CASE("gaussianKernel is normalised, symmetric and truncated at ceil(3 sigma)", "[filters]") {
    CHECK(gaussianKernel(0.0) == std::vector<float>{1.0f});
    for (double sigma : {0.2, 0.5, 1.0, 1.37, 2.0, 3.3, 7.9}) {
        const std::vector<float> k = gaussianKernel(sigma);
        const size_t radius = static_cast<size_t>(std::ceil(3.0 * sigma));
        REQUIRE(k.size() == 2 * radius + 1);
        double sum = 0.0;
        for (float w : k) sum += w;
        CHECK(sum == Approx(1.0).epsilon(1e-6));
        for (size_t i = 0; i < k.size(); ++i) CHECK(k[i] == k[k.size() - 1 - i]);
        // Sampled Gaussian: ratios of neighbouring taps are exp(-(2d+1)/(2σ²)).
        const double ratio = static_cast<double>(k[radius + 1]) / k[radius];
        CHECK(ratio == Approx(std::exp(-0.5 / (sigma * sigma))).epsilon(1e-5));
        CHECK(*std::max_element(k.begin(), k.end()) == k[radius]);
    }
    CHECK_THROWS_AS(gaussianKernel(-0.5), Error);
    CHECK_THROWS_AS(gaussianKernel(INFINITY), Error);
}

TEST_CASE("smoothGaussian3D: a delta's measured FWHM equals the requested FWHM on anisotropic voxels", "[filters]") {
    const Dims d = {41, 37, 33};
    const int64_t c0 = 20, c1 = 18, c2 = 16;
    const std::array<double, 3> voxel = {2.0, 2.5, 3.3};
    for (double fwhm : {5.0, 8.0}) {
        std::vector<float> v(count(d), 0.0f);
        v[at(d, c0, c1, c2)] = 1.0f;
        smoothGaussian3D(v.data(), d, fwhmToSigmaVoxels(fwhm, voxel));
        std::array<double, 3> m2{0, 0, 0};
        double mass = 0.0;
        for (int64_t k = 0; k < d[2]; ++k)
            for (int64_t j = 0; j < d[1]; ++j)
                for (int64_t i = 0; i < d[0]; ++i) {
                    const double w = v[at(d, i, j, k)];
                    mass += w;
                    m2[0] += w * dbl(i - c0) * dbl(i - c0);
                    m2[1] += w * dbl(j - c1) * dbl(j - c1);
                    m2[2] += w * dbl(k - c2) * dbl(k - c2);
                }
        for (size_t a = 0; a < 3; ++a) {
            const double measured = 2.3548 * std::sqrt(m2[a] / mass) * voxel[a];
            INFO("FWHM " << fwhm << " axis " << a << " measured " << measured);
            CHECK(std::fabs(measured - fwhm) < 0.02 * fwhm);
        }
    }
}

TEST_CASE("smoothGaussian3D keeps a constant volume constant, borders included", "[filters]") {
    const Dims d = {23, 17, 11};
    const std::array<double, 3> sigma = {1.7, 2.4, 3.9};  // kernels wider than the thin axis
    std::vector<float> v(count(d), 3.7f);
    smoothGaussian3D(v.data(), d, sigma);
    for (float x : v) REQUIRE(std::fabs(x - 3.7f) <= 1e-6f * 3.7f);

    // With a mask: in-mask voxels stay at the constant although wildly different
    // values lie just outside; out-of-mask voxels keep their values exactly.
    std::vector<uint8_t> mask(count(d), 0);
    std::vector<float> w(count(d));
    for (int64_t k = 0; k < d[2]; ++k)
        for (int64_t j = 0; j < d[1]; ++j)
            for (int64_t i = 0; i < d[0]; ++i) {
                const double r2 = std::pow((dbl(i) - 9) / 8, 2) + std::pow((dbl(j) - 8) / 6, 2) + std::pow((dbl(k) - 5) / 4, 2);
                const bool in = r2 <= 1.0 || i == 0;  // a blob plus a border face
                mask[at(d, i, j, k)] = in ? 1 : 0;
                w[at(d, i, j, k)] = in ? 250.0f : static_cast<float>(1e6 * dbl(1 + i + j + k));
            }
    const std::vector<float> before = w;
    smoothGaussian3D(w.data(), d, sigma, mask.data());
    for (size_t x = 0; x < w.size(); ++x) {
        if (mask[x])
            REQUIRE(std::fabs(w[x] - 250.0f) <= 1e-6f * 250.0f);
        else
            REQUIRE(w[x] == before[x]);
    }
}

TEST_CASE("smoothGaussian3D matches a direct 3D renormalised convolution, with and without a mask", "[filters]") {
    const Dims d = {14, 11, 9};
    const std::array<double, 3> sigma = {1.2, 0.8, 1.6};
    const std::vector<float> v = randomVolume(d, 7);
    std::vector<uint8_t> mask(count(d));
    Gauss g(11);
    for (uint8_t& m : mask) m = g.uniform() < 0.6 ? 1 : 0;

    std::vector<float> plain = v, masked = v;
    smoothGaussian3D(plain.data(), d, sigma);
    smoothGaussian3D(masked.data(), d, sigma, mask.data());
    const std::vector<float> refPlain = bruteSmooth(v, d, sigma, nullptr);
    const std::vector<float> refMasked = bruteSmooth(v, d, sigma, mask.data());
    for (size_t x = 0; x < v.size(); ++x) {
        REQUIRE(plain[x] == Approx(refPlain[x]).epsilon(2e-6));
        REQUIRE(masked[x] == Approx(refMasked[x]).epsilon(2e-6));
    }

    // An all-ones mask is the same as no mask.
    std::vector<uint8_t> ones(count(d), 1);
    std::vector<float> all = v;
    smoothGaussian3D(all.data(), d, sigma, ones.data());
    for (size_t x = 0; x < v.size(); ++x) REQUIRE(all[x] == Approx(plain[x]).epsilon(2e-6));
}

TEST_CASE("smoothGaussian3D preserves the total mass of an interior delta", "[filters]") {
    const Dims d = {31, 29, 27};
    std::vector<float> v(count(d), 0.0f);
    v[at(d, 15, 14, 13)] = 1000.0f;
    smoothGaussian3D(v.data(), d, {1.9, 2.3, 1.4});
    double mass = 0.0;
    for (float x : v) mass += x;
    CHECK(mass == Approx(1000.0).epsilon(1e-5));
    CHECK(v[at(d, 15, 14, 13)] < 1000.0f);
    CHECK(v[at(d, 16, 15, 14)] > 0.0f);
}

TEST_CASE("smoothGaussian3D leaves an axis with sigma 0 alone", "[filters]") {
    const Dims d = {21, 19, 17};
    std::vector<float> v(count(d), 0.0f);
    v[at(d, 10, 9, 8)] = 1.0f;
    smoothGaussian3D(v.data(), d, {1.5, 0.0, 1.2});
    double mass = 0.0;
    for (int64_t k = 0; k < d[2]; ++k)
        for (int64_t j = 0; j < d[1]; ++j)
            for (int64_t i = 0; i < d[0]; ++i) {
                const float x = v[at(d, i, j, k)];
                if (j != 9) REQUIRE(x == 0.0f);
                mass += x;
            }
    CHECK(mass == Approx(1.0).epsilon(1e-6));
    CHECK(v[at(d, 12, 9, 8)] > 0.0f);
    CHECK(v[at(d, 10, 9, 10)] > 0.0f);

    // All three zero: bitwise unchanged.
    const std::vector<float> r = randomVolume(d, 3);
    std::vector<float> s = r;
    smoothGaussian3D(s.data(), d, {0.0, 0.0, 0.0});
    CHECK(std::memcmp(s.data(), r.data(), r.size() * sizeof(float)) == 0);
}

TEST_CASE("smoothGaussian3D gives bitwise identical results at any thread count", "[filters]") {
    const Dims d = {104, 104, 36};
    const std::array<double, 3> sigma = {1.1, 0.9, 1.3};
    const std::vector<float> v = randomVolume(d, 5);
    std::vector<uint8_t> mask(count(d));
    for (size_t x = 0; x < mask.size(); ++x) mask[x] = (x * 2654435761u) % 7 < 5 ? 1 : 0;
    std::vector<float> one = v, four = v, oneMasked = v, fourMasked = v;
    {
        tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
        smoothGaussian3D(one.data(), d, sigma);
        smoothGaussian3D(oneMasked.data(), d, sigma, mask.data());
    }
    {
        tbb::global_control c(tbb::global_control::max_allowed_parallelism, 4);
        smoothGaussian3D(four.data(), d, sigma);
        smoothGaussian3D(fourMasked.data(), d, sigma, mask.data());
    }
    CHECK(std::memcmp(one.data(), four.data(), v.size() * sizeof(float)) == 0);
    CHECK(std::memcmp(oneMasked.data(), fourMasked.data(), v.size() * sizeof(float)) == 0);
    CHECK(std::memcmp(one.data(), v.data(), v.size() * sizeof(float)) != 0);
}

TEST_CASE("smoothGaussian3D rejects invalid arguments", "[filters]") {
    std::vector<float> v(64, 1.0f);
    CHECK_THROWS_AS(smoothGaussian3D(v.data(), {4, 0, 4}, {1, 1, 1}), Error);
    CHECK_THROWS_AS(smoothGaussian3D(v.data(), {4, 4, -4}, {1, 1, 1}), Error);
    CHECK_THROWS_AS(smoothGaussian3D(v.data(), {4, 4, 4}, {1, -1, 1}), Error);
    CHECK_THROWS_AS(smoothGaussian3D(v.data(), {4, 4, 4}, {1, 1, NAN}), Error);
    CHECK_THROWS_AS(smoothGaussian3D(nullptr, {4, 4, 4}, {1, 1, 1}), Error);
    CHECK_THROWS_WITH(smoothGaussian3D(v.data(), {4, 4, 4}, {-2, 1, 1}), Catch::Contains("sigma[0]"));
    // A kernel far longer than the volume is fine (clipped to the volume).
    CHECK_NOTHROW(smoothGaussian3D(v.data(), {4, 4, 4}, {1e6, 1e6, 1e6}));
    for (float x : v) CHECK(x == Approx(1.0f).epsilon(1e-6));
}

TEST_CASE("smoothGaussian3D is fast on a 104x104x72 volume with sigma about 1 voxel", "[filters][timing]") {
    const Dims d = {104, 104, 72};
    const std::vector<float> v = randomVolume(d, 9);
    const std::array<double, 3> sigma = fwhmToSigmaVoxels(6.0, {2.5, 2.5, 2.5});  // σ ≈ 1.02
    std::vector<uint8_t> mask(count(d), 0);  // an ellipsoidal "brain", as prep passes
    for (int64_t k = 0; k < d[2]; ++k)
        for (int64_t j = 0; j < d[1]; ++j)
            for (int64_t i = 0; i < d[0]; ++i)
                mask[at(d, i, j, k)] =
                    std::pow((dbl(i) - 52) / 45, 2) + std::pow((dbl(j) - 52) / 48, 2) + std::pow((dbl(k) - 36) / 33, 2) <= 1.0;
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 2);
    double best = 1e9, bestMasked = 1e9;
    for (int rep = 0; rep < 7; ++rep) {
        std::vector<float> w = v;
        auto t0 = std::chrono::steady_clock::now();
        smoothGaussian3D(w.data(), d, sigma);
        best = std::min(best, std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
        w = v;
        t0 = std::chrono::steady_clock::now();
        smoothGaussian3D(w.data(), d, sigma, mask.data());
        bestMasked = std::min(bestMasked, std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    }
    WARN("smoothGaussian3D 104x104x72, sigma " << sigma[0] << ", at most 2 threads: best " << best << " ms, with a mask "
                                               << bestMasked << " ms");
#if defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
#define BOLDCAST_FILTERS_SANITIZED 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define BOLDCAST_FILTERS_SANITIZED 1
#endif
#if defined(NDEBUG) && !defined(BOLDCAST_FILTERS_SANITIZED)
    CHECK(best < 50.0);
    CHECK(bestMasked < 50.0);
#endif
}

TEST_CASE("smoothGaussian1D keeps constants, has the kernel's sigma and leaves a line's interior alone", "[filters]") {
    std::vector<float> scratch;
    std::vector<float> c(50, -4.25f);
    smoothGaussian1D(c.data(), c.size(), 2.5, scratch);
    for (float x : c) CHECK(std::fabs(x + 4.25f) <= 1e-6f * 4.25f);

    for (double sigma : {1.0, 2.2, 3.0, 4.6}) {
        std::vector<float> v(101, 0.0f);
        v[50] = 1.0f;
        smoothGaussian1D(v.data(), v.size(), sigma, scratch);
        double mass = 0, m2 = 0;
        for (size_t t = 0; t < v.size(); ++t) {
            mass += v[t];
            m2 += v[t] * (dbl(t) - 50.0) * (dbl(t) - 50.0);
        }
        CHECK(mass == Approx(1.0).epsilon(1e-6));
        CHECK(std::sqrt(m2 / mass) == Approx(sigma).epsilon(0.02));
    }

    const double sigma = 2.0;
    const size_t r = static_cast<size_t>(std::ceil(3 * sigma));
    std::vector<float> line(60);
    for (size_t t = 0; t < line.size(); ++t) line[t] = static_cast<float>(3.0 + 0.5 * dbl(t));
    const std::vector<float> orig = line;
    smoothGaussian1D(line.data(), line.size(), sigma, scratch);
    for (size_t t = r; t + r < line.size(); ++t) CHECK(line[t] == Approx(orig[t]).epsilon(1e-6));

    std::vector<float> one = {5.0f};
    smoothGaussian1D(one.data(), 1, 3.0, scratch);
    CHECK(one[0] == 5.0f);
    CHECK_THROWS_AS(smoothGaussian1D(line.data(), line.size(), -1.0, scratch), Error);
    CHECK_THROWS_AS(smoothGaussian1D(nullptr, 10, 1.0, scratch), Error);
}

TEST_CASE("afniPolortOrder is 1 + floor(duration / 150 s)", "[filters]") {
    CHECK(afniPolortOrder(100, 2.0) == 2);    // 200 s
    CHECK(afniPolortOrder(74, 2.0) == 1);     // 148 s
    CHECK(afniPolortOrder(75, 2.0) == 2);     // 150 s exactly
    CHECK(afniPolortOrder(1200, 0.72) == 6);  // 864 s
    CHECK(afniPolortOrder(300, 3.0) == 7);    // 900 s
    CHECK(afniPolortOrder(1, 2.0) == 1);
    CHECK(afniPolortOrder(500, static_cast<double>(0.9f)) == 4);  // 450 s from a float TR
    CHECK_THROWS_AS(afniPolortOrder(0, 2.0), Error);
    CHECK_THROWS_AS(afniPolortOrder(100, 0.0), Error);
    CHECK_THROWS_AS(afniPolortOrder(100, -2.0), Error);
}

TEST_CASE("PolynomialDetrender removes polynomials of its order exactly", "[filters]") {
    Gauss g(21);
    const size_t n = 240;
    for (int trial = 0; trial < 5; ++trial) {
        // A random cubic in raw time t (not the detrender's basis) plus a constant.
        const double a0 = 1000.0 + 100.0 * g(), a1 = 5.0 * g(), a2 = 0.05 * g(), a3 = 2e-4 * g();
        std::vector<float> x(n);
        double amp = 0;
        for (size_t t = 0; t < n; ++t) {
            const double tt = dbl(t);
            x[t] = static_cast<float>(a0 + a1 * tt + a2 * tt * tt + a3 * tt * tt * tt);
            amp = std::max(amp, std::fabs(static_cast<double>(x[t])));
        }
        const std::vector<float> orig = x;
        const PolynomialDetrender det(n, 3);
        CHECK(det.order() == 3);
        std::vector<double> c(4);
        det.detrend(x.data(), c.data());
        for (size_t t = 0; t < n; ++t) {
            REQUIRE(std::fabs(x[t]) < 1e-4 * amp);
            // evaluate() reproduces the fit that was removed.
            REQUIRE(det.evaluate(c.data(), t) == Approx(static_cast<double>(orig[t]) - x[t]).epsilon(1e-6));
        }
    }

    // Order 0 is the mean.
    std::vector<float> m = {1, 2, 3, 4, 10};
    const PolynomialDetrender mean(m.size(), 0);
    double c0 = 0;
    mean.detrend(m.data(), &c0);
    CHECK(mean.evaluate(&c0, 2) == Approx(4.0));
    CHECK(m[4] == Approx(6.0f));
    CHECK(m[0] == Approx(-3.0f));
}

TEST_CASE("PolynomialDetrender keeps the part of the next order orthogonal to its polynomials", "[filters]") {
    const size_t n = 200;
    for (int p = 0; p <= 4; ++p) {
        std::vector<float> x(n);
        for (size_t t = 0; t < n; ++t) x[t] = static_cast<float>(std::pow(dbl(t) / dbl(n - 1), p + 1));
        const PolynomialDetrender det(n, p);
        det.detrend(x.data());
        double maxAbs = 0;
        for (float v : x) maxAbs = std::max(maxAbs, std::fabs(static_cast<double>(v)));
        INFO("order " << p);
        CHECK(maxAbs > 1e-3);  // t^(p+1) is not in the span
        // The residual is orthogonal to every power up to p: it is the least-squares residual.
        for (int j = 0; j <= p; ++j) {
            double dot = 0, norm = 0;
            for (size_t t = 0; t < n; ++t) {
                const double b = std::pow(dbl(t) / dbl(n - 1), j);
                dot += b * x[t];
                norm += b * b;
            }
            CHECK(std::fabs(dot) / std::sqrt(norm) < 1e-5 * std::sqrt(dbl(n)) * maxAbs);
        }
    }
}

TEST_CASE("PolynomialDetrender stays exact at high orders over long runs", "[filters]") {
    const size_t n = 1200;
    const int order = 10;
    Gauss g(4);
    std::vector<double> a(order + 1);
    for (double& v : a) v = g();
    std::vector<float> x(n);
    double amp = 0;
    for (size_t t = 0; t < n; ++t) {
        const double u = 2.0 * dbl(t) / dbl(n - 1) - 1.0;  // a random degree-10 polynomial in monomials
        double v = 0, pw = 1;
        for (int k = 0; k <= order; ++k, pw *= u) v += a[static_cast<size_t>(k)] * pw;
        x[t] = static_cast<float>(100.0 + 10.0 * v);
        amp = std::max(amp, std::fabs(static_cast<double>(x[t])));
    }
    const PolynomialDetrender det(n, order);
    std::vector<double> c(order + 1);
    det.detrend(x.data(), c.data());
    for (float v : x) REQUIRE(std::fabs(v) < 1e-4 * amp);

    // And white noise is left with n - (order + 1) degrees of freedom: its
    // energy drops by about (order + 1) / n of itself, not more.
    std::vector<float> w(n);
    double e0 = 0, e1 = 0;
    for (float& v : w) {
        v = static_cast<float>(g());
        e0 += static_cast<double>(v) * v;
    }
    det.detrend(w.data());
    for (float v : w) e1 += static_cast<double>(v) * v;
    CHECK(e1 < e0);
    CHECK(e1 > 0.95 * e0);
}

TEST_CASE("PolynomialDetrender rejects invalid arguments", "[filters]") {
    CHECK_THROWS_AS(PolynomialDetrender(100, -1), Error);
    CHECK_THROWS_AS(PolynomialDetrender(3, 3), Error);
    CHECK_NOTHROW(PolynomialDetrender(4, 3));
    CHECK_NOTHROW(PolynomialDetrender(1, 0));
    const PolynomialDetrender det(10, 2);
    double c[3] = {1, 2, 3};
    CHECK_THROWS_AS(det.evaluate(c, 10), Error);
    CHECK_THROWS_AS(det.evaluate(nullptr, 0), Error);
}

namespace {

// fslmaths -bptf's high-pass loop written out as FSL has it (newimagefns.cc),
// plus the mean added back.
std::vector<float> fslBptf(const std::vector<float>& x, double hpSigma) {
    const int n = static_cast<int>(x.size());
    const int half = static_cast<int>(hpSigma * 3);
    double mean = 0;
    for (float v : x) mean += v;
    mean /= n;
    std::vector<float> out(x.size());
    for (int t = 0; t < n; ++t) {
        double A = 0, B = 0, C = 0, D = 0, N = 0;
        for (int tt = std::max(t - half, 0); tt <= std::min(t + half, n - 1); ++tt) {
            const double e = std::exp(-0.5 * (tt - t) * (tt - t) / (hpSigma * hpSigma));
            A += e * (tt - t);
            B += e * x[static_cast<size_t>(tt)];
            C += e * (tt - t) * (tt - t);
            D += e * (tt - t) * x[static_cast<size_t>(tt)];
            N += e;
        }
        const double denom = C * N - A * A;
        const double c0 = (C * B - A * D) / denom;
        out[static_cast<size_t>(t)] = static_cast<float>(x[static_cast<size_t>(t)] - c0 + mean);
    }
    return out;
}

std::vector<float> sinusoid(size_t n, double periodVolumes, double amp, double offset) {
    std::vector<float> s(n);
    for (size_t t = 0; t < n; ++t) s[t] = static_cast<float>(offset + amp * std::sin(2 * kPi * dbl(t) / periodVolumes + 0.3));
    return s;
}

}  // namespace

TEST_CASE("highpassFsl matches fslmaths -bptf's loop", "[filters]") {
    std::vector<float> scratch;
    Gauss g(13);
    for (double cutoff : {20.0, 100.0, 600.0}) {
        std::vector<float> x(300);
        for (size_t t = 0; t < x.size(); ++t) x[t] = static_cast<float>(500 + 20 * g() + 0.1 * dbl(t));
        const std::vector<float> ref = fslBptf(x, cutoff / (2 * 2.0));
        highpassFsl(x.data(), x.size(), cutoff, 2.0, scratch);
        for (size_t t = 0; t < x.size(); ++t) REQUIRE(x[t] == Approx(ref[t]).epsilon(1e-5));
    }
}

TEST_CASE("highpassFsl removes drifts and slow waves, keeps fast waves and constants", "[filters]") {
    std::vector<float> scratch;
    const double tr = 2.0, cutoff = 100.0;  // σ = 25 volumes
    const size_t n = 400;

    // Linear drift + fast sinusoid: the drift goes, the sinusoid and the mean stay.
    std::vector<float> x = sinusoid(n, 8.0, 3.0, 0.0);
    const std::vector<float> s = x;
    double mean = 0;
    for (size_t t = 0; t < n; ++t) {
        x[t] = static_cast<float>(x[t] + 800.0 + 0.4 * dbl(t));
        mean += x[t];
    }
    mean /= dbl(n);
    highpassFsl(x.data(), n, cutoff, tr, scratch);
    double err = 0, sig = 0;
    for (size_t t = 0; t < n; ++t) {
        const double e = x[t] - (s[t] + mean);
        err += e * e;
        sig += static_cast<double>(s[t]) * s[t];
    }
    CHECK(std::sqrt(err / sig) < 0.05);

    std::vector<float> c(n, 712.5f);
    highpassFsl(c.data(), n, cutoff, tr, scratch);
    for (float v : c) REQUIRE(std::fabs(v - 712.5f) <= 1e-6f * 712.5f);

    // Period 2000 s ≫ 100 s: removed (to the mean).
    std::vector<float> slow = sinusoid(n, 1000.0, 10.0, 50.0);
    double slowMean = 0;
    for (float v : slow) slowMean += v;
    slowMean /= dbl(n);
    highpassFsl(slow.data(), n, cutoff, tr, scratch);
    for (float v : slow) CHECK(std::fabs(v - slowMean) < 0.05 * 10.0);

    // Period 16 s ≪ 100 s: kept, within 5% (RMS) over the whole run and within
    // 1% of the amplitude at every volume a full window (3σ) from the ends. At
    // the very ends FSL's one-sided local line picks up ~10% of a fast wave.
    std::vector<float> fast = sinusoid(n, 8.0, 10.0, 50.0);
    double fastMean = 0;
    for (float v : fast) fastMean += v;
    fastMean /= dbl(n);
    const std::vector<float> fast0 = fast;
    highpassFsl(fast.data(), n, cutoff, tr, scratch);
    double fastErr = 0, fastSig = 0;
    for (size_t t = 0; t < n; ++t) {
        const double e = fast[t] - (fast0[t] - 50.0 + fastMean);
        fastErr += e * e;
        fastSig += (fast0[t] - 50.0) * (fast0[t] - 50.0);
        if (t >= 75 && t + 75 < n) CHECK(std::fabs(e) < 0.01 * 10.0);
    }
    CHECK(std::sqrt(fastErr / fastSig) < 0.05);
}

TEST_CASE("highpassFsl handles short series and rejects invalid arguments", "[filters]") {
    std::vector<float> scratch;
    std::vector<float> x = {1, 5, 2};
    highpassFsl(x.data(), x.size(), 100.0, 2.0, scratch);  // window clipped to the series
    const std::vector<float> ref = fslBptf({1, 5, 2}, 25.0);
    for (size_t t = 0; t < x.size(); ++t) CHECK(x[t] == Approx(ref[t]).epsilon(1e-5));
    std::vector<float> y = {1, 5, 2};
    highpassFsl(y.data(), y.size(), 1.0, 2.0, scratch);  // σ = 0.25: floor(3σ) = 0, unchanged
    CHECK(y == std::vector<float>{1, 5, 2});
    CHECK_THROWS_AS(highpassFsl(y.data(), y.size(), 0.0, 2.0, scratch), Error);
    CHECK_THROWS_AS(highpassFsl(y.data(), y.size(), -10.0, 2.0, scratch), Error);
    CHECK_THROWS_AS(highpassFsl(y.data(), y.size(), 100.0, 0.0, scratch), Error);
    CHECK_THROWS_AS(highpassFsl(nullptr, 5, 100.0, 2.0, scratch), Error);
}

TEST_CASE("median handles odd and even counts and matches a sort", "[filters]") {
    std::vector<float> scratch;
    const std::vector<float> odd = {5, 1, 4, 2, 3};
    CHECK(median(odd.data(), odd.size(), scratch) == 3.0);
    const std::vector<float> even = {7, 1, 4, 2};
    CHECK(median(even.data(), even.size(), scratch) == 3.0);
    const float one = 2.5f;
    CHECK(median(&one, 1, scratch) == 2.5);
    CHECK(even == std::vector<float>{7, 1, 4, 2});  // input untouched
    Gauss g(17);
    for (size_t n : {2u, 3u, 10u, 11u, 999u, 1000u}) {
        std::vector<float> v(n);
        for (float& x : v) x = static_cast<float>(std::round(10 * g()));  // with ties
        std::vector<float> s = v;
        std::sort(s.begin(), s.end());
        const double expect = n % 2 ? s[n / 2] : 0.5 * (static_cast<double>(s[n / 2 - 1]) + s[n / 2]);
        CHECK(median(v.data(), n, scratch) == expect);
    }
    CHECK_THROWS_AS(median(odd.data(), 0, scratch), Error);
}

TEST_CASE("robustNoiseSigma estimates white noise and ignores a slow task", "[filters]") {
    std::vector<float> scratch;
    const size_t n = 2000;
    Gauss g(2024);
    std::vector<float> x(n);
    for (float& v : x) v = static_cast<float>(100.0 + 2.0 * g());
    const double s0 = robustNoiseSigma(x.data(), n, scratch);
    CHECK(std::fabs(s0 - 2.0) < 0.05 * 2.0);
    // The estimator's own spread at n = 2000 is ~3% (one seed in ~12 misses 5%),
    // so check its bias seed-independently too: the mean of 40 estimates.
    double sum = 0;
    for (int rep = 0; rep < 40; ++rep) {
        std::vector<float> y(n);
        for (float& v : y) v = static_cast<float>(2.0 * g());
        sum += robustNoiseSigma(y.data(), n, scratch);
    }
    CHECK(sum / 40 == Approx(2.0).epsilon(0.015));
    for (size_t t = 0; t < n; ++t)
        if ((t / 20) % 2 == 1) x[t] += 10.0f;  // 20-volume blocks, amplitude 5σ
    const double s1 = robustNoiseSigma(x.data(), n, scratch);
    CHECK(std::fabs(s1 - s0) < 0.15 * s0);
    CHECK_THROWS_AS(robustNoiseSigma(x.data(), 1, scratch), Error);
}

namespace {

// Reference: BFS over explicit neighbour offsets with a label array.
std::vector<float> bruteClusters(std::vector<float> v, const Dims& d, float floor, int64_t minVoxels, uint64_t& kept) {
    for (float& x : v)
        if (std::fabs(x) < floor) x = 0.0f;
    std::vector<int> label(v.size(), 0);
    int next = 0;
    kept = 0;
    for (int64_t k = 0; k < d[2]; ++k)
        for (int64_t j = 0; j < d[1]; ++j)
            for (int64_t i = 0; i < d[0]; ++i) {
                const size_t s = at(d, i, j, k);
                if (v[s] == 0.0f || label[s]) continue;
                const int sign = v[s] > 0 ? 1 : -1;
                label[s] = ++next;
                std::vector<size_t> members;
                std::queue<std::array<int64_t, 3>> q;
                q.push({i, j, k});
                while (!q.empty()) {
                    const auto p = q.front();
                    q.pop();
                    members.push_back(at(d, p[0], p[1], p[2]));
                    for (int64_t c = -1; c <= 1; ++c)
                        for (int64_t b = -1; b <= 1; ++b)
                            for (int64_t a = -1; a <= 1; ++a) {
                                const int64_t x = p[0] + a, y = p[1] + b, z = p[2] + c;
                                if (x < 0 || y < 0 || z < 0 || x >= d[0] || y >= d[1] || z >= d[2]) continue;
                                const size_t u = at(d, x, y, z);
                                const int su = v[u] > 0 ? 1 : v[u] < 0 ? -1 : 0;
                                if (su == sign && !label[u]) {
                                    label[u] = next;
                                    q.push({x, y, z});
                                }
                            }
                }
                if (static_cast<int64_t>(members.size()) < minVoxels)
                    for (size_t m : members) v[m] = 0.0f;
                else
                    kept += members.size();
            }
    return v;
}

}  // namespace

TEST_CASE("clusterCleanup keeps a 3x3x3 cube at min 27 and removes it at min 28", "[filters]") {
    const Dims d = {9, 9, 9};
    std::vector<float> v(count(d), 0.0f);
    for (int64_t k = 3; k < 6; ++k)
        for (int64_t j = 3; j < 6; ++j)
            for (int64_t i = 3; i < 6; ++i) v[at(d, i, j, k)] = 4.0f;
    std::vector<float> a = v;
    CHECK(clusterCleanup(a.data(), d, 2.0f, 27) == 27);
    CHECK(a == v);
    CHECK(clusterCleanup(a.data(), d, 2.0f, 28) == 0);
    for (float x : a) CHECK(x == 0.0f);
}

TEST_CASE("clusterCleanup uses 26-connectivity and separates signs", "[filters]") {
    const Dims d = {8, 8, 8};
    std::vector<float> v(count(d), 0.0f);
    v[at(d, 2, 2, 2)] = 3.0f;
    v[at(d, 3, 3, 3)] = 3.5f;  // touches only at a corner: one cluster of 2
    std::vector<float> a = v;
    CHECK(clusterCleanup(a.data(), d, 1.0f, 2) == 2);
    CHECK(a == v);

    std::vector<float> b(count(d), 0.0f);
    b[at(d, 5, 5, 5)] = 3.0f;
    b[at(d, 6, 5, 5)] = -3.0f;  // face neighbours of opposite sign: two clusters of 1
    std::vector<float> b1 = b;
    CHECK(clusterCleanup(b1.data(), d, 1.0f, 1) == 2);
    CHECK(b1 == b);
    CHECK(clusterCleanup(b.data(), d, 1.0f, 2) == 0);
    for (float x : b) CHECK(x == 0.0f);
}

TEST_CASE("clusterCleanup zeroes voxels below the floor and counts what it keeps", "[filters]") {
    const Dims d = {10, 3, 3};
    std::vector<float> v(count(d), 0.0f);
    // A line of 7 positive voxels broken in the middle by a sub-floor voxel.
    for (int64_t i = 1; i <= 7; ++i) v[at(d, i, 1, 1)] = 2.0f;
    v[at(d, 4, 1, 1)] = 0.5f;
    v[at(d, 9, 0, 0)] = -0.9f;
    v[at(d, 0, 2, 2)] = NAN;
    CHECK(clusterCleanup(v.data(), d, 1.0f, 3) == 6);
    CHECK(v[at(d, 4, 1, 1)] == 0.0f);
    CHECK(v[at(d, 9, 0, 0)] == 0.0f);
    CHECK(v[at(d, 0, 2, 2)] == 0.0f);
    CHECK(v[at(d, 3, 1, 1)] == 2.0f);
    CHECK(clusterCleanup(v.data(), d, 1.0f, 4) == 0);  // the two halves are 3 each

    std::vector<float> e(count(d), 1.0f);
    CHECK_THROWS_AS(clusterCleanup(e.data(), {10, 0, 3}, 1.0f, 1), Error);
    CHECK_THROWS_AS(clusterCleanup(e.data(), d, -1.0f, 1), Error);
    CHECK_THROWS_AS(clusterCleanup(e.data(), d, 1.0f, -1), Error);
    CHECK_THROWS_AS(clusterCleanup(nullptr, d, 1.0f, 1), Error);
}

TEST_CASE("clusterCleanup matches a brute-force flood fill on a random volume", "[filters]") {
    const Dims d = {61, 47, 38};
    Gauss g(99);
    std::vector<float> v(count(d));
    for (float& x : v) x = static_cast<float>(g());
    for (int64_t minVoxels : {1, 2, 5, 40}) {
        for (float floor : {1.0f, 1.6f}) {
            uint64_t keptRef = 0;
            const std::vector<float> ref = bruteClusters(v, d, floor, minVoxels, keptRef);
            std::vector<float> w = v;
            const uint64_t kept = clusterCleanup(w.data(), d, floor, minVoxels);
            INFO("min " << minVoxels << " floor " << floor);
            CHECK(kept == keptRef);
            CHECK(std::memcmp(w.data(), ref.data(), w.size() * sizeof(float)) == 0);
        }
    }
}

TEST_CASE("clusterCleanup labels one cluster filling a large volume without recursion", "[filters]") {
    const Dims d = {160, 160, 160};
    std::vector<float> v(count(d), 1.0f);
    // A negative wall at i = 80 splits the positive voxels into slabs of 80 and 79.
    for (int64_t k = 0; k < d[2]; ++k)
        for (int64_t j = 0; j < d[1]; ++j) v[at(d, 80, j, k)] = -1.0f;
    CHECK(clusterCleanup(v.data(), d, 0.5f, 1) == count(d));
    CHECK(clusterCleanup(v.data(), d, 0.5f, 160 * 160 * 79 + 1) == 160 * 160 * 80);
    CHECK(v[at(d, 0, 0, 0)] == 1.0f);
    CHECK(v[at(d, 80, 5, 5)] == 0.0f);
    CHECK(v[at(d, 159, 159, 159)] == 0.0f);
}

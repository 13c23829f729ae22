// Tests for the inference core: AR models (Yule–Walker, the exact whitening), the residual
// autocorrelation's bias correction, GLS, the distributions behind the thresholds and
// Benjamini–Hochberg, each against a closed form or a hand-computed table.
#include "boldcast/inference.h"

#include <catch2/catch.hpp>

#include <cmath>
#include <random>
#include <vector>

using namespace boldcast;

namespace {

using Matrix = std::vector<std::vector<double>>;  // row-major m[r][c]

Matrix lagMatrix(size_t n, size_t j) {
    Matrix d(n, std::vector<double>(n, 0.0));
    for (size_t s = 0; s < n; ++s)
        for (size_t t = 0; t < n; ++t)
            if ((s > t ? s - t : t - s) == j) d[s][t] = 1.0;
    return d;
}

Matrix multiply(const Matrix& a, const Matrix& b) {
    Matrix c(a.size(), std::vector<double>(b[0].size(), 0.0));
    for (size_t i = 0; i < a.size(); ++i)
        for (size_t k = 0; k < b.size(); ++k)
            for (size_t j = 0; j < b[0].size(); ++j) c[i][j] += a[i][k] * b[k][j];
    return c;
}

Matrix inverse(Matrix a) {
    const size_t n = a.size();
    Matrix inv(n, std::vector<double>(n, 0.0));
    for (size_t i = 0; i < n; ++i) inv[i][i] = 1.0;
    for (size_t c = 0; c < n; ++c) {
        size_t piv = c;
        for (size_t r = c + 1; r < n; ++r)
            if (std::fabs(a[r][c]) > std::fabs(a[piv][c])) piv = r;
        std::swap(a[c], a[piv]);
        std::swap(inv[c], inv[piv]);
        const double d = a[c][c];
        for (size_t k = 0; k < n; ++k) {
            a[c][k] /= d;
            inv[c][k] /= d;
        }
        for (size_t r = 0; r < n; ++r)
            if (r != c) {
                const double f = a[r][c];
                for (size_t k = 0; k < n; ++k) {
                    a[r][k] -= f * a[c][k];
                    inv[r][k] -= f * inv[c][k];
                }
            }
    }
    return inv;
}

// The n × n correlation matrix of the model's process.
Matrix correlationMatrix(const ArModel& m, size_t n) {
    const std::vector<double> r = arAutocorrelation(m, n);
    Matrix v(n, std::vector<double>(n));
    for (size_t s = 0; s < n; ++s)
        for (size_t t = 0; t < n; ++t) v[s][t] = r[s > t ? s - t : t - s];
    return v;
}

double trace(const Matrix& m) {
    double s = 0.0;
    for (size_t i = 0; i < m.size(); ++i) s += m[i][i];
    return s;
}

}  // namespace

TEST_CASE("Yule-Walker gives an AR(2)'s coefficients from its autocorrelations, and back", "[inference]") {
    const double phi1 = 0.5, phi2 = 0.3;
    const double rho1 = phi1 / (1.0 - phi2), rho2 = phi1 * rho1 + phi2;  // the Yule–Walker equations
    const ArModel m = yuleWalker({rho1, rho2});
    REQUIRE(m.order() == 2);
    CHECK(m.phi[0] == Approx(phi1).margin(1e-12));
    CHECK(m.phi[1] == Approx(phi2).margin(1e-12));
    CHECK(m.innovation == Approx(1.0 - phi1 * rho1 - phi2 * rho2).margin(1e-12));
    const std::vector<double> r = arAutocorrelation(m, 6);
    CHECK(r[1] == Approx(rho1).margin(1e-12));
    CHECK(r[2] == Approx(rho2).margin(1e-12));
    for (size_t k = 3; k <= 6; ++k) CHECK(r[k] == Approx(phi1 * r[k - 1] + phi2 * r[k - 2]).margin(1e-12));

    // AR(1): ρ^k in, φ = ρ out, and the higher orders are zero.
    const ArModel a1 = yuleWalker({0.6, 0.36, 0.216});
    REQUIRE(a1.order() == 3);
    CHECK(a1.phi[0] == Approx(0.6).margin(1e-12));
    CHECK(a1.phi[1] == Approx(0.0).margin(1e-12));
    CHECK(a1.phi[2] == Approx(0.0).margin(1e-12));
    CHECK(a1.innovation == Approx(1.0 - 0.36).margin(1e-12));

    // An explosive "estimate" is cut to the stationary order below it.
    const ArModel cut = yuleWalker({0.5, 0.999});
    CHECK(cut.order() == 1);
    CHECK(cut.phi[0] == Approx(0.5));
}

TEST_CASE("The AR whitening is exact: W V W' = I", "[inference]") {
    for (const std::vector<double>& rho : {std::vector<double>{0.45}, std::vector<double>{0.5 / 0.7, 0.5 * 0.5 / 0.7 + 0.3}}) {
        const ArModel m = yuleWalker(rho);
        const size_t n = 9;
        const Matrix v = correlationMatrix(m, n);
        // W V Wᵀ: whiten the columns of V, then the rows of the result.
        Matrix wv(n, std::vector<double>(n));
        std::vector<double> col(n), out(n);
        for (size_t c = 0; c < n; ++c) {
            for (size_t t = 0; t < n; ++t) col[t] = v[t][c];
            arWhiten(m, col.data(), out.data(), n);
            for (size_t t = 0; t < n; ++t) wv[t][c] = out[t];
        }
        for (size_t r = 0; r < n; ++r) {
            arWhiten(m, wv[r].data(), out.data(), n);
            for (size_t c = 0; c < n; ++c) CHECK(out[c] == Approx(r == c ? 1.0 : 0.0).margin(1e-10));
        }
    }
}

TEST_CASE("The residual autocorrelation's bias correction inverts its exact expectation", "[inference]") {
    // A small design: constant, linear drift, a boxcar. For noise covariance V = v0 I + v1 D1 + v2 D2,
    // E[rᵀ D_j r] = tr(R D_j R V) exactly (R = I - X X⁺, built here as an n × n matrix).
    const size_t n = 14;
    std::vector<std::vector<double>> X(3, std::vector<double>(n));
    for (size_t t = 0; t < n; ++t) {
        X[0][t] = 1.0;
        X[1][t] = static_cast<double>(t) / (n - 1) * 2.0 - 1.0;
        X[2][t] = (t / 4) % 2 ? 1.0 : 0.0;
    }
    Matrix xm(n, std::vector<double>(3));
    for (size_t t = 0; t < n; ++t)
        for (size_t c = 0; c < 3; ++c) xm[t][c] = X[c][t];
    Matrix xt(3, std::vector<double>(n));
    for (size_t t = 0; t < n; ++t)
        for (size_t c = 0; c < 3; ++c) xt[c][t] = X[c][t];
    const Matrix hat = multiply(multiply(xm, inverse(multiply(xt, xm))), xt);
    Matrix R(n, std::vector<double>(n));
    for (size_t s = 0; s < n; ++s)
        for (size_t t = 0; t < n; ++t) R[s][t] = (s == t ? 1.0 : 0.0) - hat[s][t];
    const double v[3] = {2.0, 0.7, 0.25};
    Matrix V(n, std::vector<double>(n, 0.0));
    for (size_t j = 0; j < 3; ++j) {
        const Matrix d = lagMatrix(n, j);
        for (size_t s = 0; s < n; ++s)
            for (size_t t = 0; t < n; ++t) V[s][t] += v[j] * d[s][t];
    }
    double a[3];
    for (size_t j = 0; j < 3; ++j) a[j] = trace(multiply(multiply(multiply(R, lagMatrix(n, j)), R), V));
    const ResidualAutocorrelation fix(X, 2);
    double rho[2];
    fix.correct(a, rho);
    CHECK(rho[0] == Approx(0.7 / 2.0).margin(1e-10));
    CHECK(rho[1] == Approx(0.25 / 2.0).margin(1e-10));
    // The uncorrected ratio is biased (the fit's residuals are anticorrelated).
    CHECK(a[1] / a[0] / 2.0 < 0.7 / 2.0 - 0.05);
}

TEST_CASE("The AR(1) estimate of synthetic AR(1) series matches the closed form", "[inference]") {
    // 400 series of 200 samples, AR(1) with ρ = 0.4, through an OLS fit of constant + linear + block.
    const size_t n = 200, series = 400;
    const double rho = 0.4;
    std::vector<std::vector<double>> X(3, std::vector<double>(n));
    for (size_t t = 0; t < n; ++t) {
        X[0][t] = 1.0;
        X[1][t] = static_cast<double>(t) / (n - 1) * 2.0 - 1.0;
        X[2][t] = (t / 10) % 2 ? 1.0 : 0.0;
    }
    const ResidualAutocorrelation fix(X, 1);
    // The OLS residual projector, by Gram–Schmidt of X.
    std::vector<std::vector<double>> Q;
    for (const auto& c : X) {
        std::vector<double> q = c;
        for (const auto& e : Q) {
            double d = 0.0;
            for (size_t t = 0; t < n; ++t) d += q[t] * e[t];
            for (size_t t = 0; t < n; ++t) q[t] -= d * e[t];
        }
        double norm = 0.0;
        for (double x : q) norm += x * x;
        for (double& x : q) x /= std::sqrt(norm);
        Q.push_back(q);
    }
    std::mt19937_64 rng(7);
    std::normal_distribution<double> g(0.0, 1.0);
    double raw = 0.0, corrected = 0.0;
    std::vector<float> r(n);
    for (size_t s = 0; s < series; ++s) {
        std::vector<double> y(n);
        y[0] = g(rng);
        for (size_t t = 1; t < n; ++t) y[t] = rho * y[t - 1] + std::sqrt(1.0 - rho * rho) * g(rng);
        for (const auto& e : Q) {
            double d = 0.0;
            for (size_t t = 0; t < n; ++t) d += y[t] * e[t];
            for (size_t t = 0; t < n; ++t) y[t] -= d * e[t];
        }
        for (size_t t = 0; t < n; ++t) r[t] = static_cast<float>(y[t]);
        double a[2], est[1];
        lagSums(r.data(), n, 1, a);
        fix.correct(a, est);
        raw += a[1] / (2.0 * a[0]);
        corrected += est[0];
    }
    raw /= series;
    corrected /= series;
    // The sample lag-1 autocorrelation's sampling SD is about sqrt((1 - ρ²)/n) = 0.065 per series,
    // 0.0032 over 400; the bias-corrected mean is within 4 of those of ρ, and the raw one is not.
    CHECK(corrected == Approx(rho).margin(0.013));
    CHECK(raw < rho - 0.02);
}

TEST_CASE("GLS through the whitening equals the closed form", "[inference]") {
    const size_t n = 11;
    std::vector<std::vector<double>> X(3, std::vector<double>(n));
    std::vector<float> y(n);
    for (size_t t = 0; t < n; ++t) {
        X[0][t] = std::sin(0.7 * static_cast<double>(t));
        X[1][t] = 1.0;
        X[2][t] = static_cast<double>(t) - 5.0;
        y[t] = static_cast<float>(3.0 * X[0][t] + 10.0 + 0.2 * X[2][t] + std::cos(1.9 * static_cast<double>(t) + 0.3));
    }
    const ArModel m = yuleWalker({0.6});
    const GlsFit gls(X, 1, m);
    GlsFit::Result res;
    std::vector<double> w;
    gls.fit(y.data(), res, w);

    const Matrix vinv = inverse(correlationMatrix(m, n));
    Matrix xm(n, std::vector<double>(3)), xt(3, std::vector<double>(n)), ym(n, std::vector<double>(1));
    for (size_t t = 0; t < n; ++t) {
        ym[t][0] = y[t];
        for (size_t c = 0; c < 3; ++c) xm[t][c] = xt[c][t] = X[c][t];
    }
    const Matrix xtvinv = multiply(xt, vinv);
    const Matrix cov = inverse(multiply(xtvinv, xm));
    const Matrix beta = multiply(cov, multiply(xtvinv, ym));
    Matrix resid(n, std::vector<double>(1));
    const Matrix fitted = multiply(xm, beta);
    for (size_t t = 0; t < n; ++t) resid[t][0] = ym[t][0] - fitted[t][0];
    Matrix rt(1, std::vector<double>(n));
    for (size_t t = 0; t < n; ++t) rt[0][t] = resid[t][0];
    const double sigma2 = multiply(multiply(rt, vinv), resid)[0][0] / static_cast<double>(n - 3);
    for (size_t c = 0; c < 3; ++c) CHECK(res.beta[c] == Approx(beta[c][0]).epsilon(1e-9));
    CHECK(res.sigma2 == Approx(sigma2).epsilon(1e-8));
    CHECK(res.t[0] == Approx(beta[0][0] / std::sqrt(sigma2 * cov[0][0])).epsilon(1e-8));
    CHECK(gls.dof() == 8.0);

    // The null residual: the whitened series less its projection on the whitened nuisance columns,
    // so it is orthogonal to them.
    std::vector<double> e(n), wc(n);
    gls.nullResidual(w.data(), e.data());
    for (size_t c = 1; c < 3; ++c) {
        arWhiten(m, X[c].data(), wc.data(), n);
        double d = 0.0;
        for (size_t t = 0; t < n; ++t) d += e[t] * wc[t];
        CHECK(d == Approx(0.0).margin(1e-9));
    }
}

TEST_CASE("The distributions match their closed forms", "[inference]") {
    CHECK(studentTwoSided(1.0, 1.0) == Approx(0.5).epsilon(1e-12));  // Cauchy: P(|T| > 1) = 1/2
    for (double t : {0.3, 1.5, 4.0})  // dof 2: P(|T| > t) = 1 - t / sqrt(2 + t²)
        CHECK(studentTwoSided(t, 2.0) == Approx(1.0 - t / std::sqrt(2.0 + t * t)).epsilon(1e-12));
    CHECK(studentTwoSided(2.228, 10.0) == Approx(0.05).epsilon(1e-3));  // the table's t(0.975, 10)
    CHECK(studentTwoSided(3.291, 1e6) == Approx(0.001).epsilon(2e-3));  // the normal's 3.291
    CHECK(studentTwoSidedCut(0.05, 10.0) == Approx(2.2281388).epsilon(1e-7));
    for (double x : {0.5, 3.0, 40.0}) {
        CHECK(chiSquareUpperTail(x, 2.0) == Approx(std::exp(-x / 2.0)).epsilon(1e-12));
        CHECK(chiSquareUpperTail(x, 1.0) == Approx(std::erfc(std::sqrt(x / 2.0))).epsilon(1e-10));
    }
    CHECK(chiSquareUpperCut(0.05, 10.0) == Approx(18.307038).epsilon(1e-7));  // the table's χ²(0.95, 10)
    CHECK(normalUpperTail(3.1) == Approx(0.000967603).epsilon(1e-6));
    CHECK(normalUpperCut(0.000967603) == Approx(3.1).epsilon(1e-6));
    CHECK_THROWS(studentTwoSidedCut(0.0, 10.0));
    CHECK_THROWS(chiSquareUpperCut(1.0, 10.0));
}

TEST_CASE("Benjamini-Hochberg against a hand-computed table", "[inference]") {
    // 25 p-values (Benjamini & Hochberg's procedure as McDonald's Handbook tabulates it). q = 0.25:
    // k·q/m = 0.01·k; p_(6) = 0.060 <= 0.06 is the largest that passes (p_(3) and p_(4) fail their
    // own rows but lie below it), so six are discoveries. q = 0.05: only p_(1) = 0.001 <= 0.002.
    const std::vector<double> p = {0.205, 0.001, 0.039, 0.008, 0.041, 0.042, 0.060, 0.074, 0.212, 0.216, 0.222, 0.251, 0.269,
                                   0.275, 0.340, 0.341, 0.384, 0.569, 0.594, 0.696, 0.762, 0.940, 0.942, 0.975, 0.986};
    CHECK(benjaminiHochbergCut(p, 0.25) == 0.060);
    CHECK(benjaminiHochbergCut(p, 0.05) == 0.001);
    CHECK(benjaminiHochbergCut(p, 0.0001) == -1.0);
    CHECK(benjaminiHochbergCut({}, 0.05) == -1.0);
}

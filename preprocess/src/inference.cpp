// Inference for `boldcast prep` (see boldcast/inference.h and docs/prep.md, "Inference").
#include "boldcast/inference.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "boldcast/error.h"
#include "least_squares.h"

namespace boldcast {

namespace {

[[noreturn]] void fail(const char* fn, const std::string& what) { throw Error(std::string(fn) + ": " + what); }

// Symmetric positive definite inverse by Cholesky (p small); throws when not positive definite.
std::vector<double> spdInverse(const std::vector<double>& a, size_t p, const char* fn) {
    std::vector<double> L(p * p, 0.0);
    for (size_t i = 0; i < p; ++i)
        for (size_t j = 0; j <= i; ++j) {
            double s = a[i * p + j];
            for (size_t k = 0; k < j; ++k) s -= L[i * p + k] * L[j * p + k];
            if (i == j) {
                if (!(s > 0.0)) fail(fn, "the whitened design is rank deficient (column " + std::to_string(i) + ")");
                L[i * p + i] = std::sqrt(s);
            } else {
                L[i * p + j] = s / L[j * p + j];
            }
        }
    return inverseFromCholesky(L, p);
}

// The pseudo-inverse (XᵀX)⁻¹Xᵀ of columns X[first..last) (each n values), row-major (cols × n).
std::vector<double> pseudoInverse(const std::vector<std::vector<double>>& X, size_t first, size_t last, size_t n,
                                  std::vector<double>* gramOut, std::vector<double>* inverseOut, const char* fn) {
    const size_t p = last - first;
    std::vector<double> gram(p * p);
    for (size_t a = 0; a < p; ++a)
        for (size_t b = 0; b <= a; ++b) {
            double s = 0.0;
            for (size_t t = 0; t < n; ++t) s += X[first + a][t] * X[first + b][t];
            gram[a * p + b] = gram[b * p + a] = s;
        }
    const std::vector<double> inv = spdInverse(gram, p, fn);
    std::vector<double> pinv(p * n, 0.0);
    for (size_t a = 0; a < p; ++a)
        for (size_t b = 0; b < p; ++b) {
            const double w = inv[a * p + b];
            const std::vector<double>& col = X[first + b];
            for (size_t t = 0; t < n; ++t) pinv[a * n + t] += w * col[t];
        }
    if (gramOut) *gramOut = gram;
    if (inverseOut) *inverseOut = inv;
    return pinv;
}

// (D_j v)_t = v_{t-j} + v_{t+j} (j > 0), v (j = 0).
void applyLag(const std::vector<double>& v, int j, std::vector<double>& out) {
    const size_t n = v.size();
    out.assign(n, 0.0);
    if (j == 0) {
        out = v;
        return;
    }
    const size_t s = static_cast<size_t>(j);
    for (size_t t = 0; t < n; ++t) {
        if (t >= s) out[t] += v[t - s];
        if (t + s < n) out[t] += v[t + s];
    }
}

double dot(const std::vector<double>& a, const std::vector<double>& b) {
    double s = 0.0;
    for (size_t i = 0; i < a.size(); ++i) s += a[i] * b[i];
    return s;
}

// Continued fraction of the incomplete beta function (modified Lentz).
double betaContinuedFraction(double a, double b, double x) {
    const double tiny = 1e-300;
    double c = 1.0, d = 1.0 - (a + b) * x / (a + 1.0);
    if (std::fabs(d) < tiny) d = tiny;
    d = 1.0 / d;
    double h = d;
    for (int m = 1; m <= 10000; ++m) {
        const double m2 = 2.0 * m;
        double aa = m * (b - m) * x / ((a + m2 - 1.0) * (a + m2));
        d = 1.0 + aa * d;
        if (std::fabs(d) < tiny) d = tiny;
        c = 1.0 + aa / c;
        if (std::fabs(c) < tiny) c = tiny;
        d = 1.0 / d;
        h *= d * c;
        aa = -(a + m) * (a + b + m) * x / ((a + m2) * (a + m2 + 1.0));
        d = 1.0 + aa * d;
        if (std::fabs(d) < tiny) d = tiny;
        c = 1.0 + aa / c;
        if (std::fabs(c) < tiny) c = tiny;
        d = 1.0 / d;
        const double del = d * c;
        h *= del;
        if (std::fabs(del - 1.0) < 1e-15) break;
    }
    return h;
}

// The regularized incomplete beta I_x(a, b).
double incompleteBeta(double a, double b, double x) {
    if (x <= 0.0) return 0.0;
    if (x >= 1.0) return 1.0;
    const double lnFront = std::lgamma(a + b) - std::lgamma(a) - std::lgamma(b) + a * std::log(x) + b * std::log1p(-x);
    const double front = std::exp(lnFront);
    if (x < (a + 1.0) / (a + b + 2.0)) return front * betaContinuedFraction(a, b, x) / a;
    return 1.0 - front * betaContinuedFraction(b, a, 1.0 - x) / b;
}

// The regularized upper incomplete gamma Q(a, x): series below a + 1, continued fraction above.
double upperIncompleteGamma(double a, double x) {
    if (x <= 0.0) return 1.0;
    const double lnFront = -x + a * std::log(x) - std::lgamma(a);
    if (x < a + 1.0) {
        double ap = a, sum = 1.0 / a, del = sum;
        for (int n = 0; n < 100000; ++n) {
            ap += 1.0;
            del *= x / ap;
            sum += del;
            if (std::fabs(del) < std::fabs(sum) * 1e-16) break;
        }
        return std::max(0.0, 1.0 - sum * std::exp(lnFront));
    }
    const double tiny = 1e-300;
    double b = x + 1.0 - a, c = 1.0 / tiny, d = 1.0 / b, h = d;
    for (int i = 1; i < 100000; ++i) {
        const double an = -i * (i - a);
        b += 2.0;
        d = an * d + b;
        if (std::fabs(d) < tiny) d = tiny;
        c = b + an / c;
        if (std::fabs(c) < tiny) c = tiny;
        d = 1.0 / d;
        const double del = d * c;
        h *= del;
        if (std::fabs(del - 1.0) < 1e-16) break;
    }
    return std::exp(lnFront) * h;
}

// The x in [0, ∞) where the decreasing upper tail `tail` equals p, by bisection (to ~1e-12).
template <class Tail>
double invertTail(const Tail& tail, double p, double lo, const char* fn) {
    if (!(p > 0.0 && p < 1.0)) fail(fn, "p = " + std::to_string(p) + ": must lie in (0, 1)");
    double hi = std::max(1.0, lo + 1.0);
    while (tail(hi) > p) {
        hi *= 2.0;
        if (hi > 1e12) fail(fn, "no cut below 1e12 for p = " + std::to_string(p));
    }
    for (int i = 0; i < 200 && hi - lo > 1e-12 * std::max(1.0, hi); ++i) {
        const double mid = 0.5 * (lo + hi);
        (tail(mid) > p ? lo : hi) = mid;
    }
    return 0.5 * (lo + hi);
}

}  // namespace

ArModel yuleWalker(const std::vector<double>& rho) {
    ArModel m;
    m.prediction = {1.0};
    std::vector<double> a;
    double e = 1.0;
    for (size_t k = 1; k <= rho.size(); ++k) {
        double acc = rho[k - 1];
        for (size_t j = 1; j < k; ++j) acc -= a[j - 1] * rho[k - j - 1];
        const double kappa = acc / e;
        if (!std::isfinite(kappa) || std::fabs(kappa) >= 0.99) break;  // the order stops where it would not be stationary
        std::vector<double> next(k);
        for (size_t j = 1; j < k; ++j) next[j - 1] = a[j - 1] - kappa * a[k - j - 1];
        next[k - 1] = kappa;
        a = next;
        e *= 1.0 - kappa * kappa;
        m.partial.push_back(a);
        m.prediction.push_back(e);
    }
    m.phi = a;
    m.innovation = e;
    return m;
}

std::vector<double> arAutocorrelation(const ArModel& model, size_t maxLag) {
    const size_t p = model.phi.size();
    std::vector<double> r(maxLag + 1, 0.0);
    r[0] = 1.0;
    // ρ_k from the reflection coefficients (Levinson's recursion read backwards), then the AR recursion.
    for (size_t k = 1; k <= std::min(p, maxLag); ++k) {
        const double kappa = model.partial[k - 1][k - 1];
        double v = kappa * model.prediction[k - 1];
        for (size_t j = 1; j < k; ++j) v += model.partial[k - 2][j - 1] * r[k - j];
        r[k] = v;
    }
    for (size_t m = p + 1; m <= maxLag; ++m) {
        double v = 0.0;
        for (size_t k = 1; k <= p; ++k) v += model.phi[k - 1] * r[m - k];
        r[m] = v;
    }
    return r;
}

void arWhiten(const ArModel& model, const double* x, double* out, size_t n) {
    const size_t p = model.phi.size();
    const double scale = 1.0 / std::sqrt(model.innovation);
    // Backwards, so that in place every x_{t-k} read is still the input.
    for (size_t t = n; t-- > 0;) {
        double v = x[t];
        if (t >= p) {
            for (size_t k = 1; k <= p; ++k) v -= model.phi[k - 1] * x[t - k];
            out[t] = v * scale;
        } else {
            for (size_t k = 1; k <= t; ++k) v -= model.partial[t - 1][k - 1] * x[t - k];
            out[t] = v / std::sqrt(model.prediction[t]);
        }
    }
}

void lagSums(const float* x, size_t n, int maxLag, double* a) {
    for (int j = 0; j <= maxLag; ++j) {
        const size_t s = static_cast<size_t>(j);
        double sum = 0.0;
        for (size_t t = 0; t + s < n; ++t) sum += static_cast<double>(x[t]) * x[t + s];
        a[j] = j == 0 ? sum : 2.0 * sum;
    }
}

ResidualAutocorrelation::ResidualAutocorrelation(const std::vector<std::vector<double>>& X, int order) : order_(order) {
    const char* fn = "ResidualAutocorrelation";
    if (order < 1) fail(fn, "order = " + std::to_string(order) + ": must be >= 1");
    if (X.empty()) fail(fn, "the design has no columns");
    const size_t n = X[0].size();
    if (n <= X.size() + static_cast<size_t>(order)) fail(fn, std::to_string(n) + " time points: too few for the design and the order");
    // Q: the columns orthonormalized (modified Gram–Schmidt, twice).
    std::vector<std::vector<double>> Q;
    for (const std::vector<double>& col : X) {
        std::vector<double> q = col;
        for (int pass = 0; pass < 2; ++pass)
            for (const std::vector<double>& e : Q) {
                const double d = dot(q, e);
                for (size_t t = 0; t < n; ++t) q[t] -= d * e[t];
            }
        const double norm = std::sqrt(dot(q, q));
        if (!(norm > 1e-9 * std::sqrt(dot(col, col)))) fail(fn, "the design is rank deficient");
        for (double& v : q) v /= norm;
        Q.push_back(std::move(q));
    }
    const size_t lags = static_cast<size_t>(order) + 1, cols = Q.size();
    // DQ[i][c] = D_i q_c; QDQ[i][c·cols + d] = q_cᵀ D_i q_d.
    std::vector<std::vector<std::vector<double>>> DQ(lags, std::vector<std::vector<double>>(cols));
    std::vector<std::vector<double>> QDQ(lags, std::vector<double>(cols * cols));
    for (size_t i = 0; i < lags; ++i)
        for (size_t c = 0; c < cols; ++c) {
            applyLag(Q[c], static_cast<int>(i), DQ[i][c]);
            for (size_t d = 0; d < cols; ++d) QDQ[i][c * cols + d] = dot(Q[d], DQ[i][c]);
        }
    // m_ij = tr(R D_i R D_j) = tr(D_i D_j) - 2 Σ_c (D_i q_c)·(D_j q_c) + Σ_cd (q_cᵀD_i q_d)(q_cᵀD_j q_d).
    std::vector<double> M(lags * lags);
    for (size_t i = 0; i < lags; ++i)
        for (size_t j = 0; j < lags; ++j) {
            double m = i != j ? 0.0 : i == 0 ? static_cast<double>(n) : 2.0 * static_cast<double>(n - i);
            for (size_t c = 0; c < cols; ++c) m -= 2.0 * dot(DQ[i][c], DQ[j][c]);
            for (size_t cd = 0; cd < cols * cols; ++cd) m += QDQ[i][cd] * QDQ[j][cd];
            M[i * lags + j] = m;
        }
    // Gauss–Jordan with partial pivoting (the system is small and well conditioned for n >> p).
    std::vector<double> A = M;
    inverse_.assign(lags * lags, 0.0);
    for (size_t i = 0; i < lags; ++i) inverse_[i * lags + i] = 1.0;
    for (size_t c = 0; c < lags; ++c) {
        size_t piv = c;
        for (size_t r = c + 1; r < lags; ++r)
            if (std::fabs(A[r * lags + c]) > std::fabs(A[piv * lags + c])) piv = r;
        if (!(std::fabs(A[piv * lags + c]) > 0.0)) fail(fn, "the bias system is singular");
        for (size_t k = 0; k < lags; ++k) {
            std::swap(A[c * lags + k], A[piv * lags + k]);
            std::swap(inverse_[c * lags + k], inverse_[piv * lags + k]);
        }
        const double d = A[c * lags + c];
        for (size_t k = 0; k < lags; ++k) {
            A[c * lags + k] /= d;
            inverse_[c * lags + k] /= d;
        }
        for (size_t r = 0; r < lags; ++r) {
            if (r == c) continue;
            const double f = A[r * lags + c];
            for (size_t k = 0; k < lags; ++k) {
                A[r * lags + k] -= f * A[c * lags + k];
                inverse_[r * lags + k] -= f * inverse_[c * lags + k];
            }
        }
    }
}

void ResidualAutocorrelation::correct(const double* a, double* rho) const {
    const size_t lags = static_cast<size_t>(order_) + 1;
    double v[64];
    for (size_t i = 0; i < lags; ++i) {
        double s = 0.0;
        for (size_t j = 0; j < lags; ++j) s += inverse_[i * lags + j] * a[j];
        v[i] = s;
    }
    for (size_t i = 1; i < lags; ++i) rho[i - 1] = v[0] > 0.0 ? v[i] / v[0] : 0.0;
}

GlsFit::GlsFit(const std::vector<std::vector<double>>& X, size_t tasks, const ArModel& model)
    : n_(X.empty() ? 0 : X[0].size()), p_(X.size()), tasks_(tasks), model_(model) {
    const char* fn = "GlsFit";
    if (p_ == 0 || tasks_ > p_) fail(fn, std::to_string(p_) + " columns, " + std::to_string(tasks_) + " tasks");
    if (n_ <= p_) fail(fn, std::to_string(n_) + " time points for " + std::to_string(p_) + " columns");
    std::vector<std::vector<double>> W(p_, std::vector<double>(n_));
    for (size_t c = 0; c < p_; ++c) {
        if (X[c].size() != n_) fail(fn, "column " + std::to_string(c) + " has " + std::to_string(X[c].size()) + " values");
        arWhiten(model_, X[c].data(), W[c].data(), n_);
    }
    std::vector<double> inv;
    pinv_ = pseudoInverse(W, 0, p_, n_, &gram_, &inv, fn);
    invDiag_.resize(tasks_);
    for (size_t k = 0; k < tasks_; ++k) invDiag_[k] = inv[k * p_ + k];
    if (tasks_ < p_) {
        nullPinv_ = pseudoInverse(W, tasks_, p_, n_, nullptr, nullptr, fn);
        for (size_t c = tasks_; c < p_; ++c) nullX_.insert(nullX_.end(), W[c].begin(), W[c].end());
    }
}

void GlsFit::fit(const float* y, Result& out, std::vector<double>& whitened) const {
    whitened.resize(n_);
    for (size_t t = 0; t < n_; ++t) whitened[t] = y[t];
    arWhiten(model_, whitened.data(), whitened.data(), n_);
    double yy = 0.0;
    for (size_t t = 0; t < n_; ++t) yy += whitened[t] * whitened[t];
    fitWhitened(whitened.data(), yy, out);
}

void GlsFit::fitWhitened(const double* wy, double yy, Result& out) const {
    const size_t p = p_, n = n_;
    out.beta.assign(p, 0.0);
    out.t.resize(tasks_);
    for (size_t a = 0; a < p; ++a) {
        const double* row = &pinv_[a * n];
        double s = 0.0;
        for (size_t t = 0; t < n; ++t) s += row[t] * wy[t];
        out.beta[a] = s;
    }
    out.sigma2 = residualVariance(out.beta.data(), gram_.data(), p, yy, n - p);
    taskTValues(out.beta.data(), out.sigma2, invDiag_.data(), tasks_, out.t.data());
}

void GlsFit::nullResidual(const double* wy, double* residual) const {
    const size_t n = n_, q = p_ - tasks_;
    for (size_t t = 0; t < n; ++t) residual[t] = wy[t];
    for (size_t a = 0; a < q; ++a) {
        const double* row = &nullPinv_[a * n];
        double b = 0.0;
        for (size_t t = 0; t < n; ++t) b += row[t] * wy[t];
        const double* col = &nullX_[a * n];
        for (size_t t = 0; t < n; ++t) residual[t] -= b * col[t];
    }
}

double normalUpperTail(double z) { return 0.5 * std::erfc(z / std::sqrt(2.0)); }

double studentTwoSided(double t, double dof) {
    if (!(dof > 0.0)) fail("studentTwoSided", "dof = " + std::to_string(dof) + ": must be > 0");
    if (std::isnan(t)) return std::numeric_limits<double>::quiet_NaN();
    if (std::isinf(t)) return 0.0;
    return incompleteBeta(0.5 * dof, 0.5, dof / (dof + t * t));
}

double chiSquareUpperTail(double x, double dof) {
    if (!(dof > 0.0)) fail("chiSquareUpperTail", "dof = " + std::to_string(dof) + ": must be > 0");
    if (std::isnan(x)) return std::numeric_limits<double>::quiet_NaN();
    return upperIncompleteGamma(0.5 * dof, 0.5 * std::max(x, 0.0));
}

double studentTwoSidedCut(double p, double dof) {
    return invertTail([dof](double c) { return studentTwoSided(c, dof); }, p, 0.0, "studentTwoSidedCut");
}

double chiSquareUpperCut(double p, double dof) {
    return invertTail([dof](double c) { return chiSquareUpperTail(c, dof); }, p, 0.0, "chiSquareUpperCut");
}

double normalUpperCut(double p) {
    if (!(p > 0.0 && p < 1.0)) fail("normalUpperCut", "p = " + std::to_string(p) + ": must lie in (0, 1)");
    double lo = -40.0, hi = 40.0;
    for (int i = 0; i < 200; ++i) {
        const double mid = 0.5 * (lo + hi);
        (normalUpperTail(mid) > p ? lo : hi) = mid;
    }
    return 0.5 * (lo + hi);
}

double benjaminiHochbergCut(std::vector<double> p, double q) {
    std::sort(p.begin(), p.end());
    const double m = static_cast<double>(p.size());
    for (size_t k = p.size(); k-- > 0;)
        if (p[k] <= static_cast<double>(k + 1) * q / m) return p[k];
    return -1.0;
}

}  // namespace boldcast

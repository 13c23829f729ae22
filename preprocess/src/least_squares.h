// The small dense pieces the GLM fits share (design.cpp's OLS, inference.cpp's GLS): the
// normal equations' inverse from a Cholesky factor, and the residual variance and t values
// from the betas.
#pragma once

#include <cmath>
#include <cstddef>
#include <limits>
#include <vector>

namespace boldcast {

// L: p × p, row-major, lower triangular with a positive diagonal. Returns the symmetric inverse of
// L Lᵀ as L⁻ᵀ L⁻¹, row-major.
inline std::vector<double> inverseFromCholesky(const std::vector<double>& L, size_t p) {
    std::vector<double> Linv(p * p, 0.0);
    for (size_t c = 0; c < p; ++c)
        for (size_t r = c; r < p; ++r) {
            double s = r == c ? 1.0 : 0.0;
            for (size_t m = c; m < r; ++m) s -= L[r * p + m] * Linv[m * p + c];
            Linv[r * p + c] = s / L[r * p + r];
        }
    std::vector<double> inv(p * p, 0.0);
    for (size_t a = 0; a < p; ++a)
        for (size_t b = 0; b <= a; ++b) {
            double s = 0.0;
            for (size_t m = a; m < p; ++m) s += Linv[m * p + a] * Linv[m * p + b];
            inv[a * p + b] = inv[b * p + a] = s;
        }
    return inv;
}

// σ² = (|y|² - βᵀGβ) / dof: exact at the least-squares solution (G = XᵀX, p × p), so the residual
// is never formed. Rounding below 0 is held at 0; a NaN (NaN input) stays NaN.
inline double residualVariance(const double* beta, const double* gram, size_t p, double yy, size_t dof) {
    double fitSS = 0.0;
    for (size_t a = 0; a < p; ++a) {
        double row = 0.0;
        for (size_t b = 0; b < p; ++b) row += gram[a * p + b] * beta[b];
        fitSS += beta[a] * row;
    }
    double rss = yy - fitSS;
    if (rss < 0.0) rss = 0.0;
    return rss / static_cast<double>(dof);
}

// t_k = β_k / sqrt(σ²·[(XᵀX)⁻¹]_kk) for the first `tasks` columns. A perfect fit (σ² = 0) gives
// ±inf, or 0 where β is 0 too (a constant voxel); NaN propagates.
inline void taskTValues(const double* beta, double sigma2, const double* invDiag, size_t tasks, double* t) {
    for (size_t k = 0; k < tasks; ++k) {
        const double se2 = sigma2 * invDiag[k];
        const double b = beta[k];
        t[k] = se2 == 0.0 ? (b == 0.0 ? 0.0 : std::copysign(std::numeric_limits<double>::infinity(), b)) : b / std::sqrt(se2);
    }
}

}  // namespace boldcast

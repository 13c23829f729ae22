// (L Lᵀ)⁻¹ from a lower Cholesky factor, for the small normal-equation systems of the GLM fits
// (design.cpp's OLS, inference.cpp's GLS).
#pragma once

#include <cstddef>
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

}  // namespace boldcast

// Inference for `boldcast prep` (docs/prep.md, "Inference"): the noise's autocorrelation,
// prewhitening (GLS), the distributions the thresholds come from, and Benjamini–Hochberg.
//
// Conventions. A noise series is stationary with marginal variance 1 (correlations, not
// covariances): the AR(p) model x_t = Σ_k φ_k x_{t-k} + e_t has innovation variance
// `innovation` = 1 - Σ φ_k ρ_k < 1. Lag matrices D_0 = I and, for j > 0, D_j with ones where
// |s - t| = j (both sides), so that rᵀD_j r = 2 Σ_t r_t r_{t+j}.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace boldcast {

// An AR(p) model of a series of unit variance. phi[k-1] = φ_k; partial[k-1] = the order-k
// model's coefficients (Levinson's intermediate orders) and prediction[k] = the order-k
// one-step prediction error variance (prediction[0] = 1), which the exact whitening of the
// first p samples uses.
struct ArModel {
    std::vector<double> phi;
    std::vector<std::vector<double>> partial;
    std::vector<double> prediction;
    double innovation = 1.0;
    int order() const { return static_cast<int>(phi.size()); }
};

// Yule–Walker by Levinson–Durbin from autocorrelations rho[0..p-1] = ρ_1..ρ_p. The order is cut
// where a reflection coefficient reaches |κ| ≥ 0.99 (or a non-finite value appears), so the model
// is always stationary: the AR(p) fit to a noisy correlation estimate can be explosive.
ArModel yuleWalker(const std::vector<double>& rho);

// The autocorrelations ρ_0..ρ_maxLag of the AR model's process (ρ_0 = 1).
std::vector<double> arAutocorrelation(const ArModel& model, size_t maxLag);

// Exact whitening: out = W x with W V Wᵀ = I, V the process's n × n correlation matrix. Rows
// t ≥ p are the innovations (x_t - Σ φ_k x_{t-k}) / sqrt(innovation); rows t < p those of the
// order-t model (Prais–Winsten for AR(1): sqrt(1 - φ²) x_0). in-place is allowed.
void arWhiten(const ArModel& model, const double* x, double* out, size_t n);

// Sample lag sums of a series: a[j] = xᵀ D_j x for j = 0..maxLag.
void lagSums(const float* x, size_t n, int maxLag, double* a);

// The bias of residual autocorrelations (Worsley et al. 2002, fmristat): residuals r = R y of a
// least-squares fit, R = I - X X⁺, have E[rᵀD_j r] = Σ_i tr(R D_j R D_i) v_i when the noise's
// covariance is Σ_i v_i D_i (lags 0..p). This solves that (p+1)-system for v, so the
// correlations it returns are those of the noise, not of its residuals (which a design with drift
// terms pushes toward negative values). O(n·p·columns) to build; no n × n matrix is formed.
class ResidualAutocorrelation {
public:
    // X: the fitted design's columns (each n values), full column rank. order >= 1.
    ResidualAutocorrelation(const std::vector<std::vector<double>>& X, int order);
    // a[0..order]: the residual lag sums; rho[0..order-1]: the noise's ρ_1..ρ_p (0 when a[0] is 0).
    void correct(const double* a, double* rho) const;
    int order() const { return order_; }

private:
    int order_;
    std::vector<double> inverse_;  // (p+1)² of the system's inverse
};

// Generalized least squares through the AR model's whitening: β = (XᵀV⁻¹X)⁻¹XᵀV⁻¹y, the residual
// variance σ² (marginal: V has a unit diagonal) with n - columns degrees of freedom, and the t of
// each of the first `tasks` columns. Built once per AR model (prep shares one per AR(1) bin).
class GlsFit {
public:
    GlsFit(const std::vector<std::vector<double>>& X, size_t tasks, const ArModel& model);
    struct Result {
        std::vector<double> beta;
        double sigma2 = 0.0;
        std::vector<double> t;
    };
    // y: n values. whitened: scratch of n doubles; it holds W y after the call.
    void fit(const float* y, Result& out, std::vector<double>& whitened) const;
    // The t of each task column for an already whitened series wy whose squared norm is yy.
    void fitWhitened(const double* wy, double yy, Result& out) const;
    // The residual of the whitened series against the columns from `firstNuisance` on (the model
    // without its task columns): what a sign-flip permutation under the null reshuffles.
    void nullResidual(const double* wy, double* residual) const;
    size_t columns() const { return p_; }
    size_t timepoints() const { return n_; }
    double dof() const { return static_cast<double>(n_ - p_); }
    const ArModel& model() const { return model_; }

private:
    size_t n_, p_, tasks_;
    ArModel model_;
    std::vector<double> pinv_;       // p × n, of the whitened design
    std::vector<double> gram_;       // p × p, whitened XᵀX
    std::vector<double> invDiag_;    // diag of its inverse (tasks)
    std::vector<double> nullPinv_;   // (p - tasks) × n, the whitened nuisance columns' pseudo-inverse
    std::vector<double> nullX_;      // (p - tasks) × n, the whitened nuisance columns
};

// Distributions. Upper tails are P(X > x).
double normalUpperTail(double z);
double studentTwoSided(double t, double dof);      // P(|T| > |t|)
double chiSquareUpperTail(double x, double dof);   // dof > 0, real
// The cut c with studentTwoSided(c, dof) = p, and chiSquareUpperTail(c, dof) = p; p in (0, 1).
double studentTwoSidedCut(double p, double dof);
double chiSquareUpperCut(double p, double dof);
double normalUpperCut(double p);

// Benjamini–Hochberg: the largest p-value p_(k) with p_(k) <= k·q/m among the m values, or -1
// when none passes (then nothing is significant). Every p <= the result is a discovery.
double benjaminiHochbergCut(std::vector<double> p, double q);

}  // namespace boldcast

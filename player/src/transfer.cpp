// Opacity transfer functions: the seed's Gaussian, piecewise-linear tables,
// the presets, the --tf grammar, and the prefix-count table for empty-space skipping.
#include "boldcast/transfer.h"
#include "boldcast/text.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>

#include "boldcast/error.h"

namespace boldcast {
namespace {

using shared::kTfSize;

// x of table entry i (entry 0 at the window's low end, the last at its high end).
double entryX(int i) { return static_cast<double>(i) / static_cast<double>(kTfSize - 1); }


std::vector<std::string> split(const std::string& s, char sep) {
    std::vector<std::string> out;
    size_t start = 0;
    for (;;) {
        const size_t p = s.find(sep, start);
        out.push_back(s.substr(start, p == std::string::npos ? std::string::npos : p - start));
        if (p == std::string::npos) break;
        start = p + 1;
    }
    return out;
}

// A finite number filling the whole of `t` (surrounding blanks allowed).
bool parseNumber(const std::string& t, double& out) {
    const std::string s = trimmed(t);
    if (s.empty()) return false;
    char* end = nullptr;
    errno = 0;
    const double v = std::strtod(s.c_str(), &end);
    if (end != s.c_str() + s.size() || errno == ERANGE || !std::isfinite(v)) return false;
    out = v;
    return true;
}

const char* const kPresetNames[] = {"skin", "brain", "translucent", "seed"};

std::string presetList() {
    std::string s;
    for (const char* n : kPresetNames) s += (s.empty() ? "" : ", ") + std::string(n);
    return s;
}

// Validation shared by piecewiseTf and parseTf; `what` names the source in the
// error (the function, or the flag value) and labels[k] the k-th point.
void checkPoints(const std::vector<std::pair<double, double>>& points, const std::string& what,
                 const std::vector<std::string>& labels) {
    if (points.size() < 2)
        throw FormatError(what, "points", std::to_string(points.size()),
                          "a piecewise transfer function needs at least 2 points X:OPACITY");
    for (size_t k = 0; k < points.size(); ++k) {
        const double x = points[k].first, a = points[k].second;
        const std::string field = "point " + std::to_string(k + 1);
        const std::string value = k < labels.size() ? labels[k] : toString(x) + ":" + toString(a);
        if (!std::isfinite(x) || x < 0.0 || x > 1.0) throw FormatError(what, field, value, "x must be in [0, 1]");
        if (!std::isfinite(a) || a < 0.0 || a > 1.0)
            throw FormatError(what, field, value, "opacity must be in [0, 1]");
        if (k > 0 && !(x > points[k - 1].first))
            throw FormatError(what, field, value,
                              "x must be greater than the previous point's (" + toString(points[k - 1].first) + ")");
    }
}

void checkGaussian(double mu, double sigma, double peak, const std::string& what) {
    if (!std::isfinite(mu)) throw FormatError(what, "mu", toString(mu), "must be a finite number");
    if (!std::isfinite(sigma) || !(sigma > 0.0)) throw FormatError(what, "sigma", toString(sigma), "must be > 0");
    if (!std::isfinite(peak) || peak < 0.0 || peak > 1.0)
        throw FormatError(what, "peak", toString(peak), "opacity must be in [0, 1]");
}

OpacityTf gaussianUnchecked(double mu, double sigma, double peak) {
    OpacityTf tf;
    tf.table.assign(kTfSize, 0.0f);
    for (int i = 0; i < kTfSize; ++i) {
        const double d = entryX(i) - mu;
        const double v = peak * std::exp(-d * d / (2.0 * sigma * sigma));
        // Exactly zero below 1/255 of the peak, so that empty-space skipping removes the tails.
        tf.table[i] = v < peak / 255.0 ? 0.0f : static_cast<float>(v);
    }
    tf.description = "gauss:" + toString(mu) + "," + toString(sigma) + "," + toString(peak);
    return tf;
}

OpacityTf piecewiseUnchecked(const std::vector<std::pair<double, double>>& points) {
    OpacityTf tf;
    tf.table.assign(kTfSize, 0.0f);
    const double x0 = points.front().first, xn = points.back().first;
    // Entries within this of an end point count as on it (i / 255 is rarely the
    // decimal the user typed to the last bit).
    const double eps = 1e-9;
    size_t seg = 0;
    for (int i = 0; i < kTfSize; ++i) {
        const double x = entryX(i);
        if (x < x0 - eps || x > xn + eps) continue;  // 0 outside the first/last point
        const double t = std::clamp(x, x0, xn);
        while (seg + 2 < points.size() && t > points[seg + 1].first) ++seg;
        const auto& p = points[seg];
        const auto& q = points[seg + 1];
        const double f = std::clamp((t - p.first) / (q.first - p.first), 0.0, 1.0);
        const double a = f <= 0.0 ? p.second : (f >= 1.0 ? q.second : p.second + f * (q.second - p.second));
        tf.table[i] = static_cast<float>(std::clamp(a, 0.0, 1.0));
    }
    std::string d;
    for (const auto& p : points) d += (d.empty() ? "" : ",") + toString(p.first) + ":" + toString(p.second);
    tf.description = d;
    return tf;
}

}  // namespace

OpacityTf gaussianTf(double mu, double sigma, double peak) {
    checkGaussian(mu, sigma, peak, "gaussian transfer function");
    return gaussianUnchecked(mu, sigma, peak);
}

OpacityTf piecewiseTf(const std::vector<std::pair<double, double>>& points) {
    checkPoints(points, "piecewise transfer function", {});
    return piecewiseUnchecked(points);
}

OpacityTf presetTf(const std::string& name) {
    const std::string key = toLower(trimmed(name));
    OpacityTf tf;
    if (key == "skin") {
        // Background transparent, a steep ramp just above it, then an opaque plateau:
        // the first bright tissue a ray meets (the scalp) stops it.
        tf = piecewiseTf({{0.08, 0.0}, {0.18, 0.9}, {1.0, 0.9}});
    } else if (key == "brain") {
        // Background and CSF (the darker part of the window) transparent; grey and
        // white matter increasingly opaque.
        tf = piecewiseTf({{0.35, 0.0}, {0.6, 0.6}, {0.75, 0.8}, {1.0, 0.8}});
    } else if (key == "translucent") {
        // A soft linear ramp, 0 at x = 0.2 to 0.25 at x = 1, that rays cross the whole head
        // through. (The VTK peer's translucent ramp is another: kTranslucentTf in bench/bench_scenes.h.)
        tf = piecewiseTf({{0.2, 0.0}, {1.0, 0.25}});
    } else if (key == "seed") {
        // The research's normal bump over the window's middle.
        tf = gaussianTf(0.5, 0.15, 1.0);
    } else {
        throw Error("unknown transfer-function preset '" + name + "': the presets are " + presetList());
    }
    tf.description = key + " (" + tf.description + ")";
    return tf;
}

OpacityTf parseTf(const std::string& spec) {
    const std::string s = trimmed(spec);
    const std::string what = "transfer function '" + spec + "'";
    const std::string grammar = "expected a preset (" + presetList() +
                                "), gauss:MU,SIGMA[,PEAK], or points X:OPACITY,X:OPACITY,...";
    if (s.empty()) throw FormatError(what, "", "", "empty; " + grammar);
    const std::string key = toLower(s);
    for (const char* n : kPresetNames)
        if (key == n) return presetTf(key);

    if (key.compare(0, 6, "gauss:") == 0) {
        const std::vector<std::string> parts = split(s.substr(6), ',');
        if (parts.size() < 2 || parts.size() > 3)
            throw FormatError(what, "gauss", s.substr(6), "expected gauss:MU,SIGMA or gauss:MU,SIGMA,PEAK");
        const char* names[] = {"mu", "sigma", "peak"};
        double v[3] = {0.0, 0.0, 1.0};
        for (size_t k = 0; k < parts.size(); ++k)
            if (!parseNumber(parts[k], v[k])) throw FormatError(what, names[k], trimmed(parts[k]), "not a number");
        checkGaussian(v[0], v[1], v[2], what);
        return gaussianUnchecked(v[0], v[1], v[2]);
    }

    if (s.find(':') == std::string::npos) throw FormatError(what, "", "", "unknown preset; " + grammar);
    const std::vector<std::string> parts = split(s, ',');
    std::vector<std::pair<double, double>> points;
    std::vector<std::string> labels;
    for (size_t k = 0; k < parts.size(); ++k) {
        const std::string part = trimmed(parts[k]);
        const std::vector<std::string> xa = split(part, ':');
        double x = 0, a = 0;
        if (xa.size() != 2 || !parseNumber(xa[0], x) || !parseNumber(xa[1], a))
            throw FormatError(what, "point " + std::to_string(k + 1), part,
                              "expected X:OPACITY with two numbers (" + grammar + ")");
        points.emplace_back(x, a);
        labels.push_back(part);
    }
    checkPoints(points, what, labels);
    return piecewiseUnchecked(points);
}

EmptySpaceTable::EmptySpaceTable(const OpacityTf& tf) {
    if (tf.table.size() != static_cast<size_t>(kTfSize))
        throw Error("transfer function '" + tf.description + "': table has " + std::to_string(tf.table.size()) +
                    " entries, not " + std::to_string(kTfSize));
    prefix.assign(kTfSize + 1, 0);
    for (int i = 0; i < kTfSize; ++i) prefix[i + 1] = prefix[i] + (tf.table[i] != 0.0f ? 1 : 0);
}

bool EmptySpaceTable::allZero(int lo, int hi) const {
    if (lo > hi) return true;  // an empty range
    lo = std::clamp(lo, 0, kTfSize - 1);
    hi = std::clamp(hi, 0, kTfSize - 1);
    return prefix[hi + 1] == prefix[lo];
}

}  // namespace boldcast

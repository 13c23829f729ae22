// Opacity transfer functions over the window-normalised structural value.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "boldcast/render_shared.h"

namespace boldcast {

// A table of kTfSize opacities for normalised values x in [0, 1] (x = 0 at the
// window's low end, 1 at its high end; values outside the window clamp to the
// ends). Sampling uses the nearest entry (index = floor(x * (kTfSize - 1) + 0.5)),
// the same in the CPU renderer and in GLSL, so that a range test over the
// entries is exact (see EmptySpaceTable).
struct OpacityTf {
    std::vector<float> table;  // kTfSize entries in [0, 1]
    std::string description;
};

// The seed's normal-distribution bump: opacity = peak · exp(-(x - mu)² / (2 σ²)),
// exactly 0 where it falls below 1/255 of the peak (so skipping can remove it).
OpacityTf gaussianTf(double mu, double sigma, double peak);
// Piecewise linear through points (x, opacity) sorted by x; 0 outside the first/last point.
OpacityTf piecewiseTf(const std::vector<std::pair<double, double>>& points);
// Presets: "skin" (opaque surface at the scalp), "brain" (brain tissue,
// CSF and background transparent), "translucent" (a soft ramp that rays cross the whole head through),
// "seed" (the research's Gaussian bump). Throws on an unknown name, listing the known ones.
OpacityTf presetTf(const std::string& name);
// "skin" | "brain" | "translucent" | "seed" | "gauss:MU,SIGMA[,PEAK]" | "X:A,X:A,..." points.
// Errors name the flag value and the part that is wrong.
OpacityTf parseTf(const std::string& spec);

// For O(1) range tests: prefix[i] = number of non-zero entries among table[0..i-1].
struct EmptySpaceTable {
    std::vector<int> prefix;  // kTfSize + 1 entries
    explicit EmptySpaceTable(const OpacityTf& tf);
    // True when every entry with index in [lo, hi] (inclusive, clamped) is zero.
    bool allZero(int lo, int hi) const;
};

}  // namespace boldcast

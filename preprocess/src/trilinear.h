// Trilinear sampling of a float volume at a continuous index, shared by realignment and
// coregistration (both sample the moving image at transformed points of the fixed one).
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>

namespace boldcast {

// Trilinear sample at index (x, y, z); false outside [0, dim - 1] on any axis.
inline bool sampleLinear(const float* v, const std::array<int64_t, 3>& d, double x, double y, double z, double& out) {
    const double q[3] = {x, y, z};
    int64_t base[3];
    double f[3];
    for (int a = 0; a < 3; ++a) {
        const double hi = static_cast<double>(d[a] - 1);
        if (!(q[a] >= 0.0 && q[a] <= hi)) return false;
        if (d[a] == 1) {
            base[a] = 0;
            f[a] = 0.0;
            continue;
        }
        base[a] = std::min(static_cast<int64_t>(q[a]), d[a] - 2);
        f[a] = q[a] - static_cast<double>(base[a]);
    }
    const int64_t si = d[0] > 1 ? 1 : 0, sj = d[1] > 1 ? d[0] : 0, sk = d[2] > 1 ? d[0] * d[1] : 0;
    const float* p = v + base[0] + d[0] * (base[1] + d[1] * base[2]);
    const double c00 = p[0] + f[0] * (p[si] - p[0]);
    const double c10 = p[sj] + f[0] * (p[sj + si] - p[sj]);
    const double c01 = p[sk] + f[0] * (p[sk + si] - p[sk]);
    const double c11 = p[sk + sj] + f[0] * (p[sk + sj + si] - p[sk + sj]);
    const double c0 = c00 + f[1] * (c10 - c00), c1 = c01 + f[1] * (c11 - c01);
    out = c0 + f[2] * (c1 - c0);
    return true;
}

}  // namespace boldcast

#include "boldcast/affine.h"

#include <cmath>

#include "boldcast/error.h"

namespace boldcast {

Mat4 identity4() {
    Mat4 m{};
    for (int i = 0; i < 4; ++i) m[i][i] = 1.0;
    return m;
}

Mat4 multiply(const Mat4& a, const Mat4& b) {
    Mat4 r{};
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) {
            double s = 0.0;
            for (int k = 0; k < 4; ++k) s += a[i][k] * b[k][j];
            r[i][j] = s;
        }
    return r;
}

Mat4 inverseAffine(const Mat4& a) {
    // Inverse of the 3x3 linear part by cofactors, then the translation.
    const double m00 = a[0][0], m01 = a[0][1], m02 = a[0][2];
    const double m10 = a[1][0], m11 = a[1][1], m12 = a[1][2];
    const double m20 = a[2][0], m21 = a[2][1], m22 = a[2][2];
    const double c00 = m11 * m22 - m12 * m21, c01 = m12 * m20 - m10 * m22, c02 = m10 * m21 - m11 * m20;
    const double det = m00 * c00 + m01 * c01 + m02 * c02;
    if (!std::isfinite(det) || std::fabs(det) < 1e-300) throw Error("affine is singular (determinant " + toString(det) + ")");
    const double inv = 1.0 / det;
    Mat4 r{};
    r[0][0] = c00 * inv;
    r[0][1] = (m02 * m21 - m01 * m22) * inv;
    r[0][2] = (m01 * m12 - m02 * m11) * inv;
    r[1][0] = c01 * inv;
    r[1][1] = (m00 * m22 - m02 * m20) * inv;
    r[1][2] = (m02 * m10 - m00 * m12) * inv;
    r[2][0] = c02 * inv;
    r[2][1] = (m01 * m20 - m00 * m21) * inv;
    r[2][2] = (m00 * m11 - m01 * m10) * inv;
    for (int i = 0; i < 3; ++i) r[i][3] = -(r[i][0] * a[0][3] + r[i][1] * a[1][3] + r[i][2] * a[2][3]);
    r[3][3] = 1.0;
    return r;
}

Vec3 transformPoint(const Mat4& a, const Vec3& p) {
    Vec3 r{};
    for (int i = 0; i < 3; ++i) r[i] = a[i][0] * p[0] + a[i][1] * p[1] + a[i][2] * p[2] + a[i][3];
    return r;
}

double maxAbsDifference(const Mat4& a, const Mat4& b) {
    double d = 0.0;
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) d = std::fmax(d, std::fabs(a[i][j] - b[i][j]));
    return d;
}

Mat3 nearestOrthogonal(const Mat3& m) {
    // Newton iteration X <- (X + X^-T) / 2 converges quadratically to the polar factor.
    Mat4 x = identity4();
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) x[i][j] = m[i][j];
    for (int iter = 0; iter < 100; ++iter) {
        const Mat4 inv = inverseAffine(x);
        double change = 0.0;
        Mat4 next = x;
        for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j) {
                next[i][j] = 0.5 * (x[i][j] + inv[j][i]);
                change = std::fmax(change, std::fabs(next[i][j] - x[i][j]));
            }
        x = next;
        if (change < 1e-15) break;
    }
    Mat3 r{};
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) r[i][j] = x[i][j];
    return r;
}

}  // namespace boldcast

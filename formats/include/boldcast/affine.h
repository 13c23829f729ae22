// A 4x4 affine in double precision: index -> world (RAS+, mm), row-major
// (m[row][col], as NIfTI writes its srow_x/y/z rows and as the whole tree indexes
// it) where GLM's matrices are column-major (m[col][row]). The renderer's camera
// (player/src/view.cpp) converts to glm::dmat4 and does its vector work with GLM.
#pragma once

#include <array>

namespace boldcast {

using Mat4 = std::array<std::array<double, 4>, 4>;
using Vec3 = std::array<double, 3>;
using Mat3 = std::array<std::array<double, 3>, 3>;

Mat4 identity4();
Mat4 multiply(const Mat4& a, const Mat4& b);
// Inverse of an affine (last row 0 0 0 1). Throws boldcast::Error when singular.
Mat4 inverseAffine(const Mat4& a);
Vec3 transformPoint(const Mat4& a, const Vec3& p);
double maxAbsDifference(const Mat4& a, const Mat4& b);
// The orthogonal matrix nearest to m in the Frobenius norm (the polar factor,
// U·Vᵀ of its SVD), as nibabel uses to read orientation from sheared affines.
// Throws boldcast::Error when m is singular.
Mat3 nearestOrthogonal(const Mat3& m);

}  // namespace boldcast

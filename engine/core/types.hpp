#pragma once
// Small fixed-size vectors and tensors of the numerical core (Eigen).
#include <Eigen/Dense>

namespace sph {

template <int D>
using Vec = Eigen::Matrix<double, D, 1>;
template <int D>
using Mat = Eigen::Matrix<double, D, D>;

// The SIMD pair passes read arrays of them as flat arrays of doubles.
static_assert(sizeof(Vec<2>) == 2 * sizeof(double) && sizeof(Vec<3>) == 3 * sizeof(double));
static_assert(sizeof(Mat<2>) == 4 * sizeof(double) && sizeof(Mat<3>) == 9 * sizeof(double));

// Dimension-generic helpers: 2D is plane strain in the x-z plane, so component 1 is z.
template <int D>
constexpr int vertical_axis() { return D - 1; }

}  // namespace sph

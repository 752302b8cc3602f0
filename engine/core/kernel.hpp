#pragma once
// Wendland C2 kernel with support 2h (Eq. 4, whose printed form is garbled):
//   W = alpha_d (1 - q/2)^4 (2q + 1),  q = r/h in [0, 2],
//   alpha_d = 7/(4 pi h^2) in 2D and 21/(16 pi h^3) in 3D.
#include <cmath>
#include <numbers>

#include "core/types.hpp"

namespace sph {

template <int D>
struct WendlandC2 {
  static_assert(D == 2 || D == 3);
  double h;
  double alpha;   // alpha_d
  double inv_h;

  explicit WendlandC2(double smoothing_length)
      : h(smoothing_length),
        alpha(D == 2 ? 7.0 / (4.0 * std::numbers::pi * h * h)
                     : 21.0 / (16.0 * std::numbers::pi * h * h * h)),
        inv_h(1.0 / smoothing_length) {}

  double support() const { return 2.0 * h; }

  double W(double r) const {
    const double q = r * inv_h;
    if (q >= 2.0) return 0.0;
    const double t = 1.0 - 0.5 * q;
    const double t2 = t * t;
    return alpha * t2 * t2 * (2.0 * q + 1.0);
  }

  // (dW/dr) / r, so that grad_i W_ij = x_ij * F(r) with x_ij = x_i - x_j.
  // dW/dr = -5 alpha q (1 - q/2)^3 / h.
  double F(double r) const {
    const double q = r * inv_h;
    if (q >= 2.0) return 0.0;
    const double t = 1.0 - 0.5 * q;
    return -5.0 * alpha * t * t * t * inv_h * inv_h;
  }

  Vec<D> grad(const Vec<D>& xij) const { return xij * F(xij.norm()); }

  // W and F of one pair from its squared distance, sharing q and t; the same expressions as
  // W() and F() (bit for bit), written branch-free so that a loop over pairs vectorises.
  [[gnu::always_inline]] void W_F(double r2, double& w, double& f) const {
    const double q = std::sqrt(r2) * inv_h;
    const double t = 1.0 - 0.5 * q;
    const double t2 = t * t;
    const bool inside = q < 2.0;
    w = inside ? alpha * t2 * t2 * (2.0 * q + 1.0) : 0.0;
    f = inside ? -5.0 * alpha * t * t * t * inv_h * inv_h : 0.0;
  }
};

}  // namespace sph

#pragma once
// Deviatoric stress models. Each takes the velocity gradient L = grad v (L_ab = dv_a/dx_b)
// and the pressure, and returns tau, so that sigma = -p I + tau (Eq. 14).
#include <algorithm>
#include <cmath>

#include "core/types.hpp"

namespace sph {

// gamma_dot = grad v + grad v^T, deviatoric part (the strain rate of Eq. 20).
template <int D>
Mat<D> deviatoric_strain_rate(const Mat<D>& grad_v) {
  Mat<D> g = grad_v + grad_v.transpose();
  // Plane strain (2D) and 3D both remove the trace over three dimensions; in plane strain the
  // out-of-plane rate is zero, so the 3D deviator of diag(g, 0) restricted to x-z is this.
  g.diagonal().array() -= g.trace() / 3.0;
  return g;
}

// ||gamma_dot|| = sqrt(1/2 gamma:gamma), including the out-of-plane diagonal in 2D.
template <int D>
double strain_rate_norm(const Mat<D>& gamma_dev) {
  double s = gamma_dev.squaredNorm();
  if constexpr (D == 2) {
    const double zz = -gamma_dev.trace();  // out-of-plane deviatoric component
    s += zz * zz;
  }
  return std::sqrt(0.5 * s);
}

// Eq. 20: modified Bingham with Mohr-Coulomb yield stress:
//   tau = eta0 gamma + (cohesion + max(p, 0) tan(phi)) gamma / ||gamma||,
// ||gamma|| = sqrt(gamma:gamma / 2), max(p, 0): no tensile strength.
// The ratio is guarded by `strain_rate_floor`: below it, gamma/||gamma|| is scaled down
// linearly instead of dividing by a vanishing norm.
struct BinghamMohrCoulomb {
  double tan_phi;
  double cohesion;
  double eta0;
  double strain_rate_floor;

  double yield_stress(double p) const { return cohesion + std::max(p, 0.0) * tan_phi; }

  template <int D>
  Mat<D> stress(const Mat<D>& grad_v, double p) const {
    const Mat<D> g = deviatoric_strain_rate<D>(grad_v);
    const double norm = std::max(strain_rate_norm<D>(g), strain_rate_floor);
    return (eta0 + yield_stress(p) / norm) * g;
  }
};

// Newtonian fluid for water validation: tau = mu gamma.
struct Newtonian {
  double viscosity;

  template <int D>
  Mat<D> stress(const Mat<D>& grad_v, double /*p*/) const {
    return viscosity * deviatoric_strain_rate<D>(grad_v);
  }
};

}  // namespace sph

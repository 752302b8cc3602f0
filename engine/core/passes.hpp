#pragma once
// The physics passes of one time step. Each is a functor for pair_loop (pair_loop.hpp).
#include <algorithm>
#include <cmath>

#include "core/eos.hpp"
#include "core/pair_loop.hpp"
#include "core/rheology.hpp"
#include "core/particles.hpp"

namespace sph {

// Eqs. 12-13 renormalisation matrix. M = sum_b V_b x_ba (x) grad_a W_ab is symmetric for a
// radial kernel. Near a free surface it loses rank; we fall back to the identity (plain SPH
// gradients) when its smallest eigenvalue drops below `min_eigenvalue`, i.e. the particle has
// lost more than that share of its support in some direction.
template <int D>
Mat<D> renormalisation(const Mat<D>& M, double min_eigenvalue = 0.25) {
  const Mat<D> S = 0.5 * (M + M.transpose());
  Eigen::SelfAdjointEigenSolver<Mat<D>> es;
  es.computeDirect(S);
  if (!(es.eigenvalues().minCoeff() > min_eigenvalue)) return Mat<D>::Identity();
  // The closed-form inverse, not V diag(1/lambda) V^T: computeDirect's eigenvectors lose about
  // sqrt(eps) for (nearly) repeated eigenvalues, which is the lattice case in 3D.
  return S.inverse();
}

// Pass 1 (material i, all neighbours): renormalised density and velocity gradients, the
// kernel sum W~ (Eq. 33), then the pressure (Eq. 15) and stress (Eqs. 14, 20).
template <int D, class Rheology>
struct GradientPass {
  Particles<D>& P;
  LinearEos eos;
  Rheology rheology;
  double w0;  // W(0), the self term of W~

  struct Acc {
    Mat<D> M = Mat<D>::Zero();
    Vec<D> g_rho = Vec<D>::Zero();
    Mat<D> g_v = Mat<D>::Zero();
    Vec<D> g_w = Vec<D>::Zero();
    double wsum = 0.0;
    double rho_i;  // per-i values, read once
    Vec<D> v_i;
  };
  Acc init(std::size_t i) const {
    Acc a;
    a.rho_i = P.rho[i];
    a.v_i = P.v[i];
    return a;
  }
  [[gnu::always_inline]] void interact(Acc& a, std::size_t, std::size_t j, const Pair<D>& pr) const {
    const double Vj = P.volume[j];
    const Vec<D> gw = Vj * pr.grad_w;
    a.M.noalias() -= pr.xij * gw.transpose();          // x_ji (x) grad W
    a.g_rho += (P.rho[j] - a.rho_i) * gw;              // Eq. 12, before L
    a.g_v.noalias() += (P.v[j] - a.v_i) * gw.transpose();
    a.g_w += gw;
    a.wsum += Vj * pr.w;
  }
  void finish(std::size_t i, Acc& a) const {
    const Mat<D> L = renormalisation<D>(a.M);
    P.grad_rho[i] = L * a.g_rho;  // L symmetric: L g = L^T g
    P.grad_v[i] = a.g_v * L;      // exact for linear v: (sum V dv (x) gradW) M^-1
    P.kernel_sum[i] = a.wsum + w0 * P.mass[i] / P.rho[i];
    P.surface_normal[i] = a.g_w;  // grad_i W~ = sum_j V_j grad_i W_ij points into the bulk
    const double p = eos.pressure(P.rho[i]);
    P.p[i] = p;
    const Mat<D> tau = rheology.template stress<D>(P.grad_v[i], p);
    P.sigma[i] = tau - p * Mat<D>::Identity();
    P.strain_rate[i] = strain_rate_norm<D>(deviatoric_strain_rate<D>(P.grad_v[i]));
  }
};

// Fixed virtual particles (wall w, material and ghost neighbours only), Adami et al. 2012,
// in two passes around the first material pass:
//
// WallPass, before it: p_w = (sum p_f W + g . sum rho_f (x_w - x_f) W) / sum W with
// p_f = p(rho_f) from the EOS, clamped at zero so that a wall pushes but never pulls, its
// density through the EOS, and the no-slip velocity v_w = -sum v_f W / sum W. All from the
// material's state at the mid-increment, the state the first pass differentiates: the
// velocity gradient of a particle next to a no-slip wall is mostly made of v_f - v_w. With
// v_w one step old (extrapolated after the first pass, as before), a mode that reverses
// every step (the chatter of Eq. 20 at rest) sees the wall move *with* it instead of
// against it; where two or three no-slip walls meet, the walls hold most of the support and
// that feedback grew without bound (README, "Numerical choices").
//
// WallStressPass, after it: the shear stress as the Shepard average of the material's,
// sigma_w = sum tau_f W / sum W - p_w I.
template <int D>
struct WallPass {
  Particles<D>& P;
  LinearEos eos;
  Vec<D> gravity;

  struct Acc {
    double wsum = 0.0, psum = 0.0;
    Vec<D> rho_r = Vec<D>::Zero();
    Vec<D> vsum = Vec<D>::Zero();
  };
  Acc init(std::size_t) const { return {}; }
  [[gnu::always_inline]] void interact(Acc& a, std::size_t, std::size_t j, const Pair<D>& pr) const {
    a.wsum += pr.w;
    a.psum += eos.pressure(P.rho[j]) * pr.w;
    a.rho_r += P.rho[j] * pr.w * pr.xij;
    a.vsum += P.v[j] * pr.w;
  }
  void finish(std::size_t w, Acc& a) const {
    if (a.wsum <= 0.0) {
      P.p[w] = 0.0; P.rho[w] = eos.rho0; P.v[w].setZero(); P.sigma[w].setZero();
      return;
    }
    const double inv = 1.0 / a.wsum;
    const double p = std::max(0.0, (a.psum + gravity.dot(a.rho_r)) * inv);
    P.p[w] = p;
    P.rho[w] = eos.density(p);
    P.v[w] = -a.vsum * inv;
    P.sigma[w] = -p * Mat<D>::Identity();
  }
};

template <int D>
struct WallStressPass {
  Particles<D>& P;

  struct Acc {
    double wsum = 0.0;
    Mat<D> tau = Mat<D>::Zero();
  };
  Acc init(std::size_t) const { return {}; }
  [[gnu::always_inline]] void interact(Acc& a, std::size_t, std::size_t j, const Pair<D>& pr) const {
    a.wsum += pr.w;
    a.tau += (P.sigma[j] + P.p[j] * Mat<D>::Identity()) * pr.w;
  }
  void finish(std::size_t w, Acc& a) const {
    if (a.wsum <= 0.0) return;  // sigma_w = -p_w I from WallPass
    P.sigma[w] += a.tau / a.wsum;
  }
};

struct ForceParameters {
  double h;
  double sound_speed;
  double rho0;
  double alpha;            // artificial viscosity, Eq. 10
  double delta;            // density diffusion, Eq. 9
  double w_dx;             // W(dx), Eq. 28
};

// Pass 2 (material i, all neighbours): Eq. 9 continuity with delta-SPH diffusion, Eq. 8
// momentum with the full stress, Eq. 10 artificial viscosity (ERRATA form), and the sum of
// the shifting vector of Eq. 28.
// The acceleration of i due to j: Eq. 8, m_j (sigma_i/rho_i^2 + sigma_j/rho_j^2) . grad_i W,
// plus Eq. 10 (ERRATA), alpha h c rho0 V_j / rho_i * pi_ij grad_i W on approaching pairs only.
// m_i times it is antisymmetric in (i, j): the force pairs of Newton's third law.
template <int D>
[[gnu::always_inline]] inline Vec<D> pair_acceleration(double mj, double Vj, const Mat<D>& sigma_rho2_i,
                                                       const Mat<D>& sigma_rho2_j, double visc_i,
                                                       const Vec<D>& vij, const Pair<D>& pr, double eta2) {
  Vec<D> a = mj * ((sigma_rho2_i + sigma_rho2_j) * pr.grad_w);
  const double vx = vij.dot(pr.xij);
  if (vx < 0.0) a += (visc_i * Vj * vx / (pr.r2 + eta2)) * pr.grad_w;
  return a;
}

template <int D>
struct ForcePass {
  Particles<D>& P;
  ForceParameters k;
  Vec<D> gravity;

  struct Acc {
    double drho = 0.0;
    Vec<D> dv = Vec<D>::Zero();
    Vec<D> shift = Vec<D>::Zero();
    // Per-i values and the constant factors of Eqs. 9-10 and 28, computed once per i.
    double rho_i, visc_i;  // visc_i = alpha h c rho0 / rho_i
    Vec<D> v_i, grad_rho_i;
    Mat<D> sigma_rho2_i;
  };
  double diffusion = k.delta * k.h * k.sound_speed;  // Eq. 9: delta h c
  double eta2 = 0.01 * k.h * k.h;                    // Eq. 10
  double inv_w_dx = 1.0 / k.w_dx;                    // Eq. 28
  Acc init(std::size_t i) const {
    Acc a;
    a.rho_i = P.rho[i];
    a.visc_i = k.alpha * k.h * k.sound_speed * k.rho0 / a.rho_i;
    a.v_i = P.v[i];
    a.grad_rho_i = P.grad_rho[i];
    a.sigma_rho2_i = P.sigma_rho2[i];
    return a;
  }
  [[gnu::always_inline]] void interact(Acc& a, std::size_t, std::size_t j, const Pair<D>& pr) const {
    const bool wall = P.is_wall(j);
    const double mj = P.mass[j], Vj = P.volume[j], rhoi = a.rho_i, rhoj = P.rho[j];
    const Vec<D> vij = a.v_i - P.v[j];
    // Eq. 7: walls are fixed, so the continuity term sees their true (zero) velocity.
    const Vec<D>& v_rel = wall ? a.v_i : vij;
    a.drho += rhoi * Vj * v_rel.dot(pr.grad_w);
    // Eqs. 9, 11: delta-SPH between material particles (and their images).
    if (!wall) {
      const Vec<D> psi = (-2.0 * (rhoj - rhoi) / pr.r2) * pr.xij - (a.grad_rho_i + P.grad_rho[j]);
      a.drho += diffusion * Vj * psi.dot(pr.grad_w);
    }
    a.dv.noalias() += pair_acceleration(mj, Vj, a.sigma_rho2_i, P.sigma_rho2[j], a.visc_i, vij, pr, eta2);
    // Eq. 28 sum (ERRATA form).
    const double ratio = pr.w * inv_w_dx;
    const double r2 = ratio * ratio;
    a.shift += ((1.0 + 0.2 * r2 * r2) * mj / (rhoi + rhoj)) * pr.grad_w;
  }
  void finish(std::size_t i, Acc& a) const {
    P.drho[i] = a.drho;
    P.dv[i] = a.dv + gravity;
    P.shift[i] = a.shift;
  }
};

// The force on each fixed virtual particle w from the material (momentum exchange): minus
// the sum over material neighbours i of m_i times the acceleration w gives i (Eq. 8, 10).
// Run on the wall list with the state of the last force pass; images are not counted, so a
// structure reaches across a mirror by the particles it has on the far side. Material of other
// ranks (the halo) counts like owned material: each wall is owned by one rank.
template <int D>
struct WallReactionPass {
  const Particles<D>& P;
  const ForceParameters& k;
  std::vector<Vec<D>>& force;  // indexed w - first
  std::size_t first;

  struct Acc {
    Vec<D> f = Vec<D>::Zero();
  };
  double eta2 = 0.01 * k.h * k.h;
  Acc init(std::size_t) const { return {}; }
  [[gnu::always_inline]] void interact(Acc& a, std::size_t w, std::size_t i, const Pair<D>& pw) const {
    if (P.is_image(i)) return;
    const Pair<D> pi{-pw.xij, pw.r2, pw.w, -pw.grad_w};  // seen from i
    const double visc_i = k.alpha * k.h * k.sound_speed * k.rho0 / P.rho[i];
    a.f -= P.mass[i] * pair_acceleration(P.mass[w], P.volume[w], P.sigma_rho2[i], P.sigma_rho2[w],
                                         visc_i, Vec<D>(P.v[i] - P.v[w]), pi, eta2);
  }
  void finish(std::size_t w, Acc& a) const { force[w - first] = a.f; }
};

}  // namespace sph

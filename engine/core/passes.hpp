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
  // The smallest eigenvalue exceeds t exactly when S - t I is positive definite, i.e. when its
  // Cholesky factorisation finds every pivot positive (cheaper: the eigensolver was 3% of a 3D step).
  // A NaN passes that pivot test, so it is caught apart.
  const Eigen::LLT<Mat<D>> llt(S - min_eigenvalue * Mat<D>::Identity());
  if (llt.info() != Eigen::Success || !S.allFinite()) return Mat<D>::Identity();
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
  const double* records = nullptr;  // pack(): the fields of every particle j

  // The record of j: V, rho, v.
  static constexpr int kVolume = 0, kRho = 1, kV = 2;
  static constexpr int kRecordWidth = 8;
  static void pack(const Particles<D>& P, Records<kRecordWidth>& r) {
    r.resize(P.size());
#pragma omp parallel for schedule(static)
    for (std::size_t j = 0; j < P.size(); ++j) {
      double* o = r.row(j);
      o[kVolume] = P.volume[j];
      o[kRho] = P.rho[j];
      for (int q = 0; q < D; ++q) o[kV + q] = P.v[j][q];
      for (int t = kV + D; t < kRecordWidth; ++t) o[t] = 0.0;
    }
  }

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
  // One SIMD lane per pair (as ForcePass::interact_block). M = -sum V_j x_ij (x) x_ij F is
  // symmetric: its upper triangle is summed and mirrored.
  [[gnu::always_inline]] void interact_block(Acc& a, std::size_t, const PairBlock<D>& c) const {
    const double* const* F = c.field;
    const double rhoi = a.rho_i;
    double vi[D];
    for (int q = 0; q < D; ++q) vi[q] = a.v_i[q];
    // Scalar accumulators, named so that GCC 12 vectorises the reduction.
    double m0 = 0, m1 = 0, m2 = 0, m3 = 0, m4 = 0, m5 = 0;               // M, upper triangle
    double r0 = 0, r1 = 0, r2 = 0;                                       // density gradient
    double v00 = 0, v01 = 0, v02 = 0, v10 = 0, v11 = 0, v12 = 0, v20 = 0, v21 = 0, v22 = 0;  // dv (x) gw
    double w0_ = 0, w1_ = 0, w2_ = 0, ws = 0;                            // grad W~, W~
#pragma omp simd reduction(+ : m0, m1, m2, m3, m4, m5, r0, r1, r2, v00, v01, v02, v10, v11, v12, v20, v21, v22, \
                               w0_, w1_, w2_, ws)
    for (int s = 0; s < c.n; ++s) {
      const double Vj = F[kVolume][s], drho = F[kRho][s] - rhoi;
      double x[D], gw[D], dv[D];
      for (int q = 0; q < D; ++q) {
        x[q] = c.xij[q][s];
        gw[q] = Vj * c.f[s] * x[q];
        dv[q] = F[kV + q][s] - vi[q];
      }
      m0 -= x[0] * gw[0];
      m1 -= x[0] * gw[1];
      m2 -= x[1] * gw[1];
      r0 += drho * gw[0];
      r1 += drho * gw[1];
      v00 += dv[0] * gw[0]; v01 += dv[0] * gw[1];
      v10 += dv[1] * gw[0]; v11 += dv[1] * gw[1];
      w0_ += gw[0];
      w1_ += gw[1];
      if constexpr (D == 3) {
        m3 -= x[0] * gw[2];
        m4 -= x[1] * gw[2];
        m5 -= x[2] * gw[2];
        r2 += drho * gw[2];
        v02 += dv[0] * gw[2]; v12 += dv[1] * gw[2];
        v20 += dv[2] * gw[0]; v21 += dv[2] * gw[1]; v22 += dv[2] * gw[2];
        w2_ += gw[2];
      }
      ws += Vj * c.w[s];
    }
    const double m[6] = {m0, m1, m2, m3, m4, m5};
    const double gr[3] = {r0, r1, r2}, gws[3] = {w0_, w1_, w2_};
    const double gv[3][3] = {{v00, v01, v02}, {v10, v11, v12}, {v20, v21, v22}};
    // Upper triangle in the order (0,0) (0,1) (1,1) (0,2) (1,2) (2,2).
    constexpr int tri[3][3] = {{0, 1, 3}, {1, 2, 4}, {3, 4, 5}};
    for (int p = 0; p < D; ++p) {
      for (int q = 0; q < D; ++q) {
        a.M(p, q) += m[tri[p][q]];
        a.g_v(p, q) += gv[p][q];
      }
      a.g_rho[p] += gr[p];
      a.g_w[p] += gws[p];
    }
    a.wsum += ws;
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
// that feedback grows without bound.
//
// WallStressPass, after it: the shear stress, the Shepard average of the material's continued
// across a floor (see there), sigma_w = tau_w - p_w I.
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

// WallStressPass: the deviatoric stress of a wall particle. The Shepard average of the
// material's tau is the stress at the material's mean position, about one spacing inside;
// the wall particle sits d further out (d = 0.5-2.5 dx). Where the wall carries a layer's
// weight along its face (a floor under a flow or a pile on a slope), the shear stress grows
// across that distance: the tangential balance at rest, -dp/dt + dtau_tn/dn + rho g_t = 0,
// gives dtau_tn/dn = (grad p - rho g)_t, with grad p = c^2 grad rho (Eq. 15). Without that
// term the basal shear is short by rho g sin(theta) d, a large share of it under a thin layer,
// which then creeps down slopes it should hold. So, for the
// granular rheology,
//   tau_w = <tau> + (G_t (x) n + n (x) G_t) (<x_w - x_f> . n),  G = <c^2 grad rho - rho g>,
//   |G_t| <= <rho> |g|,
// with <.> the Shepard average over the material, n the unit normal into the material
// (along -<x_w - x_f>) and G_t the part of G along the wall. It applies to floors only, walls
// whose normal is within 45 deg of gravity: there the wall carries the layer's weight. On side
// walls G_t should vanish (a static column's pressure carries its weight), but the noise of
// c^2 grad rho does not, and in a 3D no-slip box it fed the chatter of the vertical edges
// (max speed 3.5 cm/s and base pressure +6.9% at 1-2 s; floors only: 1.25 cm/s, -0.1%).
// G_t is bounded by <rho> |g|: in a layer at rest |G_t| = rho g sin(alpha), alpha the
// inclination of its free surface, so no state the balance describes needs more. Where the
// pressure rises faster along the floor (in front of a structure at impact, k rho g per metre
// with k = 5-10), inertia balances it, not the floor. The result is capped at the yield stress
// of the wall's own pressure (Eq. 20: a wall cannot hold more than Coulomb friction).
template <int D, class Rheology>
struct WallStressPass {
  Particles<D>& P;
  LinearEos eos;
  Rheology rheology;
  Vec<D> gravity;
  static constexpr bool kYield = requires(const Rheology& r) { r.yield_stress(0.0); };
  static constexpr double kFloor = 0.7071;  // cos 45 deg

  struct Acc {
    double wsum = 0.0;
    Mat<D> tau = Mat<D>::Zero();
    Vec<D> r = Vec<D>::Zero();  // sum (x_w - x_f) W
    Vec<D> G = Vec<D>::Zero();  // sum (c^2 grad rho_f - rho_f g) W
    double rho = 0.0;           // sum rho_f W
  };
  Acc init(std::size_t) const { return {}; }
  [[gnu::always_inline]] void interact(Acc& a, std::size_t, std::size_t j, const Pair<D>& pr) const {
    a.wsum += pr.w;
    a.tau += (P.sigma[j] + P.p[j] * Mat<D>::Identity()) * pr.w;
    if constexpr (kYield) {
      a.r += pr.w * pr.xij;
      a.G += pr.w * (eos.sound_speed * eos.sound_speed * P.grad_rho[j] - P.rho[j] * gravity);
      a.rho += pr.w * P.rho[j];
    }
  }
  void finish(std::size_t w, Acc& a) const {
    if (a.wsum <= 0.0) return;  // sigma_w = -p_w I from WallPass
    Mat<D> tau = a.tau / a.wsum;
    if constexpr (kYield) {
      const double rn = a.r.norm();
      const double gn = gravity.norm();
      if (rn > 0.0 && gn > 0.0 && gravity.dot(a.r) / (gn * rn) > kFloor) {
        const Vec<D> n = -a.r / rn;           // into the material
        const double depth = -rn / a.wsum;    // <x_w - x_f> . n < 0
        Vec<D> G = a.G / a.wsum;
        G -= G.dot(n) * n;                    // along the wall
        const double gmax = a.rho / a.wsum * gn, gt = G.norm();
        if (gt > gmax) G *= gmax / gt;
        tau += depth * (G * n.transpose() + n * G.transpose());
      }
      const double norm = strain_rate_norm<D>(tau), cap = rheology.yield_stress(P.p[w]);
      if (norm > cap) tau *= cap / norm;
    }
    P.sigma[w] += tau;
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
// momentum with the full stress, Eq. 10 artificial viscosity (on approaching pairs), and the sum of
// the shifting vector of Eq. 28.
// The acceleration of i due to j: Eq. 8, m_j (sigma_i/rho_i^2 + sigma_j/rho_j^2) . grad_i W,
// plus Eq. 10, alpha h c rho0 V_j / rho_i * pi_ij grad_i W on approaching pairs only.
// m_i times it is antisymmetric in (i, j): the force pairs of Newton's third law.
// In components, so that a loop over pairs (one SIMD lane per pair) vectorises: GCC 12 keeps
// small arrays private to a lane in registers when they are passed by value, not by pointer.
template <int D>
struct Lane {
  double c[D];
};
// A symmetric D x D tensor by its upper triangle, in the order (0,0) (0,1) (1,1) (0,2) (1,2) (2,2).
template <int D>
struct Sym {
  static constexpr int n = D * (D + 1) / 2;
  static constexpr int index(int k, int l) { return k <= l ? l * (l + 1) / 2 + k : k * (k + 1) / 2 + l; }
  double c[n];
};
template <int D>
Sym<D> sym(const Mat<D>& m) {
  Sym<D> t;
  for (int l = 0; l < D; ++l)
    for (int k = 0; k <= l; ++k) t.c[Sym<D>::index(k, l)] = m(k, l);
  return t;
}
// S_i, S_j: sigma/rho^2 of i and j; v_ij = v_i - v_j; x_ij = x_i - x_j; g = grad_i W_ij.
template <int D>
[[gnu::always_inline]] inline Lane<D> pair_acceleration(double mj, double Vj, Sym<D> Si, Sym<D> Sj, double visc_i,
                                                        Lane<D> vij, Lane<D> xij, double r2, Lane<D> g, double eta2) {
  double vx = 0.0;
  for (int a = 0; a < D; ++a) vx += vij.c[a] * xij.c[a];
  const double pi = vx < 0.0 ? visc_i * Vj * vx / (r2 + eta2) : 0.0;
  Lane<D> acc;
  for (int k = 0; k < D; ++k) {
    double sg = 0.0;
    for (int l = 0; l < D; ++l) {
      const int kl = Sym<D>::index(k, l);
      sg += (Si.c[kl] + Sj.c[kl]) * g.c[l];
    }
    acc.c[k] = mj * sg + pi * g.c[k];
  }
  return acc;
}
template <int D>
Lane<D> lane(const Vec<D>& v) {
  Lane<D> l;
  for (int a = 0; a < D; ++a) l.c[a] = v[a];
  return l;
}

// With Friction, the pass also sums for each i the viscous force of Eq. 10 from the images of
// Coulomb floors and walls, weighted by their mu (j's record, kMu; 0 for all other particles), into
// floor_push[i]: a normal force of the floor that its friction must follow (CoulombTraction).
template <int D, bool Friction = false>
struct ForcePass {
  Particles<D>& P;
  ForceParameters k;
  Vec<D> gravity;
  const double* records = nullptr;   // pack(): the fields of every particle j
  Vec<D>* floor_push = nullptr;      // Friction only, per material particle

  // The record of j: rho, m, V, v, grad rho, sigma/rho^2 (Sym), the image's mu (Friction).
  static constexpr int kRho = 0, kMass = 1, kVolume = 2, kV = 3, kGradRho = 3 + D, kS = 3 + 2 * D,
                       kMu = kS + Sym<D>::n;
  static constexpr int kRecordWidth = 16;
  static_assert(kMu < kRecordWidth);
  static void pack(const Particles<D>& P, const double* image_mu, Records<kRecordWidth>& r) {
    r.resize(P.size());
#pragma omp parallel for schedule(static)
    for (std::size_t j = 0; j < P.size(); ++j) {
      double* o = r.row(j);
      o[kRho] = P.rho[j];
      o[kMass] = P.mass[j];
      o[kVolume] = P.volume[j];
      for (int q = 0; q < D; ++q) o[kV + q] = P.v[j][q], o[kGradRho + q] = P.grad_rho[j][q];
      const Sym<D> S = sym<D>(P.sigma_rho2[j]);
      for (int t = 0; t < Sym<D>::n; ++t) o[kS + t] = S.c[t];
      o[kMu] = image_mu ? image_mu[j] : 0.0;
      for (int t = kMu + 1; t < kRecordWidth; ++t) o[t] = 0.0;
    }
  }

  struct Acc {
    double drho = 0.0;
    Vec<D> dv = Vec<D>::Zero();
    Vec<D> shift = Vec<D>::Zero();
    // Per-i values and the constant factors of Eqs. 9-10 and 28, computed once per i.
    double rho_i, visc_i;  // visc_i = alpha h c rho0 / rho_i
    Vec<D> v_i, grad_rho_i;
    Sym<D> sigma_rho2_i;
    Vec<D> floor_push = Vec<D>::Zero();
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
    a.sigma_rho2_i = sym<D>(P.sigma_rho2[i]);
    return a;
  }
  // One SIMD lane per pair: the fields of j come from their records (c.field), and the sums
  // run in per-lane partial sums (in the same order on any number of ranks).
  [[gnu::always_inline]] void interact_block(Acc& a, std::size_t, const PairBlock<D>& c) const {
    const double* const* F = c.field;
    // Particle indices fit 32 bits (the neighbour lists hold them so).
    const std::uint32_t n_material = P.n_material, n_owned = P.n_owned(),
                        halo_walls = std::min<std::size_t>(P.halo_wall_begin, UINT32_MAX);
    const double rhoi = a.rho_i, visc_i = a.visc_i, diffusion_ = diffusion, eta2_ = eta2, inv_w_dx_ = inv_w_dx;
    double vi[D], gri[D];
    for (int q = 0; q < D; ++q) vi[q] = a.v_i[q], gri[q] = a.grad_rho_i[q];
    const Sym<D> Si = a.sigma_rho2_i;
    // Scalar accumulators (array sections do not vectorise with GCC 12): x, y (3D only), z.
    double drho = 0.0, dv0 = 0.0, dv1 = 0.0, dv2 = 0.0, sh0 = 0.0, sh1 = 0.0, sh2 = 0.0;
    double fv0 = 0.0, fv1 = 0.0, fv2 = 0.0;
#pragma omp simd reduction(+ : drho, dv0, dv1, dv2, sh0, sh1, sh2, fv0, fv1, fv2)
    for (int s = 0; s < c.n; ++s) {
      const std::uint32_t j = c.j[s];
      const bool wall = (j >= n_material) & ((j < n_owned) | (j >= halo_walls));  // no branch
      const double mj = F[kMass][s], Vj = F[kVolume][s], rhoj = F[kRho][s];
      Lane<D> x, g, vij;
      Sym<D> Sj;
      for (int q = 0; q < D; ++q) {
        x.c[q] = c.xij[q][s];
        g.c[q] = x.c[q] * c.f[s];
        vij.c[q] = vi[q] - F[kV + q][s];
      }
      for (int t = 0; t < Sym<D>::n; ++t) Sj.c[t] = F[kS + t][s];
      // Eq. 7: walls are fixed, so the continuity term sees their true (zero) velocity.
      // Eqs. 9, 11: delta-SPH between material particles (and their images) only.
      const double coef = -2.0 * (rhoj - rhoi) / c.r2[s];
      double vg = 0.0, vig = 0.0, psig = 0.0;
      for (int q = 0; q < D; ++q) {
        vg += vij.c[q] * g.c[q];
        vig += vi[q] * g.c[q];
        psig += (coef * x.c[q] - (gri[q] + F[kGradRho + q][s])) * g.c[q];
      }
      drho += wall ? rhoi * Vj * vig : rhoi * Vj * vg + diffusion_ * Vj * psig;
      const Lane<D> acc = pair_acceleration<D>(mj, Vj, Si, Sj, visc_i, vij, x, c.r2[s], g, eta2_);
      // Eq. 28 sum: [1 + 0.2 (W_ij / W(dx))^4] grad_i W_ij m_j / (rho_i + rho_j).
      const double ratio = c.w[s] * inv_w_dx_;
      const double r2 = ratio * ratio;
      const double sc = (1.0 + 0.2 * r2 * r2) * mj / (rhoi + rhoj);
      dv0 += acc.c[0];
      sh0 += sc * g.c[0];
      if constexpr (D == 3) {
        dv1 += acc.c[1];
        sh1 += sc * g.c[1];
      }
      dv2 += acc.c[D - 1];
      sh2 += sc * g.c[D - 1];
      if constexpr (Friction) {  // the Eq. 10 part of acc, times the image's mu
        double vx = 0.0;
        for (int q = 0; q < D; ++q) vx += vij.c[q] * x.c[q];
        const double pv = vx < 0.0 ? F[kMu][s] * visc_i * Vj * vx / (c.r2[s] + eta2_) : 0.0;
        fv0 += pv * g.c[0];
        if constexpr (D == 3) fv1 += pv * g.c[1];
        fv2 += pv * g.c[D - 1];
      }
    }
    if constexpr (Friction) {
      a.floor_push[0] += fv0;
      if constexpr (D == 3) a.floor_push[1] += fv1;
      a.floor_push[D - 1] += fv2;
    }
    a.drho += drho;
    a.dv[0] += dv0;
    a.shift[0] += sh0;
    if constexpr (D == 3) {
      a.dv[1] += dv1;
      a.shift[1] += sh1;
    }
    a.dv[D - 1] += dv2;
    a.shift[D - 1] += sh2;
  }
  void finish(std::size_t i, Acc& a) const {
    P.drho[i] = a.drho;
    P.dv[i] = a.dv + gravity;
    P.shift[i] = a.shift;
    if constexpr (Friction) floor_push[i] = a.floor_push;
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
    const double visc_i = k.alpha * k.h * k.sound_speed * k.rho0 / P.rho[i];
    const Lane<D> acc = pair_acceleration<D>(P.mass[w], P.volume[w], sym<D>(P.sigma_rho2[i]), sym<D>(P.sigma_rho2[w]),
                                             visc_i, lane<D>(P.v[i] - P.v[w]), lane<D>(-pw.xij), pw.r2,
                                             lane<D>(-pw.grad_w), eta2);  // seen from i
    for (int q = 0; q < D; ++q) a.f[q] -= P.mass[i] * acc.c[q];
  }
  void finish(std::size_t w, Acc& a) const { force[w - first] = a.f; }
};

}  // namespace sph

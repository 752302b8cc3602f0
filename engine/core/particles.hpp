#pragma once
// Particles as a struct of arrays. Index ranges:
//   [0, n_material)                      material particles (integrated)
//   [n_material, n_material + n_wall)    fixed virtual particles of no-slip walls
//   [n_owned(), size())                  ghosts: mirror / periodic images of material, then
//                                        (parallel runs) halo particles of other ranks, whose
//                                        walls sit last, from halo_wall_begin on
// The arrays read by the pair loops (the evaluation state) are kept apart from the
// integrator state (step-start values and derivatives), which exists for material only.
#include <algorithm>
#include <cstdint>
#include <vector>

#include "core/types.hpp"

namespace sph {

template <int D>
struct Particles {
  // Evaluation state, all particles.
  std::vector<Vec<D>> x;       // position (at the mid-increment during a step)
  std::vector<Vec<D>> v;       // velocity; for walls the extrapolated no-slip velocity
  std::vector<double> rho;     // density
  std::vector<double> p;       // pressure (Eq. 15, or extrapolated on walls)
  std::vector<double> mass;
  std::vector<Mat<D>> sigma;   // Cauchy stress (Eq. 14)
  std::vector<Vec<D>> grad_rho;  // renormalised density gradient (Eq. 12)
  std::vector<double> volume;       // m / rho, refreshed before the first pass
  std::vector<Mat<D>> sigma_rho2;   // sigma / rho^2, refreshed before the second pass
  // Global ordering key of every particle (material id << 16, walls after the material, images
  // (source key | transform)): the neighbour search orders the particles of a cell by it, so
  // sums over neighbours run in the same order on any number of ranks.
  std::vector<std::uint64_t> key;

  // Computed in the first pass, material only.
  std::vector<Mat<D>> grad_v;       // renormalised velocity gradient
  std::vector<double> kernel_sum;   // W~ (Eq. 33)
  std::vector<Vec<D>> surface_normal;  // grad W~: points into the material near a surface
  std::vector<double> strain_rate;  // ||gamma_dot||

  // Integrator state, material only.
  std::vector<Vec<D>> x_n, v_n;
  std::vector<double> rho_n;
  std::vector<Vec<D>> dv;      // Dv/Dt of the last force pass
  std::vector<double> drho;    // Drho/Dt of the last force pass
  std::vector<Vec<D>> shift;   // delta r of Eq. 28
  std::vector<std::int64_t> id;  // stable particle id (for messages and output)
  std::vector<Vec<D>> unwrap;    // total periodic shift applied: x_n - unwrap is continuous

  // Ghost bookkeeping: ghost n_owned()+k images this rank's material particle ghost_source[k]
  // (the halo follows this rank's images).
  std::vector<std::uint32_t> ghost_source;
  std::vector<std::uint16_t> ghost_transform;

  std::size_t n_material = 0;
  std::size_t n_wall = 0;
  std::size_t halo_wall_begin = static_cast<std::size_t>(-1);  // walls of other ranks: [this, size())

  // The low 16 bits of a key hold the image transform: 0 for a particle itself.
  static constexpr std::uint64_t image_bits = 0xFFFF;

  std::size_t n_owned() const { return n_material + n_wall; }
  // This rank's images of its own material: [n_owned(), images_end()).
  std::size_t images_end() const { return n_owned() + ghost_source.size(); }
  // An image of a material particle (this rank's, or one in the halo).
  bool is_image(std::size_t j) const { return (key[j] & image_bits) != 0; }
  std::size_t size() const { return x.size(); }
  bool is_wall(std::size_t j) const {
    return j >= n_material && (j < n_owned() || j >= halo_wall_begin);
  }

  // Keys from the material ids and the wall order (walls numbered after the largest id).
  void assign_keys() {
    std::uint64_t next = 0;
    for (std::size_t i = 0; i < n_material; ++i) next = std::max<std::uint64_t>(next, id[i] + 1);
    key.resize(n_owned());
    for (std::size_t i = 0; i < n_material; ++i) key[i] = static_cast<std::uint64_t>(id[i]) << 16;
    for (std::size_t w = 0; w < n_wall; ++w) key[n_material + w] = (next + w) << 16;
  }

  // Resize the evaluation arrays to `n` (ghosts are appended or dropped at the end).
  void resize_all(std::size_t n) {
    x.resize(n); v.resize(n); rho.resize(n); p.resize(n); mass.resize(n);
    sigma.resize(n, Mat<D>::Zero()); grad_rho.resize(n, Vec<D>::Zero());
    key.resize(n);
    if (n <= n_owned()) halo_wall_begin = static_cast<std::size_t>(-1);
  }
  // Derived per-particle factors that the passes read: m/rho before the first pass, and
  // sigma/rho^2 (with m/rho again, walls having new densities) before the second.
  void refresh_volume() {
    volume.resize(size());
#pragma omp parallel for schedule(static)
    for (std::size_t j = 0; j < size(); ++j) volume[j] = mass[j] / rho[j];
  }
  void refresh_sigma_rho2() {
    refresh_volume();
    sigma_rho2.resize(size());
#pragma omp parallel for schedule(static)
    for (std::size_t j = 0; j < size(); ++j) sigma_rho2[j] = sigma[j] / (rho[j] * rho[j]);
  }

  void resize_material_state() {
    const std::size_t n = n_material;
    grad_v.resize(n, Mat<D>::Zero()); kernel_sum.resize(n, 0.0);
    surface_normal.resize(n, Vec<D>::Zero()); strain_rate.resize(n, 0.0);
    x_n.resize(n); v_n.resize(n); rho_n.resize(n);
    dv.resize(n, Vec<D>::Zero()); drho.resize(n, 0.0); shift.resize(n, Vec<D>::Zero());
    id.resize(n);
    unwrap.resize(n, Vec<D>::Zero());
  }
};

}  // namespace sph

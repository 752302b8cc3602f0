#pragma once
// Particles as a struct of arrays. Index ranges:
//   [0, n_material)                      material particles (integrated)
//   [n_material, n_material + n_wall)    fixed virtual particles of no-slip walls
//   [n_owned(), size())                  ghosts: mirror / periodic images of material, then
//                                        (parallel runs) halo particles of other ranks, whose
//                                        walls sit last, from halo_wall_begin on
// The arrays read by the pair loops (the evaluation state) are kept apart from the
// integrator state (step-start values and derivatives), which exists for material only.
//
// Every per-particle array is listed once, in Particles::for_each_field, with its kind. That
// list drives the reordering of the material (reorder_fields), the migration of owned
// particles between ranks (parallel/decomposition.hpp) and the checkpoint (sim/checkpoint.hpp):
// an array added there is carried by all three.
#include <algorithm>
#include <cstdint>
#include <type_traits>
#include <vector>

#include "core/types.hpp"

namespace sph {

enum class FieldKind {
  evaluation,  // material and walls (and ghosts): what the pair loops read
  identity,    // material only: the stable id, which travels even without the integrator state
  integrator,  // material only: what the next step starts from (step-start values and rates)
  derived,     // material only: recomputed by every step's passes, read by probes between steps
  scratch,     // refreshed before each pass that reads it: never reordered, migrated or saved
};

struct FieldInfo {
  const char* name;  // the checkpoint's dataset name
  FieldKind kind;
  // In the checkpoint (material rows): every integrator field, the evaluation fields a
  // restart cannot rebuild from them, and the fields a sleeping particle keeps frozen (its
  // pressure, stress and first-pass gradients: no step recomputes them while it sleeps).
  bool saved = false;
};

// Zero of a field's element type (Eigen's default constructor leaves the values undefined).
template <class T>
T zero_value() {
  if constexpr (std::is_arithmetic_v<T>) return T(0);
  else return T::Zero();
}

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
  // Sleep (Solver, numerics.sleep): the steps that material particle i and its material
  // neighbours have stayed slower than the sleep speed, up to sleep_steps + 1. At sleep_steps
  // it is asleep (v = 0, not integrated, its fields frozen); above it, frozen for a whole
  // step. Ghosts carry their source's; walls 0.
  std::vector<double> calm;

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

  // Every per-particle array of a particle set, in one order: f(FieldInfo, array). `Self` is
  // the set (a Particles<D>, const or not, or a type derived from it that appends its own
  // arrays after calling this).
  template <class Self, class F>
  static void for_each_field(Self& P, F&& f) {
    using K = FieldKind;
    f(FieldInfo{"x", K::evaluation}, P.x);
    f(FieldInfo{"v", K::evaluation}, P.v);
    f(FieldInfo{"rho", K::evaluation}, P.rho);
    f(FieldInfo{"p", K::evaluation, true}, P.p);
    f(FieldInfo{"mass", K::evaluation, true}, P.mass);
    f(FieldInfo{"sigma", K::evaluation, true}, P.sigma);
    f(FieldInfo{"grad_rho", K::evaluation, true}, P.grad_rho);
    f(FieldInfo{"key", K::evaluation}, P.key);
    f(FieldInfo{"calm", K::evaluation, true}, P.calm);
    f(FieldInfo{"id", K::identity}, P.id);
    f(FieldInfo{"grad_v", K::derived, true}, P.grad_v);
    f(FieldInfo{"kernel_sum", K::derived, true}, P.kernel_sum);
    f(FieldInfo{"surface_normal", K::derived, true}, P.surface_normal);
    f(FieldInfo{"strain_rate", K::derived, true}, P.strain_rate);
    f(FieldInfo{"x_n", K::integrator, true}, P.x_n);
    f(FieldInfo{"v_n", K::integrator, true}, P.v_n);
    f(FieldInfo{"rho_n", K::integrator, true}, P.rho_n);
    f(FieldInfo{"dv", K::integrator, true}, P.dv);
    f(FieldInfo{"drho", K::integrator, true}, P.drho);
    f(FieldInfo{"shift", K::derived}, P.shift);
    f(FieldInfo{"unwrap", K::integrator, true}, P.unwrap);
    f(FieldInfo{"volume", K::scratch}, P.volume);
    f(FieldInfo{"sigma_rho2", K::scratch}, P.sigma_rho2);
  }

  // Resize the evaluation arrays to `n` (ghosts are appended or dropped at the end).
  void resize_all(std::size_t n) { resize_evaluation(*this, n); }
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

  // The material-only arrays to n_material rows (new rows zero).
  void resize_material_state() { resize_material(*this); }
};

template <class Set>
void resize_evaluation(Set& P, std::size_t n) {
  Set::for_each_field(P, [&](const FieldInfo& f, auto& a) {
    using T = typename std::decay_t<decltype(a)>::value_type;
    if (f.kind == FieldKind::evaluation) a.resize(n, zero_value<T>());
  });
  if (n <= P.n_owned()) P.halo_wall_begin = static_cast<std::size_t>(-1);
}

template <class Set>
void resize_material(Set& P) {
  Set::for_each_field(P, [&](const FieldInfo& f, auto& a) {
    using T = typename std::decay_t<decltype(a)>::value_type;
    if (f.kind != FieldKind::evaluation && f.kind != FieldKind::scratch) a.resize(P.n_material, zero_value<T>());
  });
}

// Keeps material particles order[0..n_keep) in that order and drops the rest, in every
// field but the scratch ones; the walls follow the material in the evaluation fields. Ghosts
// are dropped.
template <class Set>
void reorder_fields(Set& P, const std::vector<std::uint32_t>& order, std::size_t n_keep) {
  resize_evaluation(P, P.n_owned());
  Set::for_each_field(P, [&](const FieldInfo& f, auto& a) {
    if (f.kind == FieldKind::scratch) return;
    using T = typename std::decay_t<decltype(a)>::value_type;
    const bool walls = f.kind == FieldKind::evaluation;
    std::vector<T> out;
    out.reserve(n_keep + (walls ? P.n_wall : 0));
    for (std::size_t k = 0; k < n_keep; ++k) out.push_back(a[order[k]]);
    if (walls)
      for (std::size_t w = P.n_material; w < P.n_owned(); ++w) out.push_back(a[w]);
    a.swap(out);
  });
  P.n_material = n_keep;
  P.ghost_source.clear();
  P.ghost_transform.clear();
}

}  // namespace sph

#pragma once
// Solver's images of the boundary planes (part of core/solver.hpp, included at its end).
// Each ImageGenerator maps a point across one free-slip, Coulomb or periodic plane; an image
// of a particle is made by every non-empty subset of the generators within reach of it, with
// at most one generator per group (the two planes of a periodic pair, say), by the composite
// isometry of the subset. Images follow their source's v (rotated), rho, p and mass, and, in
// the second exchange, its stress and density gradient; across a Coulomb plane the stress
// carries the wall's traction (CoulombTraction::image_stress_increment).
#include "core/solver.hpp"

namespace sph {

// The mu of each image of a Coulomb floor or wall, this rank's or the halo's (the largest
// for an edge image; 0 for all others): empty when no mirror has friction.
template <int D, class Rheology>
inline void Solver<D, Rheology>::find_friction_images() {
  image_mu_.clear();
  if (std::none_of(images_.begin(), images_.end(), [](const auto& g) { return g.friction > 0.0; })) return;
  image_mu_.assign(P.size(), 0.0);
  for (std::size_t j = P.n_owned(); j < P.size(); ++j) {
    for (const int fr : friction_of_[P.key[j] & Particles<D>::image_bits])
      image_mu_[j] = std::max(image_mu_[j], images_[fr].friction);
  }
}

template <int D, class Rheology>
inline void Solver<D, Rheology>::make_images() {
  const std::size_t n_owned = P.n_owned();
  P.resize_all(n_owned);
  P.ghost_source.clear();
  P.ghost_transform.clear();
  if (images_.empty()) return;
  const double reach = list_radius();
  const std::size_t G = images_.size();
  if (composite_.empty()) build_composites();
  for (std::size_t i = 0; i < P.n_material; ++i) {
    unsigned near = 0;
    for (std::size_t g = 0; g < G; ++g)
      if (images_[g].near(P.x[i], reach)) near |= 1u << g;
    if (!near) continue;
    // Every non-empty subset of the nearby generators, one per group at most.
    for (unsigned s = near; s; s = (s - 1) & near) {
      if (!valid_subset_[s]) continue;
      const Vec<D> xg = composite_[s].apply(P.x[i]);
      P.ghost_source.push_back(static_cast<std::uint32_t>(i));
      P.ghost_transform.push_back(static_cast<std::uint16_t>(s));
      P.x.push_back(xg);
      P.key.push_back(P.key[i] | s);
    }
  }
  const std::size_t n = P.x.size();
  P.resize_all(n);  // the other evaluation fields of the images
  copy_image_fields(/*with_stress=*/false);
}

template <int D, class Rheology>
inline void Solver<D, Rheology>::build_composites() {
  const std::size_t G = images_.size();
  composite_.assign(std::size_t(1) << G, Isometry<D>{});
  valid_subset_.assign(std::size_t(1) << G, true);
  friction_of_.assign(std::size_t(1) << G, {});
  for (unsigned s = 1; s < (1u << G); ++s) {
    Isometry<D> m;
    unsigned groups = 0;
    for (std::size_t g = 0; g < G; ++g)
      if (s & (1u << g)) {
        const unsigned bit = 1u << images_[g].group;
        if (groups & bit) valid_subset_[s] = false;
        groups |= bit;
        m = m.then(images_[g].map);
        if (images_[g].friction > 0.0) friction_of_[s].push_back(static_cast<int>(g));
      }
    composite_[s] = m;
  }
}

template <int D, class Rheology>
inline void Solver<D, Rheology>::copy_image_fields(bool with_stress) {
  const std::size_t base = P.n_owned();
  const std::size_t ng = P.ghost_source.size();
#pragma omp parallel for schedule(static)
  for (std::size_t k = 0; k < ng; ++k) {
    const std::size_t g = base + k, s = P.ghost_source[k];
    const Mat<D>& R = composite_[P.ghost_transform[k]].R;
    if (!with_stress) {
      P.x[g] = composite_[P.ghost_transform[k]].apply(P.x[s]);
      P.v[g] = R * P.v[s];
      P.rho[g] = P.rho[s];
      P.p[g] = P.p[s];
      P.mass[g] = P.mass[s];
      P.calm[g] = P.calm[s];
    } else {
      // An image across Coulomb floors or walls carries their tractions in its stress (an
      // edge image both: the mirror of each one's image in the other).
      Mat<D> sigma = P.sigma[s];
      for (const int fr : friction_of_[P.ghost_transform[k]]) {
        const ImageGenerator<D>& plane = images_[fr];
        const CoulombTraction<D> coulomb{plane.friction, par_.dx / par_.dt};
        const Vec<D>& n = plane.normal;
        sigma += CoulombTraction<D>::image_stress_increment(n, coulomb.traction(n, P.sigma[s], P.rho[s], P.v[s]));
      }
      P.sigma[g] = R * sigma * R.transpose();
      P.grad_rho[g] = R * P.grad_rho[s];
      P.p[g] = P.p[s];
    }
  }
}

}  // namespace sph

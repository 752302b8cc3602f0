#pragma once
// A seeded perturbation of the initial material lattice ([resolution] jitter and seed): each
// material particle moves by a displacement whose components are uniform in [-a, a) with
// a = jitter dx / sqrt(D), so |displacement| <= jitter dx. The displacement of a particle is a
// function of (seed, particle id, axis) alone, from the SplitMix64 finaliser (a counter-based
// generator): it does not depend on the order particles are made in, on the rank count, or on
// the standard library's distributions. Mass, density and pressure stay those of the lattice
// point. jitter = 0 leaves every bit of the lattice unchanged.
#include <cmath>
#include <cstdint>

#include "core/particles.hpp"

namespace sph {

// SplitMix64's output function (Steele, Lea and Flood 2014) on a counter.
constexpr std::uint64_t splitmix64(std::uint64_t z) {
  z += 0x9e3779b97f4a7c15ull;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

// A number uniform in [-1, 1) on a 2^-52 grid, from the counter (seed, id, axis).
inline double jitter_unit(std::uint64_t seed, std::int64_t id, int axis) {
  const std::uint64_t h =
      splitmix64(splitmix64(splitmix64(seed) ^ static_cast<std::uint64_t>(id)) + static_cast<std::uint64_t>(axis));
  return static_cast<double>(h >> 11) * 0x1.0p-52 - 1.0;
}

// Displaces the material particles [0, n_material) of P.
template <int D>
void jitter_material(Particles<D>& P, double jitter, double dx, std::uint64_t seed) {
  if (jitter == 0.0) return;
  const double a = jitter * dx / std::sqrt(static_cast<double>(D));
  for (std::size_t i = 0; i < P.n_material; ++i)
    for (int k = 0; k < D; ++k) P.x[i][k] += a * jitter_unit(seed, P.id[i], k);
}

}  // namespace sph

#pragma once
// Solver::enforce_domain (part of core/solver.hpp, included at its end): after each step,
// particles past a periodic plane wrap to its partner, past a symmetry plane are reflected,
// past an open plane leave the run (their count, mass and energy are kept), and the watchdog
// stops the run on a non-finite state, a density outside [(1-b) rho0, (1+b) rho0], or a
// particle more than dx/2 beyond a wall or inside a structure.
#include "core/solver.hpp"

namespace sph {

template <int D, class Rheology>
inline std::optional<Failure> Solver<D, Rheology>::enforce_domain() {
  std::vector<char> remove;
  std::optional<Failure> failure;
  const double lo = (1.0 - par_.density_bound) * par_.rho0, hi = (1.0 + par_.density_bound) * par_.rho0;
  const double c2 = par_.sound_speed * par_.sound_speed;
  for (std::size_t i = 0; i < P.n_material && !failure; ++i) {
    auto fail = [&](const std::string& cause) { failure = Failure{P.id[i], step_, cause}; };
    if (!P.x_n[i].allFinite() || !P.v_n[i].allFinite() || !std::isfinite(P.rho_n[i])) {
      fail("NaN or infinite position, velocity or density");
      break;
    }
    // Weak compressibility holds while the flow stays far below the sound speed (Mach 0.1 by
    // design); a particle at the sound speed has left the scheme's range: the run diverged.
    if (P.v_n[i].squaredNorm() > c2) {
      fail("speed " + std::to_string(P.v_n[i].norm()) + " m/s above the sound speed " +
           std::to_string(par_.sound_speed) + " m/s");
      break;
    }
    if (P.rho_n[i] < lo || P.rho_n[i] > hi) {
      fail("density " + std::to_string(P.rho_n[i]) + " kg/m3 left [" + std::to_string(lo) + ", " +
           std::to_string(hi) + "]");
      break;
    }
    for (const auto& pl : planes_) {
      const double d = pl.distance(P.x_n[i]);
      if (d >= 0.0) continue;
      if (pl.kind == PlaneKind::open) {
        if (remove.empty()) remove.assign(P.n_material, 0);
        remove[i] = 1;
      } else if (pl.kind == PlaneKind::symmetry) {
        P.x_n[i] -= (2.0 * d) * pl.normal;
        P.v_n[i] -= (2.0 * P.v_n[i].dot(pl.normal)) * pl.normal;
      } else if (pl.kind == PlaneKind::periodic) {
        // The partner plane lies `period` away along the normal.
        P.x_n[i] += period_ * pl.normal;
        P.unwrap[i] += period_ * pl.normal;
        rebuild_ = true;
      } else {
        max_penetration_ = std::max(max_penetration_, -d);
        if (d < -0.5 * par_.dx) {
          fail("passed through a wall (" + std::to_string(-d) + " m beyond it)");
          break;
        }
      }
    }
    for (std::size_t b = 0; b < solids_.size(); ++b) {
      Vec<D> n;
      const double d = -solids_[b].clearance(P.x_n[i], n);
      if (d <= 0.0) continue;
      max_penetration_ = std::max(max_penetration_, d);
      if (d > 0.5 * par_.dx) {
        Eigen::Index axis = 0;
        n.cwiseAbs().maxCoeff(&axis);
        fail("entered structure " + std::to_string(b) + " (" + std::to_string(d) + " m inside it, nearest face " +
             (n.sum() < 0 ? "-" : "+") + "xyz"[D == 2 && axis == 1 ? 2 : static_cast<int>(axis)] + ")");
        break;
      }
    }
  }
  if (failure) return failure;
  if (!remove.empty()) {
    std::vector<std::uint32_t> order;
    for (std::uint32_t i = 0; i < P.n_material; ++i)
      if (!remove[i]) order.push_back(i);
      else {
        ++removed_;
        removed_mass_ += P.mass[i];
        removed_energy_ += P.mass[i] * (0.5 * P.v_n[i].squaredNorm() - gravity_.dot(P.x_n[i] - P.unwrap[i]));
      }
    reorder_material(order, order.size());
    rebuild_ = true;
  }
  return std::nullopt;
}

}  // namespace sph

#pragma once
// Measurements on the particle state (Sec. 3-4). Pure functions: no I/O, no MPI.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <optional>
#include <vector>

#include "core/kernel.hpp"
#include "core/neighbours.hpp"
#include "core/particles.hpp"

namespace sph {

// A particle belongs to the continuum when its kernel sum W~ (Eq. 33), the walls' virtual
// particles included, is at least this: scattered grains do not move the front or a gauge.
// (The walls' share, about 0.29 next to a floor, lets a monolayer on the floor count; over the
// material alone a thin tongue counts differently in 2D and 3D: docs/limitations.md.)
inline constexpr double continuum_kernel_sum = 0.5;

template <int D>
bool in_continuum(const Particles<D>& P, std::size_t i) {
  return P.kernel_sum[i] >= continuum_kernel_sum;
}

template <int D>
struct Energies {
  double kinetic = 0.0;
  double potential = 0.0;
};

// Eqs. 36-37: E_K = sum 1/2 m v^2; E_P = sum m |g| z_global, where z_global is the elevation
// along -g above the datum point, of the unwrapped position on a periodic domain (a layer
// on an infinite incline keeps losing potential energy as it slides).
template <int D>
Energies<D> energies(const Particles<D>& P, const Vec<D>& gravity, const Vec<D>& datum) {
  double ek = 0.0, ep = 0.0;
#pragma omp parallel for reduction(+ : ek, ep) schedule(static)
  for (std::size_t i = 0; i < P.n_material; ++i) {
    ek += 0.5 * P.mass[i] * P.v_n[i].squaredNorm();
    ep -= P.mass[i] * gravity.dot(P.x_n[i] - P.unwrap[i] - datum);
  }
  return {ek, ep};
}

template <int D>
double total_mass(const Particles<D>& P) {
  double m = 0.0;
  for (std::size_t i = 0; i < P.n_material; ++i) m += P.mass[i];
  return m;
}

template <int D>
double max_speed(const Particles<D>& P) {
  double v2 = 0.0;
  for (std::size_t i = 0; i < P.n_material; ++i) v2 = std::max(v2, P.v_n[i].squaredNorm());
  return std::sqrt(v2);
}

// The front: the largest distance along the floor, along(x), of a continuum particle, plus
// half a spacing (the edge of its volume), so that a block filling [0, L] has its front at L.
template <int D, class Along>
double front_position(const Particles<D>& P, double dx, Along&& along) {
  double front = -1e300;
  for (std::size_t i = 0; i < P.n_material; ++i)
    if (in_continuum(P, i)) front = std::max(front, along(P.x_n[i]));
  return front > -1e299 ? front + 0.5 * dx : 0.0;
}

// The bulk volume (m / rho0) of the material past a section: along(x) > distance.
template <int D, class Along>
double volume_past(const Particles<D>& P, double rho0, double distance, Along&& along) {
  double v = 0.0;
  for (std::size_t i = 0; i < P.n_material; ++i)
    if (along(P.x_n[i]) > distance) v += P.mass[i] / rho0;
  return v;
}

// Corrected (Shepard) SPH interpolation of the pressure at points, as the paper measures it
// on a structure's face: p(x) = sum p_j V_j W(x - x_j) / sum V_j W(x - x_j) over material and
// image particles (evaluation state). A point whose sum V_j W is below `min_support` is dry
// and reads 0: a few scattered grains do not load a face.
//
// On many ranks the two sums are taken over each rank's own material and images (never the
// halo, which other ranks own), summed over the ranks, and only then divided: sums[2k] is the
// numerator of point k, sums[2k + 1] its denominator.
template <int D>
std::vector<double> pressure_sums(const Particles<D>& P, const WendlandC2<D>& kernel,
                                  const std::vector<Vec<D>>& points) {
  std::vector<Vec<D>> xs;
  std::vector<std::uint32_t> idx;
  auto own = [&](std::size_t j) {
    xs.push_back(P.x[j]);
    idx.push_back(static_cast<std::uint32_t>(j));
  };
  for (std::size_t j = 0; j < P.n_material; ++j) own(j);
  for (std::size_t j = P.n_owned(); j < std::min(P.images_end(), P.size()); ++j) own(j);
  std::vector<double> sums(2 * points.size(), 0.0);
  if (xs.empty()) return sums;
  CellGrid<D> grid;
  grid.build(xs, kernel.support());
  const double r2max = kernel.support() * kernel.support();
  for (std::size_t k = 0; k < points.size(); ++k) {
    double num = 0.0, den = 0.0;
    grid.for_each_candidate(points[k], [&](std::uint32_t q) {
      const double r2 = (points[k] - xs[q]).squaredNorm();
      if (r2 >= r2max) return;
      const std::size_t j = idx[q];
      const double vw = P.mass[j] / P.rho[j] * kernel.W(std::sqrt(r2));
      num += P.p[j] * vw;
      den += vw;
    });
    sums[2 * k] = num;
    sums[2 * k + 1] = den;
  }
  return sums;
}

// The pressures from the (rank-summed) sums of pressure_sums().
inline std::vector<double> shepard_pressure(const std::vector<double>& sums, double min_support) {
  std::vector<double> out(sums.size() / 2, 0.0);
  for (std::size_t k = 0; k < out.size(); ++k) {
    const double num = sums[2 * k], den = sums[2 * k + 1];
    out[k] = den >= min_support ? num / den : 0.0;
  }
  return out;
}

// One rank's interpolation (serial runs and tests).
template <int D>
std::vector<double> interpolate_pressure(const Particles<D>& P, const WendlandC2<D>& kernel,
                                         const std::vector<Vec<D>>& points, double min_support) {
  return shepard_pressure(pressure_sums(P, kernel, points), min_support);
}

// Groups of wall particles found by their keys, on whatever rank they are (walls migrate,
// their keys travel with them): group g holds the keys [lo, hi) of its ranges.
class KeyGroups {
 public:
  void add(std::uint64_t lo, std::uint64_t hi, std::size_t group) {
    if (lo >= hi) return;
    const auto at = std::lower_bound(ranges_.begin(), ranges_.end(), lo,
                                     [](const Range& r, std::uint64_t k) { return r.lo < k; });
    ranges_.insert(at, Range{lo, hi, group});
  }
  // The group holding `key`, or -1.
  long find(std::uint64_t key) const {
    auto at = std::upper_bound(ranges_.begin(), ranges_.end(), key,
                               [](std::uint64_t k, const Range& r) { return k < r.lo; });
    if (at == ranges_.begin()) return -1;
    --at;
    return key < at->hi ? static_cast<long>(at->group) : -1;
  }

 private:
  struct Range {
    std::uint64_t lo, hi;
    std::size_t group;
  };
  std::vector<Range> ranges_;  // sorted by lo, disjoint
};

// Where a gauge stands: the point of the floor under it, the floor's direction there and its
// normal into the material (z = 0 of a tank or of the slope, or the run-out floor).
template <int D>
struct GaugeLine {
  Vec<D> origin, along, normal;
  bool covers(const Vec<D>& x, double dx) const { return std::abs((x - origin).dot(along)) < dx; }
};

// Flow depth normal to the floor at the gauge: the top of the continuum particles within one
// spacing of it (along the floor), or 0 when there are none.
template <int D>
double gauge_depth(const Particles<D>& P, const GaugeLine<D>& g, double dx) {
  double top = 0.0;
  for (std::size_t i = 0; i < P.n_material; ++i) {
    if (!in_continuum(P, i) || !g.covers(P.x_n[i], dx)) continue;
    top = std::max(top, (P.x_n[i] - g.origin).dot(g.normal) + 0.5 * dx);
  }
  return top;
}

// The front's speed at a gauge that it reached at `arrival`: the slope of a least-squares
// line through the samples (t_k, front_k) within `window` of the arrival, so that a clump
// joining the front between two samples does not pass for speed. The samples end at the first
// whose front reached `stop` (the next structure's upstream face less the kernel support,
// where the structure's walls start to slow the front): from there on the front measures the
// impact, not the approach flow. Needs three samples; t ascending.
inline std::optional<double> front_speed(const std::vector<double>& t, const std::vector<double>& front,
                                         double arrival, double window, double stop) {
  double n = 0, st = 0, sf = 0, stt = 0, stf = 0;
  for (std::size_t k = 0; k < t.size() && k < front.size() && front[k] < stop; ++k)
    if (std::abs(t[k] - arrival) <= window + 1e-12) {
      const double dt = t[k] - arrival, f = front[k];
      n += 1; st += dt; sf += f; stt += dt * dt; stf += dt * f;
    }
  const double den = n * stt - st * st;
  if (n < 3 || !(den > 0)) return std::nullopt;
  return (n * stf - st * sf) / den;
}

}  // namespace sph

#pragma once
// Generic boundary pieces (Sec. 2.3). Geometry builders (tank, flume) describe a domain with
//   - fixed virtual particles for no-slip walls (placed by the builder, extrapolated here);
//   - image generators: mirror planes for free-slip walls and periodic shifts;
//   - domain planes, which the watchdog, the open-wall removal and the wall forces use.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "core/types.hpp"

namespace sph {

// x' = R x + offset; vectors map by R and tensors by R T R^T.
template <int D>
struct Isometry {
  Mat<D> R = Mat<D>::Identity();
  Vec<D> offset = Vec<D>::Zero();
  Vec<D> apply(const Vec<D>& x) const { return R * x + offset; }
  Isometry then(const Isometry& next) const { return {next.R * R, next.R * offset + next.offset}; }
};

// An image generator: material particles with (x - point).normal < reach get an image
// under `map`. Generators of the same group never combine (e.g. the two periodic ends).
template <int D>
struct ImageGenerator {
  Vec<D> point;
  Vec<D> normal;  // unit, pointing into the material
  Isometry<D> map;
  int group = 0;

  static ImageGenerator mirror(const Vec<D>& point, const Vec<D>& normal, int group) {
    ImageGenerator g{point, normal, {}, group};
    g.map.R = Mat<D>::Identity() - 2.0 * normal * normal.transpose();
    g.map.offset = 2.0 * point.dot(normal) * normal;
    return g;
  }
  // Material within reach of `point` (inside, along `normal`) is copied by `shift`.
  static ImageGenerator periodic(const Vec<D>& point, const Vec<D>& normal, const Vec<D>& shift,
                                 int group) {
    ImageGenerator g{point, normal, {}, group};
    g.map.offset = shift;
    return g;
  }
  bool near(const Vec<D>& x, double reach) const { return (x - point).dot(normal) < reach; }
};

// wall: material stays on its side (the watchdog fires half a spacing past it); open: what
// passes is removed; periodic: it re-enters at the partner plane; symmetry: a mirror plane of
// a reduced model (the edge of a strip), not a wall of the scene: what passes it is reflected
// back, as its mirror image in the whole scene would come through from the other side.
enum class PlaneKind : std::uint8_t { wall, open, periodic, symmetry };

// A planar side of the domain. Material must stay on the +normal side.
template <int D>
struct DomainPlane {
  Vec<D> point;
  Vec<D> normal;  // unit, into the material
  PlaneKind kind = PlaneKind::wall;
  bool repulsive = false;   // Eq. 21 acts on this plane (free-slip walls)
  double friction = 0.0;    // Coulomb coefficient mu of a friction floor (0: none)
  double distance(const Vec<D>& x) const { return (x - point).dot(normal); }
};

// A solid structure built of fixed virtual particles (a baffle, a check dam): material must
// stay out of the box [lo, hi]. depth(x) > 0 is how far x lies inside it.
template <int D>
struct SolidBox {
  Vec<D> lo, hi;
  double depth(const Vec<D>& x) const {
    double d = 1e300;
    for (int a = 0; a < D; ++a) d = std::min({d, x[a] - lo[a], hi[a] - x[a]});
    return d;
  }
  // The distance from x to the box (-depth inside it) and the unit normal n from the box
  // towards x: from the nearest point of the box (a face, an edge or a corner) outside, along
  // the nearest face's outward normal inside.
  double clearance(const Vec<D>& x, Vec<D>& n) const {
    const Vec<D> r = x - x.cwiseMax(lo).cwiseMin(hi);
    const double d = r.norm();
    if (d > 0.0) {
      n = r / d;
      return d;
    }
    double best = 1e300;
    for (int a = 0; a < D; ++a)
      for (const double side : {-1.0, 1.0}) {
        const double in = side < 0 ? x[a] - lo[a] : hi[a] - x[a];
        if (in < best) {
          best = in;
          n = side * Vec<D>::Unit(a);
        }
      }
    return -best;
  }
};

// Eq. 21: repulsive force per unit mass from a free-slip wall at normal distance d (< r0),
//   f = D ((r0/d)^4 - (r0/d)^2) n / d,  D = c^2, r0 = dx/4.
struct RepulsiveWall {
  double strength;  // D
  double r0;
  double magnitude(double d) const {
    if (d >= r0) return 0.0;
    const double dd = std::max(d, 1e-3 * r0);
    const double s = r0 / dd;
    const double s2 = s * s;
    return strength * (s2 * s2 - s2) / dd;
  }
};

// The contact of a structure (a baffle, a check dam) with a material particle that has got
// into it, at d < 0 along the nearest face's outward normal n (SolidBox::clearance): a linear
// spring-dashpot, as between the grains of DEM (Cundall & Strack 1979), per unit mass,
//   a = max(0, omega^2 (-d) - 2 zeta omega v.n) n,   zeta = 1 (critical damping),
// which pushes and never pulls, and on approach only removes energy from the normal motion.
// Not in the paper, whose structures are virtual particles alone at dx = 2.5 mm (8 across a
// baffle): the solver's "thin structures" explain why coarse runs need it and why not Eq. 21.
template <int D>
struct FaceContact {
  double omega;  // 1/s; 0: no contact
  Vec<D> acceleration(double d, const Vec<D>& n, const Vec<D>& v) const {
    if (!(omega > 0.0 && d < 0.0)) return Vec<D>::Zero();
    const double a = -omega * omega * d - 2.0 * omega * v.dot(n);
    return a > 0.0 ? Vec<D>(a * n) : Vec<D>::Zero();
  }
};

// Coulomb friction of a sliding floor on the first particle layer: the tangential
// acceleration is limited by mu sigma_n A / m and never reverses the tangential velocity
// within one step (static friction holds a particle whose predicted slip it can cancel).
template <int D>
struct CoulombFloor {
  double mu;
  double area;  // dx^(D-1), the floor area one particle of the first layer covers

  Vec<D> acceleration(const Vec<D>& normal, const Mat<D>& sigma, double mass, const Vec<D>& v,
                      const Vec<D>& a_other, double dt) const {
    const double sigma_n = std::max(0.0, -normal.dot(sigma * normal));
    const Vec<D> vt = v + dt * a_other;
    const Vec<D> slip = vt - vt.dot(normal) * normal;
    const double s = slip.norm();
    if (s == 0.0) return Vec<D>::Zero();
    const double a_max = mu * sigma_n * area / mass;
    return -std::min(a_max, s / dt) * slip / s;
  }
};

}  // namespace sph

#pragma once
// Generic boundary pieces (Sec. 2.3). Geometry builders (tank, flume) describe a domain with
//   - fixed virtual particles for no-slip walls (placed by the builder, extrapolated here);
//   - image generators: mirror planes for free-slip walls and periodic shifts;
//   - domain planes, which the watchdog, the open-wall removal and the wall contact use.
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
// A mirror that is one face of a kinked floor images only the material on its side of the
// kink: `side` (a unit normal through `side_point`; zero for none) bounds the sources. A
// mirror with friction (a Coulomb floor or wall) gives its images the stress of
// CoulombTraction.
template <int D>
struct ImageGenerator {
  Vec<D> point;
  Vec<D> normal;  // unit, pointing into the material
  Isometry<D> map;
  int group = 0;
  Vec<D> side_point = Vec<D>::Zero();
  Vec<D> side = Vec<D>::Zero();
  double friction = 0.0;  // Coulomb coefficient mu of a friction floor or wall (0: free slip)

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
  // Sources on the bounded side only: (x - side_point).side >= 0.
  ImageGenerator bounded(const Vec<D>& through, const Vec<D>& unit_normal) const {
    ImageGenerator g = *this;
    g.side_point = through;
    g.side = unit_normal;
    return g;
  }
  bool near(const Vec<D>& x, double reach) const {
    return (x - point).dot(normal) < reach && (x - side_point).dot(side) >= 0.0;
  }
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
  bool contact = false;     // the wall contact (FaceContact) acts on it: mirror walls and floors
  double friction = 0.0;    // Coulomb mu of a friction floor or wall, on the contact too (0: none)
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

// The contact of a wall or a structure with a material particle that has got past its face,
// at d < 0 along the face's normal n into the material (DomainPlane::distance, or
// SolidBox::clearance's nearest face): a linear spring-dashpot, as between the grains of DEM
// (Cundall & Strack 1979), per unit mass,
//   a = max(0, omega^2 (-d) - 2 zeta omega v.n) n,   zeta = 1 (critical damping),
// which pushes and never pulls, and on approach only removes energy from the normal motion.
// It replaces the paper's Eq. 21 on walls (the solver's "wall contact" says why) and adds to
// the virtual particles of structures at coarse dx (its "thin structures").
template <int D>
struct FaceContact {
  double omega;  // 1/s; 0: no contact
  Vec<D> acceleration(double d, const Vec<D>& n, const Vec<D>& v) const {
    if (!(omega > 0.0 && d < 0.0)) return Vec<D>::Zero();
    const double a = -omega * omega * d - 2.0 * omega * v.dot(n);
    return a > 0.0 ? Vec<D>(a * n) : Vec<D>::Zero();
  }
};

// Coulomb friction of a floor (or side wall) that the material slides on (our addition; the
// paper's floors are no-slip), imposed as a traction through the stress of its mirror images.
//
// In the symmetric momentum equation (Eq. 8), material over a plane with normal n and images
// under it, the force per unit area between the two sides is that of the mean of the two
// stresses, -(sigma_in + sigma_out) n / 2: a plain mirror (sigma_out = R sigma R^T) cancels
// the shear and keeps the pressure. The floor's friction is a tangential traction f on the
// material, and the image that carries it has the shear -sigma_in,tn - 2 f:
//   sigma_out = R (sigma + 2 S) R^T,  S = f (x) n + n (x) f  (R S R^T = -S),
//   f = -min(mu sigma_n, rho dx |v_t| / dt) v_t / |v_t|,
// with sigma_n = max(0, -n.sigma.n) the source's compressive normal stress and v_t its
// velocity along the floor. The images push the material off the floor with the same pairs'
// normal stresses, so on a sliding layer the floor's friction is mu times its normal force
// exactly. (Extrapolating sigma_n to the floor, + rho g_n d, counted the weight between the
// sources and the floor once more than the normal force does: 6% more friction, and 28% less
// acceleration on the 26 deg incline.)
// The second bound is static friction: the traction that stops a layer dx thick within one
// step; below mu sigma_n the floor holds, as a stiff damper, instead of reversing the slip.
// The traction acts across the kernel's depth, as a no-slip floor's shear does through its
// virtual particles; applied as a force on the first layer alone, that layer stuck and the
// material above slid over it on its internal friction.
template <int D>
struct CoulombTraction {
  double mu;
  double layer_per_step;  // dx / dt

  Vec<D> traction(const Vec<D>& n, const Mat<D>& sigma, double rho, const Vec<D>& v) const {
    const double sigma_n = std::max(0.0, -n.dot(sigma * n));
    const Vec<D> vt = v - v.dot(n) * n;
    const double s = vt.norm();
    if (s == 0.0) return Vec<D>::Zero();
    return -std::min(mu * sigma_n, rho * layer_per_step * s) / s * vt;
  }
  // A thin sheet rests on the wall contact more than on its pressure (a layer or two has p
  // near 0): that contact force a_n (per unit mass) has its friction too, mu a_n against the slip
  // predicted at the end of the step, v_t, and never reversing it within the step.
  Vec<D> contact(double a_n, const Vec<D>& n, const Vec<D>& v, double dt) const {
    const Vec<D> vt = v - v.dot(n) * n;
    const double s = vt.norm();
    if (s == 0.0) return Vec<D>::Zero();
    return -std::min(mu * a_n, s / dt) / s * vt;
  }
  // What the traction f adds to the source's stress sigma before the mirror R maps it: the
  // image's stress is R (sigma + image_stress_increment) R^T.
  static Mat<D> image_stress_increment(const Vec<D>& n, const Vec<D>& f) {
    return 2.0 * (f * n.transpose() + n * f.transpose());
  }
};

}  // namespace sph

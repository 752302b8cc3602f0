#include "geometry/tank.hpp"

#include "geometry/jitter.hpp"

#include <cmath>
#include <numbers>

#include <fmt/format.h>

namespace sph {

namespace {
double deg(double a) { return a * std::numbers::pi / 180.0; }
}  // namespace

SolverParameters solver_parameters(const Scene& s) {
  SolverParameters p;
  p.dx = s.resolution.dx;
  p.h = s.resolution.h_factor * s.resolution.dx;
  p.rho0 = s.material.density;
  p.sound_speed = s.numerics.sound_speed;
  p.alpha = s.numerics.artificial_viscosity;
  p.delta = s.numerics.density_diffusion;
  p.shifting = s.numerics.shifting;
  p.shifting_threshold = s.numerics.shifting_threshold;
  p.structure_contact = s.numerics.structure_contact;
  p.shifting_surface = s.numerics.shifting_surface;
  p.shifting_coefficient = s.numerics.shifting_coefficient;
  p.density_bound = s.numerics.density_bound;
  p.sleep = s.numerics.sleep;
  p.sleep_speed = s.numerics.sleep_speed;
  p.sleep_time = s.numerics.sleep_time;
  // A cohesionless granular material carries no tension: with the linear EOS even 1% of
  // dilation means a tension of 0.01 rho0 c^2 (20 kPa here), which holds a thinning sheet
  // together and tears it apart later (the 2D flume's tail, t = 6.7 s, rho = 0.44 rho0).
  if (s.material.model == MaterialModel::granular && s.numerics.tension_cutoff)
    p.density_floor = p.rho0;
  // Eq. 27, and the explicit viscous limit dt <= 0.125 h^2 rho0 / eta when eta > 0.
  p.dt = s.numerics.cfl * p.h / p.sound_speed;
  if (s.material.viscosity > 0.0)
    p.dt = std::min(p.dt, 0.125 * p.h * p.h * p.rho0 / s.material.viscosity);
  return p;
}

template <int D>
Vec<D> gravity_vector(const GravityConfig& g) {
  const double a = deg(g.angle);
  return to_solver<D>({g.g * std::sin(a), 0.0, -g.g * std::cos(a)});
}

int boundary_layers(const Scene& s) {
  if (s.numerics.boundary_layers > 0) return s.numerics.boundary_layers;
  return static_cast<int>(std::ceil(2.0 * s.resolution.h_factor - 1e-9));
}

template <int D>
Domain<D> build_tank(const Scene& s) {
  const TankConfig& t = s.tank;
  const double dx = s.resolution.dx;
  Domain<D> d;
  d.params = solver_parameters(s);
  d.gravity = gravity_vector<D>(s.gravity);
  d.datum = Vec<D>::Zero();
  const LinearEos eos{d.params.sound_speed, d.params.rho0};
  const double cell = std::pow(dx, D);

  if (t.periodic_x) {
    const double n = t.length / dx;
    if (std::abs(n - std::round(n)) > 1e-6)
      throw InputError(fmt::format("{}: tank.length = {}: expected a multiple of resolution.dx = {} "
                                   "when periodic_x = true", s.name, t.length, dx));
    d.period = t.length;
  }

  // Material: each block on the lattice x = (i + 1/2) dx, hydrostatic below its top
  // (p = rho0 g_n (z_top - z)) and at the density the EOS gives for that pressure. Every
  // particle has the mass rho0 dx^D, so the total is rho0 times the block volume and sums
  // to the same bits in any order.
  Particles<D>& P = d.particles;
  const double g_normal = -d.gravity[D - 1];
  std::int64_t next_id = 0;
  for (const BlockConfig& b : s.blocks) {
    const Vec<D> lo = to_solver<D>(b.min), hi = to_solver<D>(b.max), v0 = to_solver<D>(b.velocity);
    std::array<long, D> n{};
    for (int a = 0; a < D; ++a) n[a] = std::lround((hi[a] - lo[a]) / dx);
    std::array<long, D> k{};
    for (;;) {
      Vec<D> x;
      for (int a = 0; a < D; ++a) x[a] = lo[a] + (k[a] + 0.5) * dx;
      const double p = d.params.rho0 * std::max(g_normal, 0.0) * (hi[D - 1] - x[D - 1]);
      const double rho = eos.density(p);
      P.x.push_back(x);
      P.v.push_back(v0);
      P.rho.push_back(rho);
      P.p.push_back(p);
      P.mass.push_back(d.params.rho0 * cell);
      P.id.push_back(next_id++);
      int a = 0;
      for (; a < D; ++a) {
        if (++k[a] < n[a]) break;
        k[a] = 0;
      }
      if (a == D) break;
    }
  }
  P.n_material = P.x.size();
  jitter_material(P, s.resolution.jitter, dx, static_cast<std::uint64_t>(s.resolution.seed));

  // Faces: x low/high, (y low/high), floor. Which are particle walls, mirrors, open, periodic.
  struct Face { int axis; bool upper; WallKind kind; };
  std::vector<Face> faces;
  const WallKind xkind = t.periodic_x ? WallKind::open : t.walls;  // periodic handled below
  faces.push_back({0, false, xkind});
  faces.push_back({0, true, xkind});
  if constexpr (D == 3) {
    faces.push_back({1, false, t.walls});
    faces.push_back({1, true, t.walls});
  }
  faces.push_back({D - 1, false, t.floor});
  Vec<D> box_hi;
  box_hi[0] = t.length;
  if constexpr (D == 3) box_hi[1] = t.width;
  box_hi[D - 1] = t.height;

  // Fixed virtual particles: the lattice of the box grown by `layers` spacings, outside the
  // box, where at least one face it lies beyond is a no-slip wall.
  const int layers = boundary_layers(s);
  const double e = layers * dx;
  {
    std::array<long, D> n{};
    for (int a = 0; a < D; ++a) n[a] = std::lround((box_hi[a] + 2 * e) / dx);
    n[D - 1] = std::lround((t.height + e) / dx);
    std::array<long, D> k{};
    for (;;) {
      Vec<D> x;
      for (int a = 0; a < D; ++a) x[a] = -e + (k[a] + 0.5) * dx;
      bool outside = false, wall = false;
      for (const Face& f : faces) {
        const bool beyond = f.upper ? x[f.axis] > box_hi[f.axis] : x[f.axis] < 0.0;
        if (!beyond) continue;
        outside = true;
        const bool periodic_face = t.periodic_x && f.axis == 0;
        if (f.kind == WallKind::no_slip && !periodic_face) wall = true;
        // With periodic x the floor continues beyond the ends.
        if (periodic_face && t.floor == WallKind::no_slip && x[D - 1] < 0.0) wall = true;
      }
      if (outside && wall) {
        P.x.push_back(x);
        P.v.push_back(Vec<D>::Zero());
        P.rho.push_back(d.params.rho0);
        P.p.push_back(0.0);
        P.mass.push_back(d.params.rho0 * cell);
      }
      int a = 0;
      for (; a < D; ++a) {
        if (++k[a] < n[a]) break;
        k[a] = 0;
      }
      if (a == D) break;
    }
  }
  P.n_wall = P.x.size() - P.n_material;
  P.sigma.assign(P.x.size(), Mat<D>::Zero());
  P.grad_rho.assign(P.x.size(), Vec<D>::Zero());
  P.calm.assign(P.x.size(), 0.0);
  for (std::size_t i = 0; i < P.n_material; ++i) P.sigma[i] = -P.p[i] * Mat<D>::Identity();

  // Planes, mirrors and periodic images.
  for (const Face& f : faces) {
    Vec<D> point = Vec<D>::Zero(), normal = Vec<D>::Zero();
    if (f.upper) point[f.axis] = box_hi[f.axis];
    normal[f.axis] = f.upper ? -1.0 : 1.0;
    DomainPlane<D> pl{point, normal};
    const bool periodic_face = t.periodic_x && f.axis == 0;
    if (periodic_face) {
      pl.kind = PlaneKind::periodic;
      Vec<D> shift = Vec<D>::Zero();
      shift[0] = f.upper ? -t.length : t.length;
      d.images.push_back(ImageGenerator<D>::periodic(point, normal, shift, f.axis));
    } else if (f.kind == WallKind::open) {
      pl.kind = PlaneKind::open;
    } else if (f.kind == WallKind::free_slip || f.kind == WallKind::coulomb) {
      pl.contact = true;
      ImageGenerator<D> mirror = ImageGenerator<D>::mirror(point, normal, f.axis);
      if (f.kind == WallKind::coulomb) pl.friction = mirror.friction = std::tan(deg(t.floor_friction_angle));
      d.images.push_back(mirror);
    }
    d.planes.push_back(pl);
  }
  return d;
}

template Vec<2> gravity_vector<2>(const GravityConfig&);
template Vec<3> gravity_vector<3>(const GravityConfig&);
template Domain<2> build_tank<2>(const Scene&);
template Domain<3> build_tank<3>(const Scene&);

}  // namespace sph

// The dynamic load benchmark: a long block of depth h slides at speed v on a frictionless,
// horizontal floor into a tall check dam, in plane strain. Newton's third law gives the load
// the dam must feel: the only horizontal force on the material is the dam's, so over a window
// [t1, t2] the mean load is F = -(P_x(t2) - P_x(t1)) / (t2 - t1), P_x the material's momentum.
// Once the pile in front of the dam has formed and while the uniform part of the block still
// feeds it, that is the steady load of a stream of mass flux m' = rho h v into a wall,
// F = rho h v (v + c_b) + 1/2 rho g h^2, c_b the speed at which the pile's face runs
// upstream: the momentum of the mass brought to rest per unit time (m' (1 + c_b / v) v) plus
// the incoming stream's hydrostatic thrust (shallow water: a bore reflected at a wall, whose
// pile at rest then pushes the dam with 1/2 rho g h2^2).
//
// The two estimators of a structure's load (the summary's peak_force_n and
// peak_force_boundary_n) are measured against it, each as its mean over the window:
// - the lattice: the Shepard-interpolated pressure at 10 points up the face, integrated;
// - the exchange: the force of the material on the dam's virtual particles and the floor's
//   under it (Eq. 8, 10), plus the contact push of the dam's faces.
// Per unit width (N/m). Built from the flume's geometry (slope 0, a Coulomb floor with a zero
// friction angle: a mirror without friction), with the container's material set moving.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>

#include <fmt/format.h>

#include "geometry/flume.hpp"
#include "probes/probes.hpp"
#include "scene/scene.hpp"
#include "sim/setup.hpp"

namespace {

using namespace sph;

struct Block {
  double h = 0.05;        // m, depth
  double length = 1.5;    // m
  double v = 2.0;         // m/s
  double dam_at = 0.3;    // m past the block's front
  double gap = 0.0;       // m the block starts ahead of the container's back wall
};

std::string block_scene(const Block& b, double dx, const std::string& material,
                        const std::string& floor = "floor = \"coulomb\"\nfloor_friction_angle = 0.0") {
  const double W = 0.06;
  return fmt::format(R"(
[run]
dimension = 2
end_time = 1.0
[resolution]
dx = {}
[material]
{}
[flume]
slope = 0.0
length = 1.0
width = {}
runout_length = 0.2
{}
[container]
length = {}
volume = {}
height = 0.3
[[check_dams]]
distance = {}
height = 0.5
thickness = 0.04
)",
                     dx, material, W, floor, b.length, W * b.length * b.h, b.dam_at);
}

struct Loads {
  double momentum = 0.0;  // -dP_x/dt over the window, N/m
  double lattice = 0.0, exchange = 0.0;  // window means, N/m
  double walls = 0.0;  // window mean of the push of every wall but the dam's (the floor's drag), N/m
  double stopped_rate = 0.0;  // mass brought to rest per unit time in the window, kg/(m s)
  double stream_depth = 0.0, stream_speed = 0.0;  // the incoming stream at the window's start
};

// Runs the block to t2 and measures the loads over [t1, t2], sampled every `every` steps.
template <class Rheology>
Loads run_block(const Scene& s, const Block& b, Rheology rheology, double t1, double t2) {
  FlumeLayout<2> L;
  Domain<2> d = build_flume<2>(s, L);
  Particles<2>& P0 = d.particles;
  for (std::size_t i = 0; i < P0.n_material; ++i) {
    P0.v[i] = Vec<2>(b.v, 0.0);
    P0.x[i][0] += b.gap;
  }
  P0.assign_keys();
  const StructurePiece<2>& piece = L.pieces.at(0);
  const std::uint64_t key_lo = P0.key[P0.n_material + piece.wall_begin];
  const std::uint64_t key_hi = P0.key[P0.n_material + piece.wall_end - 1] + 1;
  auto solver = make_solver<2>(std::move(d), rheology);
  const auto& P = solver.P;
  auto momentum = [&] {
    double px = 0.0;
    for (std::size_t i = 0; i < P.n_material; ++i) px += P.mass[i] * P.v_n[i][0];
    return px;
  };
  auto stopped_mass = [&] {
    double m = 0.0;
    for (std::size_t i = 0; i < P.n_material; ++i)
      if (P.v_n[i][0] < 0.5 * b.v) m += P.mass[i];
    return m;
  };
  Loads out;
  // Pairs of consecutive steps, as the engine measures (probe_structures.hpp): a sample every
  // 20 steps alone caught the odd-even mode in one phase and read the exchange 9.6% low at 5 mm.
  const int every = std::max(1, static_cast<int>(std::lround(1e-3 / solver.dt())));
  double p1 = 0.0, m1 = 0.0, at1 = 0.0;
  int samples = 0;
  while (solver.time() < t2 - 0.5 * solver.dt()) {
    if (const auto failure = solver.step()) {
      ADD_FAILURE() << "unstable at t = " << solver.time() << " s: " << failure->cause;
      return out;
    }
    const double t = solver.time();
    if (t < t1 - 0.5 * solver.dt()) continue;
    if (samples == 0 && at1 == 0.0) {
      at1 = t;
      p1 = momentum();
      m1 = stopped_mass();
      // The incoming stream halfway between the block's rear and the dam: depth and speed.
      const double x0 = b.dam_at - 0.5 * b.length + 0.2, x1 = x0 + 0.1;
      double top = 0.0, vs = 0.0, n = 0.0;
      for (std::size_t i = 0; i < P.n_material; ++i)
        if (P.x_n[i][0] > x0 && P.x_n[i][0] < x1) {
          top = std::max(top, P.x_n[i][1] + 0.5 * s.resolution.dx);
          vs += P.v_n[i][0];
          n += 1.0;
        }
      out.stream_depth = top;
      out.stream_speed = n > 0 ? vs / n : 0.0;
    }
    if (solver.steps() % every > (every > 1 ? 1 : 0)) continue;
    const std::vector<double> p = interpolate_pressure(P, solver.kernel(), piece.lattice, 0.1);
    double f = 0.0;
    for (std::size_t k = 0; k < p.size(); ++k) f += p[k] * piece.point_area[k];
    const std::vector<Vec<2>> fw = solver.wall_forces();
    double fb = solver.solid_forces().at(0)[0], fo = 0.0;
    for (std::size_t k = 0; k < fw.size(); ++k) {
      const std::uint64_t key = P.key[P.n_material + k];
      (key >= key_lo && key < key_hi ? fb : fo) += fw[k][0];
    }
    out.walls += fo;
    out.lattice += f;
    out.exchange += fb;
    ++samples;
  }
  const double T = solver.time() - at1;
  out.momentum = -(momentum() - p1) / T;
  out.stopped_rate = (stopped_mass() - m1) / T;
  out.lattice /= samples;
  out.exchange /= samples;
  out.walls /= samples;
  return out;
}

// The shallow-water bore reflected at a wall from a stream (h, v): its speed c_b upstream.
double bore_speed(double g, double h, double v) {
  // 1/2 g (h2^2 - h^2) = h v (v + c_b) with c_b = h v / (h2 - h): bisection on h2.
  auto f = [&](double h2) { return 0.5 * g * (h2 * h2 - h * h) - h * v * (v + h * v / (h2 - h)); };
  double a = 1.0001 * h, c = 100.0 * h;
  for (int k = 0; k < 200; ++k) {
    const double m = 0.5 * (a + c);
    (f(a) * f(m) <= 0.0 ? c : a) = m;
  }
  return h * v / (a - h);
}

void report(const char* what, double dx, const Loads& r, double rho, double g) {
  const double cb = bore_speed(g, r.stream_depth, r.stream_speed);
  const double mdot = rho * r.stream_depth * r.stream_speed;
  const double theory = mdot * (r.stream_speed + cb) + 0.5 * rho * g * r.stream_depth * r.stream_depth;
  const double dam = r.momentum - r.walls;
  std::printf("%s dx = %g: stream h = %.4f m, v = %.3f m/s, m' = %.1f kg/(m s); mass stopped %.1f kg/(m s) "
              "(bore theory %.1f)\n",
              what, dx, r.stream_depth, r.stream_speed, mdot, r.stopped_rate, rho * r.stream_depth * (r.stream_speed + cb));
  std::printf("  load N/m: -dP/dt %.1f, less the other walls' %.1f: the dam's %.1f (bore theory %.1f); lattice %.1f "
              "(%+.1f%%), exchange %.1f (%+.1f%%)\n",
              r.momentum, r.walls, dam, theory, r.lattice, 100.0 * (r.lattice / dam - 1.0), r.exchange,
              100.0 * (r.exchange / dam - 1.0));
}

// Sand: 2 m/s (Froude number 2.9). The front's fan reaches the dam at 0.23 s, the pile's
// face then runs upstream at ~0.55 m/s, and the fan from the block's rear (at v + sqrt(g h))
// meets it at ~0.59 s: the window [0.30, 0.55] s sees the steady stream.
const Block kSand{0.05, 1.5, 2.0, 0.3};
constexpr double kSandT1 = 0.30, kSandT2 = 0.55;

// The exchange carries the load the material's momentum says: measured +0.8% at dx = 10 mm
// and -0.2% at 5 mm, sampled in pairs of steps (every 20 steps alone: -9.6% at 5 mm;
// docs/validation/load-benchmark.md). The lattice reads the pressure, not
// the normal stress p - tau_xx on the face, and overshoots (+59% at 10 mm, +35% at 5 mm): it
// is printed, not held to the load.
TEST(LoadBenchmark, SandBlockIntoADamLoadsItWithTheMomentumItLoses) {
  const double dx = 0.01;
  const Scene s = parse_scene(block_scene(kSand, dx, "model = \"granular\"\nfriction_angle = 27.5"), {},
                              "block.toml");
  const Loads r = run_block(s, kSand, granular_rheology(s), kSandT1, kSandT2);
  report("sand", dx, r, 1680.0, 9.81);
  // The stream is what the block set moving: depth 0.05 m, speed 2 m/s less the floor-free
  // spreading of its front (measured 1.86 m/s).
  EXPECT_NEAR(r.stream_depth, kSand.h, 0.1 * kSand.h);
  EXPECT_GT(r.stream_speed, 0.85 * kSand.v);
  // The steady load: the momentum of the mass brought to rest plus the stream's thrust.
  EXPECT_GT(r.momentum, 0.0);
  EXPECT_LT(std::abs(r.walls), 0.01 * r.momentum);  // the mirror floor is frictionless
  EXPECT_NEAR(r.exchange, r.momentum - r.walls, 0.05 * r.momentum) << "exchange";
}

}  // namespace

// Water (1000 kg/m3, 1 mPa s): the same block into the same dam, on a no-slip floor. On the
// frictionless mirror a particle at the block's rear corner, next to its image, is shot off the
// floor (135 m/s at 0.51 s at 10 mm: unstable); water holds tension, and a block that leaves
// the container's back wall is pulled apart at its rear (366-477 kg/m3 at 0.09 s), so it starts
// 0.05 m ahead of the wall, with a free rear. The no-slip floor drags the stream (the
// artificial viscosity, Eq. 10, is 3000 times water's): its push on the material is measured
// (every wall particle's exchange but the dam's) and taken off -dP/dt, which leaves the dam's.
// Measured at 10 mm: stream 1.20 m/s, -dP/dt 187.8 N/m, the floor's 51.6 N/m, the dam's
// 136.2 N/m; exchange -0.7%, lattice +34.6% (in water, without a deviatoric stress).
const Block kWater{0.05, 1.5, 2.0, 0.25, 0.05};

TEST(LoadBenchmark, WaterBlockIntoADamLoadsItWithTheMomentumItLoses) {
  const double dx = 0.01;
  const Scene s = parse_scene(block_scene(kWater, dx, "model = \"newtonian\"\ndensity = 1000.0\nviscosity = 1e-3",
                                          "floor = \"no-slip\""),
                              {}, "block.toml");
  const Loads r = run_block(s, kWater, Newtonian{s.material.viscosity}, kSandT1, kSandT2);
  report("water", dx, r, 1000.0, 9.81);
  EXPECT_NEAR(r.stream_depth, kWater.h, 0.1 * kWater.h);
  EXPECT_GT(r.stream_speed, 0.5 * kWater.v);  // dragged by the floor
  const double dam = r.momentum - r.walls;
  EXPECT_GT(r.walls, 0.1 * r.momentum);  // the floor's drag is measured, not assumed away
  EXPECT_NEAR(r.exchange, dam, 0.05 * dam) << "exchange";
}

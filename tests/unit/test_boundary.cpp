// Boundary pieces (boundary.hpp, Sec. 2.3): mirror and periodic image generators and their
// composites, the wall and structure contact, and the Coulomb friction floor.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/boundary.hpp"
#include "core/kernel.hpp"
#include "core/solver.hpp"
#include "core_test_util.hpp"

namespace {

using namespace sph;
using sph::test::SerialRegion;

TEST(BoundaryMirror, ReflectsPointsAndVectors) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const Vec<3> point(0.3, -0.2, 0.7);
  const Vec<3> normal = Vec<3>(0.4, 1.0, -0.3).normalized();
  const auto m = ImageGenerator<3>::mirror(point, normal, 0);
  EXPECT_NEAR(m.map.R.determinant(), -1.0, 1e-14);
  EXPECT_LT((m.map.R * m.map.R.transpose() - Mat<3>::Identity()).norm(), 1e-14);
  for (int t = 0; t < 20; ++t) {
    const Vec<3> x(u(rng), u(rng), u(rng));
    const double d = (x - point).dot(normal);
    const Vec<3> image = m.map.apply(x);
    EXPECT_LT((image - (x - 2.0 * d * normal)).norm(), 1e-14);
    EXPECT_NEAR((image - point).dot(normal), -d, 1e-14);  // same distance, other side
    EXPECT_LT((m.map.apply(image) - x).norm(), 1e-14);     // an involution
    // Vectors: the normal component flips, the tangential part stays.
    const Vec<3> v(u(rng), u(rng), u(rng));
    const Vec<3> Rv = m.map.R * v;
    EXPECT_NEAR(Rv.dot(normal), -v.dot(normal), 1e-14);
    EXPECT_LT(((Rv - Rv.dot(normal) * normal) - (v - v.dot(normal) * normal)).norm(), 1e-14);
  }
  // Points on the plane are fixed.
  const Vec<3> on = point + Vec<3>(1.0, -0.4, 0.0).cross(normal);
  EXPECT_LT((m.map.apply(on) - on).norm(), 1e-14);
  // near(): the material side within reach.
  EXPECT_TRUE(m.near(point + 0.01 * normal, 0.02));
  EXPECT_FALSE(m.near(point + 0.03 * normal, 0.02));
}

// Free-slip side wall x = 0 (normal +x) in 2D: the image of a particle moving towards the
// wall moves towards it from the other side; the shear stress sigma_xz flips under R s R^T.
TEST(BoundaryMirror, FreeSlipImageOfVelocityAndStress) {
  const auto m = ImageGenerator<2>::mirror(Vec<2>(0.0, 0.0), Vec<2>(1.0, 0.0), 0);
  const Vec<2> x(0.004, 0.03), v(-0.2, 0.5);
  EXPECT_LT((m.map.apply(x) - Vec<2>(-0.004, 0.03)).norm(), 1e-15);
  EXPECT_EQ(m.map.R * v, Vec<2>(0.2, 0.5));
  Mat<2> s;
  s << -3.0, 1.5, 1.5, -5.0;
  const Mat<2> si = m.map.R * s * m.map.R.transpose();
  EXPECT_DOUBLE_EQ(si(0, 0), -3.0);
  EXPECT_DOUBLE_EQ(si(1, 1), -5.0);
  EXPECT_DOUBLE_EQ(si(0, 1), -1.5);
}

// Two orthogonal mirrors (the corner of a tank): the composite maps (x, y, z) to
// (2a - x, 2b - y, z), a rotation by pi about the corner line, in either order.
TEST(BoundaryMirror, CompositeOfOrthogonalMirrors) {
  const double a = 0.25, b = -0.1;
  const auto mx = ImageGenerator<3>::mirror(Vec<3>(a, 0.0, 0.0), Vec<3>(1.0, 0.0, 0.0), 0);
  const auto my = ImageGenerator<3>::mirror(Vec<3>(0.0, b, 0.0), Vec<3>(0.0, -1.0, 0.0), 1);
  const Isometry<3> xy = mx.map.then(my.map), yx = my.map.then(mx.map);
  const Vec<3> p(0.21, -0.07, 0.5);
  const Vec<3> expected(2 * a - p[0], 2 * b - p[1], p[2]);
  EXPECT_LT((xy.apply(p) - expected).norm(), 1e-15);
  EXPECT_LT((yx.apply(p) - expected).norm(), 1e-15);
  EXPECT_LT((xy.apply(p) - my.map.apply(mx.map.apply(p))).norm(), 1e-15);
  EXPECT_NEAR(xy.R.determinant(), 1.0, 1e-15);
  const Vec<3> v(1.0, 2.0, 3.0);
  EXPECT_EQ(xy.R * v, Vec<3>(-1.0, -2.0, 3.0));

  // A mirror followed by a periodic shift along the wall (a side wall of a periodic flume).
  const auto per = ImageGenerator<3>::periodic(Vec<3>(0, 0, 0), Vec<3>(0, 0, 1), Vec<3>(0, 0, 2.0), 2);
  const Isometry<3> mp = mx.map.then(per.map);
  EXPECT_LT((mp.apply(p) - Vec<3>(2 * a - p[0], p[1], p[2] + 2.0)).norm(), 1e-15);
  EXPECT_EQ(per.map.R, Mat<3>::Identity());
}

// SolidBox::clearance: the distance to the box and the unit normal from it, outside at a
// face, an edge and a corner; inside, minus the depth along the nearest face's normal.
TEST(BoundarySolidBox, ClearanceToFacesEdgesAndCorners) {
  const SolidBox<3> box{Vec<3>(1.0, 0.0, 0.0), Vec<3>(1.02, 0.02, 0.12)};
  Vec<3> n;
  // In front of the upstream face (x = 1.0), at mid-height.
  EXPECT_NEAR(box.clearance(Vec<3>(0.995, 0.01, 0.05), n), 0.005, 1e-15);
  EXPECT_LT((n - Vec<3>(-1, 0, 0)).norm(), 1e-15);
  // Beside the +y face.
  EXPECT_NEAR(box.clearance(Vec<3>(1.01, 0.023, 0.05), n), 0.003, 1e-15);
  EXPECT_LT((n - Vec<3>(0, 1, 0)).norm(), 1e-15);
  // Above the top, off the upstream edge: the distance to the edge, along the diagonal.
  EXPECT_NEAR(box.clearance(Vec<3>(0.997, 0.01, 0.124), n), 0.005, 1e-15);
  EXPECT_LT((n - Vec<3>(-0.6, 0, 0.8)).norm(), 1e-12);
  // Off a corner.
  EXPECT_NEAR(box.clearance(Vec<3>(0.998, -0.001, 0.122), n), std::sqrt(0.000009), 1e-15);
  EXPECT_NEAR(n.norm(), 1.0, 1e-15);
  EXPECT_LT(n[0], 0.0);
  EXPECT_LT(n[1], 0.0);
  EXPECT_GT(n[2], 0.0);
  // Inside: minus the depth, as depth() gives it, and the nearest face's outward normal.
  const Vec<3> in(1.004, 0.012, 0.05);
  EXPECT_NEAR(box.clearance(in, n), -box.depth(in), 1e-15);
  EXPECT_NEAR(box.clearance(in, n), -0.004, 1e-15);
  EXPECT_EQ(n, Vec<3>(-1, 0, 0));
  const Vec<3> top(1.01, 0.01, 0.119);
  EXPECT_NEAR(box.clearance(top, n), -0.001, 1e-15);
  EXPECT_EQ(n, Vec<3>(0, 0, 1));
  // 2D (x, z): the same.
  const SolidBox<2> dam{Vec<2>(0.0, 0.0), Vec<2>(0.01, 0.12)};
  Vec<2> n2;
  EXPECT_NEAR(dam.clearance(Vec<2>(-0.005, 0.03), n2), 0.005, 1e-15);
  EXPECT_EQ(n2, Vec<2>(-1, 0));
  EXPECT_NEAR(dam.clearance(Vec<2>(0.004, 0.03), n2), -0.004, 1e-15);
  EXPECT_EQ(n2, Vec<2>(-1, 0));
}

// FaceContact: the spring-dashpot pushes what is inside, never pulls, and damps approach only.
TEST(BoundaryFaceContact, CriticallyDampedSpringThatNeverPulls) {
  const FaceContact<2> c{1000.0};
  const Vec<2> n(-1.0, 0.0);  // the upstream face's outward normal
  EXPECT_EQ(c.acceleration(0.0, n, Vec<2>(3.0, 0.0)), Vec<2>::Zero());  // at the face: none
  EXPECT_EQ(c.acceleration(0.001, n, Vec<2>(3.0, 0.0)), Vec<2>::Zero());
  // At rest 1 mm in: omega^2 1 mm along n.
  EXPECT_LT((c.acceleration(-0.001, n, Vec<2>::Zero()) - 1000.0 * n).norm(), 1e-9);
  // Going in at 0.4 m/s (v.n = -0.4): plus 2 omega 0.4 = 800; the tangential part is ignored.
  EXPECT_LT((c.acceleration(-0.001, n, Vec<2>(0.4, 7.0)) - 1800.0 * n).norm(), 1e-9);
  // Leaving fast: the dashpot would pull; the contact lets go instead.
  EXPECT_EQ(c.acceleration(-0.001, n, Vec<2>(-1.0, 0.0)), Vec<2>::Zero());
  // Off (omega = 0).
  const FaceContact<2> off{0.0};
  EXPECT_EQ(off.acceleration(-0.001, n, Vec<2>(3.0, 0.0)), Vec<2>::Zero());
}

// The contact of a structure (Solver, omega = c / (2 dx)): a particle thrown head-on at a thin
// baffle at 6 m/s, with no virtual particles to slow it, stops inside the face as deep as a
// critically damped oscillator goes, v0 / (omega e) (1.26 mm, an eighth of dx), and leaves
// slowly: energy only goes. The structure's load from it is minus m times the push
// (solid_forces). Without the contact it runs in and the watchdog stops the run.
// Steps `solver` until the watchdog fires or `steps` have run.
template <class S>
std::optional<Failure> first_failure(S& solver, int steps) {
  std::optional<Failure> failure;
  for (int s = 0; s < steps && !failure; ++s) failure = solver.step();
  return failure;
}

// One grain of sand (rho0 = 1680 kg/m3) at x with velocity v, and the paper's step for it at
// dx (h = 1.75 dx, Eq. 27 with C_CFL = 0.2), without shifting; run serially.
Particles<3> one_grain(const Vec<3>& x, const Vec<3>& v, double dx) {
  Particles<3> P;
  P.resize_all(1);
  P.n_material = 1;
  P.x[0] = x;
  P.v[0] = v;
  P.rho[0] = 1680.0;
  P.mass[0] = 1680.0 * dx * dx * dx;
  return P;
}
SolverParameters paper_step(double dx) {
  SolverParameters par;
  par.dx = dx;
  par.h = 1.75 * dx;
  par.rho0 = 1680.0;
  par.dt = 0.2 * par.h / par.sound_speed;  // Eq. 27
  par.shifting = false;
  return par;
}
TEST(BoundaryFaceContact, StopsAFastParticleAtAThinBaffleAndCountsTheLoad) {
  const double dx = 0.01, v0 = 6.0;
  const Particles<3> P = one_grain(Vec<3>(0.95, 0.01, 0.05), Vec<3>(v0, 0.0, 0.0), dx);
  SolverParameters par = paper_step(dx);
  Solver<3, Newtonian> solver(P, par, Newtonian{0.0}, Vec<3>::Zero());
  const SolidBox<3> baffle{Vec<3>(1.0, 0.0, 0.0), Vec<3>(1.02, 0.02, 0.12)};
  solver.add_solid(baffle);
  const double omega = 0.5 * par.sound_speed / dx;
  const SerialRegion serial;
  double closest = 1e300, max_load = 0.0;
  bool pushed = false;
  for (int s = 0; s < 400; ++s) {
    ASSERT_FALSE(solver.step().has_value()) << "step " << s;
    Vec<3> n;
    closest = std::min(closest, baffle.clearance(solver.P.x_n[0], n));
    const Vec<3> load = solver.solid_forces()[0];
    // The push, evaluated at the mid-increment the step used, is the particle's whole rate.
    EXPECT_LT((load + solver.P.mass[0] * solver.P.dv[0]).norm(), 1e-12 * (1.0 + load.norm())) << "step " << s;
    if (load.norm() > 0.0) {
      pushed = true;
      EXPECT_GT(load[0], 0.0);  // downstream: the material pushes the baffle
      EXPECT_LT(std::abs(load[1]) + std::abs(load[2]), 1e-12 * load[0]);
      max_load = std::max(max_load, load[0]);
    }
  }
  EXPECT_TRUE(pushed);
  // 1.26 mm in; measured 1.09 mm: 1/omega is 5.7 steps, and the drift runs a step behind.
  const double deepest = -v0 / (omega * std::exp(1.0));
  EXPECT_NEAR(closest, deepest, 0.2 * std::abs(deepest));
  const Vec<3> v = solver.P.v_n[0];
  EXPECT_LE(v[0], 0.0) << "backing off";
  EXPECT_GT(v[0], -0.15 * v0) << "no faster than a critically damped spring lets it go";
  EXPECT_NEAR(v[1], 0.0, 1e-12);
  EXPECT_NEAR(v[2], 0.0, 1e-12);
  EXPECT_GT(max_load, solver.P.mass[0] * v0 * omega / std::exp(1.0) * 0.5);  // it did the stopping
  // Off (structure_contact = false), the same particle runs into the baffle and the watchdog
  // stops the run.
  par.structure_contact = false;
  Solver<3, Newtonian> off(P, par, Newtonian{0.0}, Vec<3>::Zero());
  off.add_solid(baffle);
  const std::optional<Failure> failure = first_failure(off, 400);
  ASSERT_TRUE(failure.has_value());
  EXPECT_NE(failure->cause.find("entered structure 0"), std::string::npos) << failure->cause;
  EXPECT_NE(failure->cause.find("face -x"), std::string::npos) << failure->cause;
}

// The wall contact (Solver, omega = c / (2 dx)) in place of Eq. 21: a particle thrown at a
// free-slip side wall (its mirror images and the contact) at dx = 10 mm and the paper's step
// comes back slower than it came, never more than dx/2 past the wall, and slides along it
// untouched. With the paper's Eq. 21 in its place this test fails: the step returns the
// particle faster than it came at 4.4 m/s and diverges at 10 m/s (in the flagship strip at
// 10 mm one particle went 4.4 m/s in, 42 m/s out, and diverged). Alone (no images), the
// contact stops it as deep as a critically damped oscillator goes, v0 / (omega e).
TEST(BoundaryWallContact, AParticleThrownAtAFreeSlipWallComesBackSlower) {
  const SerialRegion serial;
  const double dx = 0.01, vx = 2.0;
  for (const bool images : {true, false})
    for (const double v0 : {1.0, 4.4, 10.0}) {
      const Particles<3> P = one_grain(Vec<3>(0.5, 0.5 * dx, 0.05), Vec<3>(vx, -v0, 0.0), dx);
      const SolverParameters par = paper_step(dx);
      DomainPlane<3> wall{Vec<3>::Zero(), Vec<3>(0.0, 1.0, 0.0)};
      wall.contact = true;
      Solver<3, Newtonian> solver(P, par, Newtonian{0.0}, Vec<3>::Zero());
      solver.add_plane(wall);
      if (images) solver.add_image_generator(ImageGenerator<3>::mirror(wall.point, wall.normal, 0));
      double closest = 1e300;
      for (int s = 0; s < 600; ++s) {
        const std::optional<Failure> failure = solver.step();
        ASSERT_FALSE(failure.has_value()) << "v0 " << v0 << " step " << s << ": " << failure->cause;
        closest = std::min(closest, wall.distance(solver.P.x_n[0]));
      }
      const Vec<3> v = solver.P.v_n[0];
      const std::string at = (images ? "free-slip wall, v0 = " : "contact alone, v0 = ") + std::to_string(v0);
      EXPECT_GT(v[1], 0.0) << at << ": backing off";
      EXPECT_LT(v[1], v0) << at << ": no faster than it came";
      EXPECT_GT(closest, -0.5 * dx) << at;
      EXPECT_NEAR(v[0], vx, 1e-9 * vx) << at << ": free slip";
      if (!images) {
        const double omega = 0.5 * par.sound_speed / dx, deepest = -v0 / (omega * std::exp(1.0));
        EXPECT_NEAR(closest, deepest, 0.2 * std::abs(deepest)) << at;
        EXPECT_LT(v[1], 0.15 * v0) << at << ": as a critically damped spring lets it go";
      }
    }
}

// Coulomb floor z = 0 (normal +z), through the stress of its mirror images.
TEST(BoundaryCoulombTraction, OpposesTheSlipWithMuTimesTheNormalStress) {
  const double mu = 0.40, rho = 1680.0, dx = 0.005, dt = 4e-5;
  const CoulombTraction<2> floor{mu, dx / dt};
  const Vec<2> n(0.0, 1.0);
  const double sigma_n = 800.0;  // the source's compressive normal stress (Pa)
  Mat<2> sigma = -sigma_n * Mat<2>::Identity();
  sigma(0, 1) = sigma(1, 0) = 300.0;  // shear and tangential normal stress do not count
  sigma(0, 0) = -5000.0;
  const Vec<2> v(1.5, -0.01);
  const Vec<2> f = floor.traction(n, sigma, rho, v);
  EXPECT_NEAR(f[0], -mu * sigma_n, 1e-12 * sigma_n);
  EXPECT_EQ(f[1], 0.0);  // tangential
  // The slip along the floor in 3D sets the direction.
  const CoulombTraction<3> floor3{mu, dx / dt};
  const Vec<3> f3 = floor3.traction(Vec<3>(0, 0, 1), -sigma_n * Mat<3>::Identity(), rho, Vec<3>(0.3, -0.4, 2.0));
  EXPECT_NEAR(f3[0], -mu * sigma_n * 0.6, 1e-9);
  EXPECT_NEAR(f3[1], mu * sigma_n * 0.8, 1e-9);
  EXPECT_EQ(f3[2], 0.0);
}

TEST(BoundaryCoulombTraction, HoldsSlowSlipAndNothingInTension) {
  const double mu = 0.40, rho = 1680.0, dx = 0.005, dt = 4e-5;
  const CoulombTraction<2> floor{mu, dx / dt};
  const Vec<2> n(0.0, 1.0);
  const Mat<2> sigma = -800.0 * Mat<2>::Identity();
  // Slow: the traction that stops a layer dx thick in one step, below mu sigma_n.
  const Vec<2> slow(1e-5, 0.0);
  EXPECT_NEAR(floor.traction(n, sigma, rho, slow)[0], -rho * dx * 1e-5 / dt, 1e-12);
  EXPECT_LT(rho * dx * 1e-5 / dt, mu * 800.0);
  // No slip, no traction (and no division by zero); no compression, no friction.
  EXPECT_EQ(floor.traction(n, sigma, rho, Vec<2>(0.0, -0.1)), Vec<2>::Zero());
  EXPECT_EQ(floor.traction(n, 500.0 * Mat<2>::Identity(), rho, Vec<2>(1.0, 0.0)), Vec<2>::Zero());
  // mu = 0: a plain mirror.
  const CoulombTraction<2> smooth{0.0, dx / dt};
  EXPECT_EQ(smooth.traction(n, sigma, rho, Vec<2>(1.0, 0.0)), Vec<2>::Zero());
}

// The friction of the wall contact's force: mu a_n against the slip, never reversing it.
TEST(BoundaryCoulombTraction, ContactFrictionIsMuTimesTheContactForce) {
  const CoulombTraction<2> floor{0.4, 0.0};
  const Vec<2> n(0.0, 1.0);
  const double dt = 1e-4;
  const Vec<2> a = floor.contact(50.0, n, Vec<2>(2.0, -0.3), dt);
  EXPECT_NEAR(a[0], -0.4 * 50.0, 1e-12);
  EXPECT_EQ(a[1], 0.0);
  const Vec<2> slow = floor.contact(50.0, n, Vec<2>(1e-4, 0.0), dt);  // stopped, not reversed
  EXPECT_NEAR(slow[0], -1e-4 / dt, 1e-12);
  EXPECT_EQ(floor.contact(50.0, n, Vec<2>(0.0, -1.0), dt), Vec<2>::Zero());
}

// The momentum equation (Eq. 8) between a uniform layer and its images: per unit area of
// floor the images push the material with its pressure and pull it along the floor with the
// traction f, and a plain mirror (f = 0) with no shear at all, whatever the material's.
TEST(BoundaryCoulombTraction, ImagesPutTheTractionOnTheMaterial) {
  const double dx = 0.01, h = 1.75 * dx, rho = 1680.0, m = rho * dx * dx;
  const WendlandC2<2> W(h);
  const auto mirror = ImageGenerator<2>::mirror(Vec<2>::Zero(), Vec<2>(0.0, 1.0), 0);
  Mat<2> sigma;
  sigma << -900.0, 250.0, 250.0, -1000.0;  // p = 1000 Pa at the floor, tau_xz = 250 Pa
  std::vector<Vec<2>> layer;
  for (int i = -40; i < 40; ++i)
    for (int k = 0; k < 8; ++k) layer.push_back(Vec<2>((i + 0.5) * dx, (k + 0.5) * dx));
  for (const Vec<2>& f : {Vec<2>(0.0, 0.0), Vec<2>(-0.4 * 1000.0, 0.0), Vec<2>(150.0, 0.0)}) {
    const Mat<2>& R = mirror.map.R;
    const Mat<2> image = R * (sigma + CoulombTraction<2>::image_stress_increment(mirror.normal, f)) * R.transpose();
    Vec<2> force = Vec<2>::Zero();  // on the material of the central 20 dx, from the images
    for (const Vec<2>& xi : layer) {
      if (std::abs(xi[0]) > 10 * dx) continue;
      for (const Vec<2>& xs : layer) {
        const Vec<2> xj = mirror.map.apply(xs), xij = xi - xj;
        const double r = xij.norm();
        if (r >= 2 * h) continue;
        force += m * m * ((sigma + image) / (rho * rho)) * W.grad(xij);
      }
    }
    force /= 20 * dx;
    EXPECT_NEAR(force[0], f[0], 0.01 * 1000.0) << f[0];
    EXPECT_NEAR(force[1], 1000.0, 0.01 * 1000.0) << f[0];
  }
}

TEST(BoundaryDomainPlane, SignedDistance) {
  const DomainPlane<3> p{Vec<3>(0.0, 0.0, 0.1), Vec<3>(0.0, 0.0, 1.0), PlaneKind::wall, true};
  EXPECT_DOUBLE_EQ(p.distance(Vec<3>(5.0, -2.0, 0.15)), 0.05);
  EXPECT_DOUBLE_EQ(p.distance(Vec<3>(5.0, -2.0, 0.05)), -0.05);
}

}  // namespace

// The far edge of a mirror strip is a symmetry plane (PlaneKind::symmetry): what crosses it is
// what its mirror image in the whole flume brings back from the other side, so the particle
// comes back reflected, at the same speed; no force acts before it (the contact is for walls). A
// wall plane in its place lets it through until the watchdog stops the run.
TEST(BoundarySymmetryPlane, ReflectsWhatCrossesItAndNothingElse) {
  Particles<3> P;
  P.resize_all(1);
  P.n_material = 1;
  const double dx = 0.01, v0 = 3.0, edge = 0.02;
  P.x[0] = Vec<3>(0.5, 0.015, 0.05);
  P.v[0] = Vec<3>(1.0, v0, 0.0);
  P.rho[0] = 1000.0;
  P.mass[0] = 1000.0 * dx * dx * dx;
  SolverParameters par;
  par.dx = dx;
  par.h = 1.75 * dx;
  par.dt = 0.2 * par.h / par.sound_speed;
  par.shifting = false;
  DomainPlane<3> plane{Vec<3>(0.0, edge, 0.0), Vec<3>(0.0, -1.0, 0.0)};
  plane.kind = PlaneKind::symmetry;
  Solver<3, Newtonian> solver(P, par, Newtonian{0.0}, Vec<3>::Zero());
  solver.add_plane(plane);
  bool crossed = false;
  double y_prev = P.x[0][1];
  for (int s = 0; s < 100; ++s) {
    ASSERT_FALSE(solver.step().has_value()) << "step " << s;
    const Vec<3>& x = solver.P.x_n[0];
    const Vec<3>& v = solver.P.v_n[0];
    EXPECT_LE(x[1], edge) << "step " << s;
    if (!crossed && v[1] < 0.0) {
      crossed = true;
      // Where it would have been past the plane, mirrored: y_prev + v0 dt reflected about the edge.
      EXPECT_NEAR(x[1], 2 * edge - (y_prev + v0 * par.dt), 1e-12);
    }
    if (!crossed) EXPECT_NEAR(v[1], v0, 1e-12) << "no force before the plane, step " << s;
    else EXPECT_NEAR(v[1], -v0, 1e-12) << "step " << s;
    EXPECT_NEAR(v[0], 1.0, 1e-12);  // the tangential velocity is kept
    y_prev = x[1];
  }
  EXPECT_TRUE(crossed);
  EXPECT_EQ(solver.max_penetration(), 0.0);
  plane.kind = PlaneKind::wall;
  Solver<3, Newtonian> wall(P, par, Newtonian{0.0}, Vec<3>::Zero());
  wall.add_plane(plane);
  const std::optional<Failure> failure = first_failure(wall, 100);
  ASSERT_TRUE(failure.has_value());
  EXPECT_NE(failure->cause.find("passed through a wall"), std::string::npos) << failure->cause;
}

// The watchdog's speed bound: a weakly compressible flow stays far below the sound speed, so a
// particle faster than c means the run diverged (at C_CFL = 0.4 one reached 1e17 m/s in one
// step at the baffles, and the next neighbour search failed). A lone particle in free flight
// at 0.99 c passes; at 1.01 c the first step stops the run with the speed in the reason.
TEST(BoundaryWatchdog, AParticleFasterThanSoundStopsTheRun) {
  for (const double mach : {0.99, 1.01}) {
    Particles<3> P;
    P.resize_all(1);
    P.n_material = 1;
    const double dx = 0.01;
    SolverParameters par;
    par.dx = dx;
    par.h = 1.75 * dx;
    par.dt = 0.2 * par.h / par.sound_speed;
    par.shifting = false;
    P.x[0] = Vec<3>(0.5, 0.5, 0.5);
    P.v[0] = Vec<3>(mach * par.sound_speed, 0.0, 0.0);
    P.rho[0] = 1000.0;
    P.mass[0] = 1000.0 * dx * dx * dx;
    Solver<3, Newtonian> solver(P, par, Newtonian{0.0}, Vec<3>::Zero());
    const std::optional<Failure> failure = solver.step();
    if (mach < 1.0) {
      EXPECT_FALSE(failure.has_value()) << failure->cause;
    } else {
      ASSERT_TRUE(failure.has_value());
      EXPECT_NE(failure->cause.find("above the sound speed"), std::string::npos) << failure->cause;
    }
  }
}

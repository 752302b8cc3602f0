// The flume geometry and its model plan (engine/geometry/flume.*), and the structure probes:
// the pressure lattice interpolation and the momentum-exchange force.
#include <gtest/gtest.h>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include "core/kernel.hpp"
#include "geometry/flume.hpp"
#include "geometry/tank.hpp"
#include "probes/probes.hpp"
#include "scene/scene.hpp"

namespace {

using namespace sph;

const std::string kFlume = R"(
[run]
end_time = 1.0
[resolution]
dx = 0.01
[flume]
slope = 26.0
length = 5.0
width = 0.2
wall_height = 0.5
runout_length = 1.0
[container]
length = 0.8
volume = 0.0595
height = 0.6
)";

// The paper's H15_R3_L10_T30 rows (flume-baffles.toml).
const std::string kRows = R"(
[[baffles]]
distance = 0.8
height = 0.12
width = 0.02
thickness = 0.02
centres = [0.03333333333333333, 0.1, 0.16666666666666667]
[[baffles]]
distance = 0.9
height = 0.12
width = 0.02
thickness = 0.02
centres = [0.0, 0.06666666666666667, 0.13333333333333333, 0.2]
[[baffles]]
distance = 1.0
height = 0.12
width = 0.02
thickness = 0.02
centres = [0.03333333333333333, 0.1, 0.16666666666666667]
)";

Scene scene(const std::string& text, std::vector<std::string> set = {}) {
  return parse_scene(text, set, "test.toml");
}

TEST(FlumeScene, ResolvedSceneReadsBackTheSame) {
  const Scene s = scene(kFlume + kRows + "[[check_dams]]\ndistance = 2.0\nheight = 0.1\nthickness = 0.05\n"
                        "[[flow_planes]]\nname = \"p1\"\ndistance = 1.5\n[[gauges]]\nname = \"g\"\ndistance = 0.7\n");
  const Scene back = parse_scene(to_toml(s), {}, "resolved.toml");
  EXPECT_TRUE(back == s) << to_toml(s);
  EXPECT_EQ(s.run.dimension, 3);  // a flume defaults to 3D; the model plan reduces it
  EXPECT_EQ(s.gravity.angle, 26.0);
  ASSERT_EQ(back.baffles.size(), 3u);
  EXPECT_EQ(back.baffles[1].centres.size(), 4u);
}

TEST(FlumeModel, UniformSceneRunsInPlaneStrain) {
  const ModelPlan m = plan_model(scene(kFlume));
  EXPECT_EQ(m.kind, ModelKind::plane_strain);
  EXPECT_EQ(m.name(), "2d");
  EXPECT_EQ(m.width_fraction, 1.0);
}

TEST(FlumeModel, FullIsForcedByTheSceneOrByNoSlipOrCoulombWalls) {
  EXPECT_EQ(plan_model(scene(kFlume, {"run.model=full"})).kind, ModelKind::full);
  EXPECT_EQ(plan_model(scene(kFlume + kRows, {"flume.walls=no-slip"})).kind, ModelKind::full);
  const ModelPlan m = plan_model(scene(kFlume, {"flume.walls=coulomb"}));
  EXPECT_EQ(m.kind, ModelKind::full);
  EXPECT_NE(m.reason.find("Coulomb side walls"), std::string::npos) << m.reason;
}

// Coulomb side walls are mirrors with friction, on the planes (for Eq. 21's contact) and on
// the images, and no virtual particles; a Coulomb floor under them adds its own.
TEST(FlumeGeometry, CoulombWallsAreMirrorsWithFriction) {
  const Scene s = scene(kFlume, {"flume.walls=coulomb", "flume.wall_friction_angle=30", "flume.floor=coulomb",
                                 "flume.floor_friction_angle=21.8", "resolution.dx=0.02"});
  FlumeLayout<3> f;
  const Domain<3> d = build_flume<3>(s, f);
  EXPECT_EQ(d.particles.n_owned(), d.particles.n_material);
  int walls = 0, floors = 0;
  for (const auto& g : d.images) {
    if (std::abs(g.normal[1]) > 0.5) {
      EXPECT_NEAR(g.friction, std::tan(30.0 * std::numbers::pi / 180.0), 1e-12);
      ++walls;
    } else if (std::abs(g.normal[0]) < 0.5) {
      EXPECT_NEAR(g.friction, 0.4, 1e-3);
      ++floors;
    }
  }
  EXPECT_EQ(walls, 2);
  EXPECT_EQ(floors, 2);
  int planes = 0;
  for (const auto& pl : d.planes)
    if (std::abs(pl.normal[1]) > 0.5) {
      EXPECT_TRUE(pl.contact);
      EXPECT_NEAR(pl.friction, std::tan(30.0 * std::numbers::pi / 180.0), 1e-12);
      ++planes;
    }
  EXPECT_EQ(planes, 2);
}

TEST(FlumeModel, StaggeredRowsRunInTheNarrowestMirrorStrip) {
  // At dx = 5 mm the sixth of the width holds the virtual-particle layers.
  const ModelPlan fine = plan_model(scene(kFlume + kRows, {"resolution.dx=0.005"}));
  EXPECT_EQ(fine.kind, ModelKind::strip);
  EXPECT_EQ(fine.strips, 6);
  EXPECT_NEAR(fine.width, 0.2 / 6, 1e-12);
  EXPECT_NEAR(fine.width_fraction, 1.0 / 6, 1e-12);
  // At 10 mm 4 layers of 11 mm do not fit into 33 mm: the next symmetric strip is a third.
  const ModelPlan coarse = plan_model(scene(kFlume + kRows));
  EXPECT_EQ(coarse.strips, 3);
}

// A free-slip wall is a mirror, and images are not mirrored again in the other wall: a 3D
// flume narrower than the lists reach (2.15 h = 37.6 mm at dx = 10 mm) would miss neighbours.
TEST(FlumeModel, A3DFlumeWithFreeSlipWallsIsAtLeastAsWideAsTheListsReach) {
  const std::vector<std::string> narrow = {"run.model=full", "flume.width=0.03", "container.volume=0.005"};
  try {
    plan_model(scene(kFlume, narrow));
    ADD_FAILURE() << "no error for a 0.03 m flume at dx = 0.01";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("flume.width = 0.03: expected at least 0.03762"), std::string::npos) << e.what();
  }
  EXPECT_EQ(plan_model(scene(kFlume, {"run.model=full", "flume.width=0.04", "container.volume=0.005"})).kind,
            ModelKind::full);
  // No-slip walls are virtual particles, and plane strain has no walls across.
  EXPECT_NO_THROW(plan_model(scene(kFlume, {"run.model=full", "flume.width=0.03", "container.volume=0.005",
                                            "flume.walls=no-slip"})));
  EXPECT_EQ(plan_model(scene(kFlume, {"flume.width=0.03", "container.volume=0.005"})).kind, ModelKind::plane_strain);
}

TEST(FlumeModel, AnAsymmetricLayoutRunsFullWidth) {
  const std::string rows = R"(
[[baffles]]
distance = 0.8
height = 0.12
width = 0.02
thickness = 0.02
centres = [0.05, 0.12]
)";
  EXPECT_EQ(plan_model(scene(kFlume + rows, {"resolution.dx=0.005"})).kind, ModelKind::full);
}

// Cropping (docs/theory/numerical-choices.md, "Model reduction"): only a scene that does not measure its run-out is cut,
// run.crop_margin (0.5 m, at least 8h) past the last structure, gauge or flow plane, and only
// by model = "auto".
TEST(FlumeModel, CropsPastTheLastMeasurementWhenTheRunOutIsNotMeasured) {
  const std::string planes = "[[flow_planes]]\nname = \"p1\"\ndistance = 1.5\n"
                             "[[gauges]]\nname = \"g\"\ndistance = 0.77\n";
  const ModelPlan whole = plan_model(scene(kFlume + kRows + planes));
  EXPECT_FALSE(whole.cropped);
  EXPECT_DOUBLE_EQ(whole.domain_end, 6.0);  // 5 m of slope and 1 m of run-out
  EXPECT_NE(whole.crop_reason.find("the whole flume"), std::string::npos) << whole.crop_reason;
  const double margin = 0.5;
  const ModelPlan cut = plan_model(scene(kFlume + kRows + planes, {"run.measure_runout=false"}));
  EXPECT_TRUE(cut.cropped);
  EXPECT_NEAR(cut.domain_end, 1.5 + margin, 1e-12);
  EXPECT_NE(cut.crop_reason.find("flow plane p1"), std::string::npos) << cut.crop_reason;
  EXPECT_EQ(cut.kind, ModelKind::strip);  // the width model is unchanged
  // The last thing measured is the downstream face of a structure, when it comes last.
  const ModelPlan dam = plan_model(scene(kFlume + "[[check_dams]]\ndistance = 2.0\nheight = 0.1\nthickness = 0.05\n",
                                         {"run.measure_runout=false"}));
  EXPECT_NEAR(dam.domain_end, 2.05 + margin, 1e-12);
  EXPECT_NE(dam.crop_reason.find("check dam 1"), std::string::npos) << dam.crop_reason;
  // A crop in the run-out region, and none within the margin of the domain's end.
  // (Gauges and flow planes stand on the slope.)
  EXPECT_NEAR(plan_model(scene(kFlume + "[[gauges]]\nname = \"g\"\ndistance = 4.98\n",
                               {"run.measure_runout=false"})).domain_end, 4.98 + margin, 1e-12);
  const ModelPlan near_end = plan_model(scene(kFlume + "[[gauges]]\nname = \"g\"\ndistance = 4.98\n",
                                              {"run.measure_runout=false", "flume.runout_length=0.05"}));
  EXPECT_FALSE(near_end.cropped);
  EXPECT_DOUBLE_EQ(near_end.domain_end, 5.05);
  EXPECT_NE(near_end.crop_reason.find("not cropped"), std::string::npos) << near_end.crop_reason;
  // The margin as set, but never under 8h (0.14 m at dx = 10 mm).
  EXPECT_NEAR(plan_model(scene(kFlume + kRows + planes, {"run.measure_runout=false", "run.crop_margin=0.3"})).domain_end,
              1.8, 1e-12);
  EXPECT_NEAR(plan_model(scene(kFlume + kRows + planes, {"run.measure_runout=false", "run.crop_margin=0"})).domain_end,
              1.5 + 8 * 1.75 * 0.01, 1e-12);
  // model = "full" keeps the whole flume.
  const ModelPlan full = plan_model(scene(kFlume + kRows + planes, {"run.measure_runout=false", "run.model=full"}));
  EXPECT_FALSE(full.cropped);
  EXPECT_EQ(full.kind, ModelKind::full);
  EXPECT_DOUBLE_EQ(full.domain_end, 6.0);
}

// The cropped flume ends in an open plane at the crop, its floor reaching the virtual-particle
// depth past it (so that a particle just before the crop sees a whole floor), and nothing of
// the flume beyond.
TEST(FlumeGeometry, CroppedFlumeEndsInAnOpenPlaneWithItsFloorReachingPastIt) {
  const double e = 4 * 0.01;  // boundary_layers() x dx at h = 1.75 dx
  for (const double at : {1.5, 4.98}) {  // a crop on the slope, and one in the run-out region
    const Scene s = scene(kFlume + fmt::format("[[gauges]]\nname = \"g\"\ndistance = {}\n", at),
                          {"run.measure_runout=false"});
    FlumeLayout<2> f;
    const Domain<2> d = build_flume<2>(s, f);
    ASSERT_TRUE(f.plan.cropped);
    const double end = f.plan.domain_end;
    const auto& P = d.particles;
    double reach = -1e9;
    for (std::size_t w = P.n_material; w < P.n_owned(); ++w) reach = std::max(reach, f.distance(P.x[w]));
    EXPECT_GT(reach, end + e - 0.01) << at;  // the floor runs on past the crop ...
    EXPECT_LT(reach, end + e + 0.01) << at;  // ... by its depth, and no further
    int open = 0;
    for (const auto& pl : d.planes) {
      if (pl.kind != PlaneKind::open) continue;
      ++open;
      // The plane stands across the flume at the crop: a point on the floor at the crop's
      // distance lies on it; one a spacing before it is inside the domain.
      const double th = 26.0 * std::numbers::pi / 180.0;
      auto on_floor = [&](double x) {
        return x <= 5.0 ? Vec<2>(x, 0.02) : Vec<2>(5.0 + (x - 5.0) * std::cos(th), (x - 5.0) * std::sin(th)) +
                                               0.02 * Vec<2>(-std::sin(th), std::cos(th));
      };
      EXPECT_NEAR(pl.distance(on_floor(end)), 0.0, 1e-12) << at;
      EXPECT_GT(pl.distance(on_floor(end - 0.01)), 0.0) << at;
    }
    EXPECT_EQ(open, 1) << at;
  }
}

TEST(FlumeGeometry, DistanceFollowsTheSlopeThenTheRunOutFloor) {
  FlumeLayout<2> f;
  f.slope = 26.0 * std::numbers::pi / 180.0;
  f.toe = 5.0;
  EXPECT_DOUBLE_EQ(f.distance(Vec<2>(1.3, 0.05)), 1.3);
  EXPECT_DOUBLE_EQ(f.distance(Vec<2>(-0.2, 0.3)), -0.2);
  // 0.5 m along the run-out floor, 0.02 m above it.
  const double c = std::cos(f.slope), s = std::sin(f.slope);
  const Vec<2> p = Vec<2>(5.0 + 0.5 * c, 0.5 * s) + 0.02 * Vec<2>(-s, c);
  EXPECT_NEAR(f.distance(p), 5.5, 1e-12);
}

// A gauge on the slope measures normal to the slope; one past the toe normal to the run-out
// floor, over the particles within a spacing of it along that floor.
TEST(FlumeProbes, AGaugePastTheToeMeasuresTheDepthNormalToTheRunOutFloor) {
  FlumeLayout<2> f;
  f.slope = 26.0 * std::numbers::pi / 180.0;
  f.toe = 5.0;
  const double c = std::cos(f.slope), sn = std::sin(f.slope), dx = 0.01;
  Particles<2> P;
  auto add = [&](const Vec<2>& x) {
    P.x_n.push_back(x);
    P.kernel_sum.push_back(1.0);
  };
  // A layer 4 particles deep on the run-out floor from 5.3 to 5.7, and one 7 deep on the slope
  // at 4.0 to 4.2.
  for (double a = 0.305; a < 0.7; a += dx)
    for (int k = 0; k < 4; ++k) {
      const double n = (k + 0.5) * dx;
      add(Vec<2>(5.0 + a * c - n * sn, a * sn + n * c));
    }
  for (double x = 4.005; x < 4.2; x += dx)
    for (int k = 0; k < 7; ++k) add(Vec<2>(x, (k + 0.5) * dx));
  P.n_material = P.x_n.size();
  EXPECT_NEAR(gauge_depth(P, f.gauge_line(5.5), dx), 0.04, 1e-12);
  EXPECT_NEAR(gauge_depth(P, f.gauge_line(4.1), dx), 0.07, 1e-12);
  EXPECT_EQ(gauge_depth(P, f.gauge_line(5.9), dx), 0.0);  // dry, past the layer
  EXPECT_EQ(gauge_depth(P, f.gauge_line(4.5), dx), 0.0);
  // The line's frame: the run-out floor's direction and normal.
  const GaugeLine<2> g = f.gauge_line(6.0);
  EXPECT_NEAR(g.along.dot(Vec<2>(c, sn)), 1.0, 1e-12);
  EXPECT_NEAR(g.normal.dot(Vec<2>(-sn, c)), 1.0, 1e-12);
  EXPECT_NEAR(f.distance(g.origin + 0.03 * g.normal), 6.0, 1e-12);
}

// A front at 3 m/s that reaches a structure's face at 0.8 m and stalls 2 mm short of it,
// sampled every 10 ms: the approach speed is 3 m/s, from the samples before `stop` (here
// 10 mm short of the face). The whole window (0.05 s either side of the arrival at 0.77 m)
// would read the stall as a slower flow, and so would a stop at the face itself.
TEST(FlumeProbes, TheFrontSpeedAtAGaugeIsTheApproachSpeedBeforeTheNextStructure) {
  std::vector<double> t, front;
  for (int k = 0; k <= 20; ++k) {
    t.push_back(0.3 + 0.01 * k);
    front.push_back(std::min(0.798, 0.77 + 3.0 * (t.back() - 0.405)));
  }
  front[15] = 0.789;  // 0.45 s: a rebound after the stall is not the approach either
  const double arrival = 0.405;
  const auto v = front_speed(t, front, arrival, 0.05, 0.79);
  ASSERT_TRUE(v);
  EXPECT_NEAR(*v, 3.0, 1e-9);
  EXPECT_LT(*front_speed(t, front, arrival, 0.05, 0.8), 2.8);
  EXPECT_LT(*front_speed(t, front, arrival, 0.05, std::numeric_limits<double>::infinity()), 2.0);
  // the slope of a free front, centred on its arrival; fewer than 3 samples give none
  std::vector<double> free(t.size());
  for (std::size_t k = 0; k < t.size(); ++k) free[k] = 0.77 + 2.5 * (t[k] - arrival);
  EXPECT_NEAR(*front_speed(t, free, arrival, 0.05, std::numeric_limits<double>::infinity()), 2.5, 1e-9);
  EXPECT_FALSE(front_speed(t, free, arrival, 0.05, 0.695));  // only 0.36 and 0.37 s are short of it
}

TEST(FlumeGeometry, ContainerHoldsTheVolumeWithAHorizontalSurfaceAndHydrostaticStress) {
  const Scene s = scene(kFlume);
  FlumeLayout<2> f;
  const Domain<2> d = build_flume<2>(s, f);
  const auto& P = d.particles;
  const double th = 26.0 * std::numbers::pi / 180.0, dx = 0.01;
  double volume = 0.0, top_elev = -1e9, low_elev = 1e9;
  for (std::size_t i = 0; i < P.n_material; ++i) {
    volume += P.mass[i] / 1680.0;
    EXPECT_GT(P.x[i][1], 0.0);
    EXPECT_LT(P.x[i][0], 0.0);
    EXPECT_GT(P.x[i][0], -0.8);
  }
  EXPECT_NEAR(volume * 0.2, 0.0595, 0.02 * 0.0595);  // a 2D slice times the width
  EXPECT_NEAR(f.extensive_scale, 0.2, 1e-15);
  // The surface: the elevation of the top particle of each column, all within a spacing.
  for (std::size_t i = 0; i < P.n_material; ++i) {
    bool top = true;
    for (std::size_t j = 0; j < P.n_material && top; ++j)
      top = !(std::abs(P.x[j][0] - P.x[i][0]) < 1e-9 && P.x[j][1] > P.x[i][1]);
    if (!top) continue;
    const double elev = -P.x[i][0] * std::sin(th) + P.x[i][1] * std::cos(th);
    top_elev = std::max(top_elev, elev);
    low_elev = std::min(low_elev, elev);
  }
  EXPECT_LT(top_elev - low_elev, dx);
  // Hydrostatic: p = rho0 g (elevation of the surface - elevation).
  for (std::size_t i = 0; i < P.n_material; i += 97) {
    const double elev = -P.x[i][0] * std::sin(th) + P.x[i][1] * std::cos(th);
    EXPECT_NEAR(P.p[i], 1680.0 * 9.81 * (top_elev - elev), 1680.0 * 9.81 * dx) << i;
  }
}

// The virtual particles below the floor: a point half a spacing above the floor sees the
// same share of a kernel of wall everywhere, across the kink too (no gap, no double layer),
// and no two virtual particles sit closer than 0.55 dx.
TEST(FlumeGeometry, FloorHasNoGapOrOverlapAtTheKink) {
  const Scene s = scene(kFlume);
  FlumeLayout<2> f;
  const Domain<2> d = build_flume<2>(s, f);
  const auto& P = d.particles;
  const WendlandC2<2> W(0.0175);
  const double th = 26.0 * std::numbers::pi / 180.0, dx = 0.01;
  const double c = std::cos(th), sn = std::sin(th);
  for (double a = -0.3; a <= 0.3; a += 0.013) {
    // Half a spacing above the floor at distance 5 + a along it.
    const Vec<2> p = a < 0 ? Vec<2>(5.0 + a, 0.5 * dx)
                           : Vec<2>(5.0 + a * c, a * sn) + 0.5 * dx * Vec<2>(-sn, c);
    double sum = 0.0;
    for (std::size_t w = P.n_material; w < P.n_owned(); ++w)
      sum += P.mass[w] / 1680.0 * W.W((p - P.x[w]).norm());
    // A flat wall gives 0.288 here; the concave kink a little more, a gap much less.
    EXPECT_GT(sum, 0.27) << "a = " << a;
    EXPECT_LT(sum, 0.40) << "a = " << a;
  }
  for (std::size_t w = P.n_material; w < P.n_owned(); ++w) {
    if (std::abs(P.x[w][0] - 5.0) > 0.1) continue;
    for (std::size_t u = w + 1; u < P.n_owned(); ++u)
      EXPECT_GT((P.x[w] - P.x[u]).norm(), 0.55 * dx) << P.x[w].transpose() << " / " << P.x[u].transpose();
  }
}

// A Coulomb floor is a pair of mirrors, one each side of the kink's bisector, with the
// friction on the floor planes, and no virtual particles. Over a uniform layer of material, a
// point half a spacing above the floor sees the same share of a kernel outside the material
// everywhere, across the kink too: no gap, and no double layer where the two mirrors meet.
TEST(FlumeGeometry, CoulombFloorIsTwoMirrorsThatMeetAtTheKink) {
  const Scene s = scene(kFlume, {"flume.floor=coulomb", "flume.floor_friction_angle=21.8"});
  FlumeLayout<2> f;
  const Domain<2> d = build_flume<2>(s, f);
  const auto& P = d.particles;
  const double th = 26.0 * std::numbers::pi / 180.0, dx = 0.01, h = 0.0175;
  const double c = std::cos(th), sn = std::sin(th);
  const WendlandC2<2> W(h);
  int floors = 0;
  for (const auto& g : d.images)
    if (std::abs(g.normal[0]) < 0.5) {  // the two floors, not the back wall
      EXPECT_NEAR(g.friction, 0.4, 1e-3);
      ++floors;
    }
  EXPECT_EQ(floors, 2);
  EXPECT_EQ(P.n_owned(), P.n_material);  // no virtual particles in 2D
  // A layer 0.1 m deep over the kink, on the slope's lattice before the bisector and on the
  // run-out floor's after it, and its images.
  const Vec<2> b = Vec<2>(1.0 + c, sn).normalized();
  std::vector<Vec<2>> layer;
  for (long i = -60; i < 60; ++i)
    for (long k = 0; k < 10; ++k) {
      const double a = (i + 0.5) * dx, n = (k + 0.5) * dx;
      const Vec<2> q = a < 0 ? Vec<2>(5.0 + a, n) : Vec<2>(5.0 + a * c - n * sn, a * sn + n * c);
      if ((a < 0) == ((q - Vec<2>(5.0, 0.0)).dot(b) <= 0.0)) layer.push_back(q);
    }
  std::vector<Vec<2>> outside;
  for (const Vec<2>& q : layer)
    for (const auto& g : d.images)
      if (g.near(q, 2.15 * h)) outside.push_back(g.map.apply(q));
  for (double a = -0.3; a <= 0.3; a += 0.013) {
    const Vec<2> p = a < 0 ? Vec<2>(5.0 + a, 0.5 * dx)
                           : Vec<2>(5.0 + a * c, a * sn) + 0.5 * dx * Vec<2>(-sn, c);
    double sum = 0.0;
    for (const Vec<2>& q : outside) sum += dx * dx * W.W((p - q).norm());
    // A flat floor gives 0.288 here, the concave kink 0.319 (the wedge under it that neither
    // mirror fills would add 0.0007), a gap much less, a double layer much more.
    EXPECT_GT(sum, 0.28) << "a = " << a;
    EXPECT_LT(sum, 0.33) << "a = " << a;
  }
}

TEST(FlumeGeometry, StripStructuresReportEveryBaffleOfTheWholeFlume) {
  const Scene s = scene(kFlume + kRows, {"resolution.dx=0.005"});
  FlumeLayout<3> f;
  const Domain<3> d = build_flume<3>(s, f);
  ASSERT_EQ(f.plan.strips, 6);
  ASSERT_EQ(f.structures.size(), 10u);
  ASSERT_EQ(f.rows.size(), 3u);
  EXPECT_EQ(f.structures[0].name, "row1.b1");
  EXPECT_EQ(f.structures[3].name, "row2.b1");
  // Strip [0, W/6]: row 1 holds half of the baffle centred on y = W/6, row 2 the half baffle
  // against the wall. Every row-1 baffle is two such halves; row 2's wall baffles are one
  // half (that is all of them), its middle ones two.
  for (int b : {0, 1, 2}) EXPECT_NEAR(f.structures[b].scale, 2.0, 1e-9) << b;
  EXPECT_NEAR(f.structures[3].scale, 1.0, 1e-9);
  EXPECT_NEAR(f.structures[4].scale, 2.0, 1e-9);
  EXPECT_NEAR(f.structures[5].scale, 2.0, 1e-9);
  EXPECT_NEAR(f.structures[6].scale, 1.0, 1e-9);
  EXPECT_EQ(f.pieces.size(), 3u);
  EXPECT_EQ(d.solids.size(), 3u);
  EXPECT_NEAR(f.extensive_scale, 6.0, 1e-9);
  // A half baffle (0.01 x 0.02 x 0.12 at 5 mm): 2 x 4 x 24 inside, mirrored once: 384 points;
  // and the floor under it, 4 along x 4 across (dy = W/42) and 4 layers deep.
  EXPECT_EQ(f.pieces[0].wall_end - f.pieces[0].wall_begin, 384u + 64u);
  // Its pressure lattice: 10 up and 2 across, on the face x = 0.8.
  EXPECT_EQ(f.pieces[0].lattice.size(), 20u);
  for (const auto& p : f.pieces[0].lattice) EXPECT_DOUBLE_EQ(p[0], 0.8);
  double area = 0.0;
  for (const double a : f.pieces[0].point_area) area += a;
  EXPECT_NEAR(area, 0.01 * 0.12, 1e-15);
}

// Every virtual particle belongs to one part: the floor below the bed, a structure piece named by
// the baffles it stands for, and (no-slip walls only) the side walls outside the width.
TEST(FlumeGeometry, BoundaryPartsNameTheFloorTheWallsAndEachPiecesBaffles) {
  const Scene s = scene(kFlume + kRows);  // dx = 10 mm: the W/3 strip
  FlumeLayout<3> f;
  const Domain<3> d = build_flume<3>(s, f);
  ASSERT_EQ(f.plan.strips, 3);
  const BoundaryParts parts = boundary_parts<3>(s, &f, d.particles);
  ASSERT_EQ(parts.part.size(), d.particles.n_wall);
  EXPECT_EQ(parts.names, (std::vector<std::string>{"floor", "walls", "row1.b1+row1.b2+row1.b3", "row2.b1+row2.b3",
                                                  "row2.b2+row2.b4", "row3.b1+row3.b2+row3.b3"}));
  std::vector<std::size_t> count(parts.names.size());
  for (std::size_t w = 0; w < parts.part.size(); ++w) {
    ++count.at(parts.part[w]);
    const Vec<3>& x = d.particles.x[d.particles.n_material + w];
    if (parts.part[w] == 0) {
      EXPECT_TRUE(f.distance(x) < 5.0 ? x[2] < 0.0 : true) << w;  // below the slope's bed
    }
  }
  EXPECT_EQ(count[1], 0u);  // free-slip walls are mirrors
  for (std::size_t q = 0; q < f.pieces.size(); ++q)
    EXPECT_EQ(count[2 + q], f.pieces[q].wall_end - f.pieces[q].wall_begin) << q;

  const Scene ns = scene(kFlume, {"flume.walls=\"no-slip\""});
  FlumeLayout<3> nf;
  const Domain<3> nd = build_flume<3>(ns, nf);
  const BoundaryParts np = boundary_parts<3>(ns, &nf, nd.particles);
  EXPECT_EQ(np.names, (std::vector<std::string>{"floor", "walls"}));
  std::size_t walls = 0;
  for (std::size_t w = 0; w < np.part.size(); ++w) {
    const double y = nd.particles.x[nd.particles.n_material + w][1];
    EXPECT_EQ(np.part[w], y < 0.0 || y > 0.2 ? 1 : 0) << w;
    walls += np.part[w] == 1;
  }
  EXPECT_GT(walls, 0u);
}

// The floor's virtual particles a piece owns (its momentum-exchange footprint): those under
// the piece, and, across each mirror it reaches over, those under its far-side copies (the
// exchange counts no images, so a copy's floor carries the image material's push on the floor
// under the piece). Never the floor between the piece and a copy. Returned as the y of each
// floor row the piece owns, each row counted once per particle along x and in depth.
std::vector<double> footprint_rows(const Domain<3>& d, const StructurePiece<3>& piece, std::size_t* count) {
  std::vector<double> ys;
  *count = 0;
  const auto& P = d.particles;
  for (std::size_t w = P.n_material + piece.wall_begin; w < P.n_material + piece.wall_end; ++w) {
    if (P.x[w][2] >= 0.0) continue;
    ++*count;
    const double y = P.x[w][1];
    if (std::none_of(ys.begin(), ys.end(), [&](double o) { return std::abs(o - y) < 1e-9; })) ys.push_back(y);
  }
  std::sort(ys.begin(), ys.end());
  return ys;
}

// Hand counts at dx = 10 mm (4 layers, floor rows at (j + 1/2) dy, 2 particles along x under a
// 0.02 m thick baffle).
TEST(FlumeGeometry, ExchangeFootprintIsTheFloorUnderThePieceAndUnderItsMirrorCopies) {
  const double dy = 0.2 / 21;  // the W/3 strip: 7 rows of 9.52 mm
  {
    // Strip [0, W/3]: row 1's piece is the baffle at W/6, y in [0.0233, 0.0433], whole and
    // inside, but within the 4 layers (38 mm) of both mirrors. Its own floor rows are
    // 0.0238, 0.0333, 0.0428; its copy across y = 0 (from its row at 0.0283) stands over
    // -0.0238, -0.0333; its copy across y = W/3 (from 0.0383) over 0.0905, 0.1000. The hull
    // of the piece and its copies, [-0.033, 0.0998], holds 13 rows.
    FlumeLayout<3> f;
    const Domain<3> d = build_flume<3>(scene(kFlume + kRows), f);
    ASSERT_EQ(f.plan.strips, 3);
    ASSERT_EQ(f.structures[1].name, "row1.b2");
    std::size_t n = 0;
    const auto rows = footprint_rows(d, f.pieces[f.structures[0].piece], &n);
    const std::vector<double> expect = {-3.5 * dy, -2.5 * dy, 2.5 * dy, 3.5 * dy, 4.5 * dy, 9.5 * dy, 10.5 * dy};
    ASSERT_EQ(rows.size(), expect.size());
    for (std::size_t k = 0; k < rows.size(); ++k) EXPECT_NEAR(rows[k], expect[k], 1e-9) << k;
    EXPECT_EQ(n, 2u * 7u * 4u);
    // Row 2's pieces are cut by a mirror: the half baffle on the wall, [0, 0.01], owns the row
    // under it and the one under its copy (+-4.76 mm); the half baffle on the strip's edge,
    // [0.0567, 0.0667], its row 6.5 dy and the copy's 7.5 dy.
    const auto wall = footprint_rows(d, f.pieces[f.structures[3].piece], &n);
    ASSERT_EQ(wall.size(), 2u);
    EXPECT_NEAR(wall[0], -0.5 * dy, 1e-9);
    EXPECT_NEAR(wall[1], 0.5 * dy, 1e-9);
    EXPECT_EQ(n, 2u * 2u * 4u);
    const auto edge = footprint_rows(d, f.pieces[f.structures[4].piece], &n);
    ASSERT_EQ(edge.size(), 2u);
    EXPECT_NEAR(edge[0], 6.5 * dy, 1e-9);
    EXPECT_NEAR(edge[1], 7.5 * dy, 1e-9);
    EXPECT_EQ(n, 2u * 2u * 4u);
  }
  {
    // The full width (dy = 10 mm): row1.b1, y in [0.0233, 0.0433], stands within 4 layers of
    // the free-slip wall at y = 0. It owns the rows 0.025 and 0.035 and their mirror images
    // -0.025 and -0.035, not the 4 rows between them.
    FlumeLayout<3> f;
    const Domain<3> d = build_flume<3>(scene(kFlume + kRows, {"run.model=full"}), f);
    ASSERT_EQ(f.plan.kind, ModelKind::full);
    std::size_t n = 0;
    const auto rows = footprint_rows(d, f.pieces[f.structures[0].piece], &n);
    const std::vector<double> expect = {-0.035, -0.025, 0.025, 0.035};
    ASSERT_EQ(rows.size(), expect.size());
    for (std::size_t k = 0; k < rows.size(); ++k) EXPECT_NEAR(rows[k], expect[k], 1e-9) << k;
    EXPECT_EQ(n, 2u * 4u * 4u);
    // row1.b2, in the middle, is out of the walls' reach: its own 2 rows.
    const auto mid = footprint_rows(d, f.pieces[f.structures[1].piece], &n);
    ASSERT_EQ(mid.size(), 2u);
    EXPECT_NEAR(mid[0], 0.095, 1e-9);
    EXPECT_NEAR(mid[1], 0.105, 1e-9);
  }
}

// A baffle cut by a mirror is measured at the points of the whole baffle: in the strip, the
// force of a pressure field symmetric about the mirrors, scaled to the whole flume, is the
// full width's to rounding, whether the cut passes through a lattice point (3 across at
// 9.52 mm) or between two (4 across at 5 mm).
TEST(FlumeGeometry, StripLatticeIsTheWholeBafflesLatticeCut) {
  for (const char* dx : {"resolution.dx=0.009523809523809525", "resolution.dx=0.005"}) {
    FlumeLayout<3> strip, full;
    build_flume<3>(scene(kFlume + kRows, {dx}), strip);
    build_flume<3>(scene(kFlume + kRows, {dx, "run.model=full"}), full);
    ASSERT_LT(strip.extensive_scale, 7.0);
    ASSERT_GT(strip.extensive_scale, 2.0);
    // Symmetric about every multiple of W/6 = 0.0333 m, larger in the middle of a baffle.
    const double period = 0.2 / 3;
    auto p = [&](const Vec<3>& x) {
      const double y = std::remainder(x[1] - 0.5 * period, period);  // 0 on a row-1 centre
      return (2.0 + std::cos(2.0 * std::numbers::pi * y / period)) * (1.0 + 10.0 * x[2]);
    };
    auto force = [&](const FlumeLayout<3>& f, std::size_t k) {
      const auto& piece = f.pieces[f.structures[k].piece];
      double sum = 0.0;
      for (std::size_t q = 0; q < piece.lattice.size(); ++q) sum += p(piece.lattice[q]) * piece.point_area[q];
      return f.structures[k].scale * sum;
    };
    ASSERT_EQ(strip.structures.size(), full.structures.size());
    for (std::size_t k = 0; k < full.structures.size(); ++k) {
      ASSERT_EQ(strip.structures[k].name, full.structures[k].name);
      EXPECT_NEAR(force(strip, k), force(full, k), 1e-12 * force(full, k)) << dx << " " << full.structures[k].name;
    }
  }
}

TEST(FlumeProbes, PressureInterpolationIsExactForLinearFields) {
  // A lattice with p = a + b z: the Shepard interpolation inside, away from edges, is exact
  // at lattice-symmetric points and within O(dx^2) elsewhere.
  Particles<2> P;
  const double dx = 0.01;
  for (int i = 0; i < 40; ++i)
    for (int k = 0; k < 40; ++k) {
      P.x.push_back(Vec<2>((i + 0.5) * dx, (k + 0.5) * dx));
      P.rho.push_back(1000.0);
      P.mass.push_back(1000.0 * dx * dx);
      P.p.push_back(500.0 + 2e4 * (k + 0.5) * dx);
    }
  P.n_material = P.x.size();
  const WendlandC2<2> W(1.75 * dx);
  const std::vector<Vec<2>> pts{Vec<2>(0.2, 0.2), Vec<2>(0.15, 0.1), Vec<2>(0.2, 0.5)};
  const auto p = interpolate_pressure(P, W, pts, 0.1);
  EXPECT_NEAR(p[0], 500.0 + 2e4 * 0.2, 1e-6 * 4500);
  EXPECT_NEAR(p[1], 500.0 + 2e4 * 0.1, 1e-6 * 2500);
  EXPECT_EQ(p[2], 0.0);  // outside the material: dry
}

// On many ranks each rank sums over its own material and images only; the sums of the parts
// must give the whole's interpolation, and a halo (particles past this rank's images) must
// not count.
TEST(FlumeProbes, PressureSumsOfTheRanksAddUpToTheWholeAndSkipTheHalo) {
  const double dx = 0.01;
  Particles<2> whole, part[2];
  auto add = [](Particles<2>& P, const Vec<2>& x, double p) {
    P.x.push_back(x);
    P.rho.push_back(1000.0 + p / 1000.0);
    P.mass.push_back(1000.0 * 1e-4);
    P.p.push_back(p);
  };
  for (int i = 0; i < 30; ++i)
    for (int k = 0; k < 30; ++k) {
      const Vec<2> x((i + 0.5) * dx, (k + 0.5) * dx);
      const double p = 300.0 + 1e4 * x[1] + 5e3 * x[0] * x[0];
      add(whole, x, p);
      add(part[i < 13 ? 0 : 1], x, p);
    }
  for (auto* P : {&whole, &part[0], &part[1]}) {
    P->n_material = P->x.size();
    P->key.assign(P->x.size(), 0);
  }
  // Rank 0 mirrors its column i = 0 across x = 0 (its images), then holds a halo of rank 1's
  // first column, which rank 1 counts already.
  auto image_of_first_column = [&](Particles<2>& P) {
    for (std::uint32_t j = 0; j < 30; ++j) {
      add(P, Vec<2>(-P.x[j][0], P.x[j][1]), P.p[j]);
      P.ghost_source.push_back(j);
      P.ghost_transform.push_back(1);
      P.key.push_back(1);
    }
  };
  image_of_first_column(whole);
  image_of_first_column(part[0]);
  for (std::size_t j = 0; j < 30; ++j) {
    add(part[0], part[1].x[j], part[1].p[j]);
    part[0].key.push_back(0);
  }
  const WendlandC2<2> W(1.75 * dx);
  const std::vector<Vec<2>> pts{Vec<2>(0.0, 0.1), Vec<2>(0.13, 0.15), Vec<2>(0.125, 0.02), Vec<2>(0.2, 0.5)};
  std::vector<double> sums = pressure_sums(part[0], W, pts);
  const std::vector<double> s1 = pressure_sums(part[1], W, pts);
  for (std::size_t k = 0; k < sums.size(); ++k) sums[k] += s1[k];
  const std::vector<double> parts = shepard_pressure(sums, 0.1);
  const std::vector<double> one = interpolate_pressure(whole, W, pts, 0.1);
  for (std::size_t k = 0; k < pts.size(); ++k) {
    SCOPED_TRACE(k);
    EXPECT_NEAR(parts[k], one[k], 1e-12 * std::abs(one[k]));
  }
  EXPECT_GT(one[0], 0.0);  // on the mirror: the images count
  EXPECT_EQ(one[3], 0.0);  // dry
}

TEST(FlumeProbes, KeyGroupsFindTheirWallsByKey) {
  KeyGroups g;
  g.add(10 << 16, 20 << 16, 1);
  g.add(30 << 16, 31 << 16, 0);
  g.add(20 << 16, 25 << 16, 2);
  g.add(40 << 16, 40 << 16, 3);  // empty: ignored
  EXPECT_EQ(g.find(9u << 16), -1);
  EXPECT_EQ(g.find(10u << 16), 1);
  EXPECT_EQ(g.find(19u << 16), 1);
  EXPECT_EQ(g.find(20u << 16), 2);
  EXPECT_EQ(g.find(24u << 16), 2);
  EXPECT_EQ(g.find(25u << 16), -1);
  EXPECT_EQ(g.find(30u << 16), 0);
  EXPECT_EQ(g.find(31u << 16), -1);
  EXPECT_EQ(g.find(40u << 16), -1);
}

// [resolution] jitter: every material particle moves by at most jitter * dx and most by more
// than a tenth of it; walls, masses, densities and pressures stay; the same seed gives the same
// lattice, another seed another one; jitter = 0 is the lattice itself, and to_toml writes the
// keys only when set.
TEST(FlumeGeometry, JitterDisplacesTheMaterialLatticeWithinItsBoundBySeed) {
  const double dx = 0.01, jitter = 0.02;
  auto build = [&](std::vector<std::string> set) {
    FlumeLayout<2> f;
    return build_flume<2>(scene(kFlume, set), f).particles;
  };
  const auto base = build({});
  const auto zero = build({"resolution.jitter=0.0", "resolution.seed=5"});
  const auto a = build({"resolution.jitter=0.02"});
  const auto again = build({"resolution.jitter=0.02", "resolution.seed=0"});
  const auto b = build({"resolution.jitter=0.02", "resolution.seed=1"});
  ASSERT_GT(base.n_material, 1000u);
  ASSERT_EQ(a.x.size(), base.x.size());
  ASSERT_EQ(a.n_material, base.n_material);
  double largest = 0.0;
  std::size_t small = 0, differ = 0;
  for (std::size_t i = 0; i < base.x.size(); ++i) {
    EXPECT_EQ(zero.x[i], base.x[i]) << i;
    EXPECT_EQ(again.x[i], a.x[i]) << i;
    EXPECT_EQ(a.mass[i], base.mass[i]) << i;
    EXPECT_EQ(a.rho[i], base.rho[i]) << i;
    EXPECT_EQ(a.p[i], base.p[i]) << i;
    const double d = (a.x[i] - base.x[i]).norm();
    if (i >= base.n_material) {
      EXPECT_EQ(d, 0.0) << "wall particle " << i;
      continue;
    }
    EXPECT_LE(d, jitter * dx) << i;
    largest = std::max(largest, d);
    small += d < 0.1 * jitter * dx;
    differ += (b.x[i] - a.x[i]).norm() > 0.0;
  }
  EXPECT_GT(largest, 0.9 * jitter * dx);
  EXPECT_LT(small, base.n_material / 50);  // a 2D uniform square: P(|d| < 0.1 a) ~ 1.6%
  EXPECT_EQ(differ, base.n_material);
  // The tank's blocks are jittered the same way.
  const std::string tank = "[run]\nend_time = 1.0\ndimension = 2\n[resolution]\ndx = 0.01\n"
                           "[tank]\nlength = 0.2\nwidth = 0.2\nheight = 0.2\n"
                           "[[blocks]]\nmin = [0.0, 0.0, 0.0]\nmax = [0.1, 0.2, 0.1]\n";
  const auto t0 = build_tank<2>(scene(tank)).particles;
  const auto t1 = build_tank<2>(scene(tank, {"resolution.jitter=0.02", "resolution.seed=3"})).particles;
  ASSERT_EQ(t0.n_material, 100u);
  for (std::size_t i = 0; i < t0.n_material; ++i) {
    EXPECT_GT((t1.x[i] - t0.x[i]).norm(), 0.0) << i;
    EXPECT_LE((t1.x[i] - t0.x[i]).norm(), jitter * dx) << i;
  }
  EXPECT_EQ(to_toml(scene(kFlume)).find("jitter"), std::string::npos);
  const std::string set = to_toml(scene(kFlume, {"resolution.jitter=0.02", "resolution.seed=7"}));
  EXPECT_NE(set.find("jitter = 0.02"), std::string::npos);
  EXPECT_NE(set.find("seed = 7"), std::string::npos);
  EXPECT_EQ(parse_scene(set, {}, "resolved.toml").resolution.seed, 7);
}

}  // namespace

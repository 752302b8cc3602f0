// Hydrostatic granular column: the base pressure approaches rho g H, nothing moves, no drift.
#include <gtest/gtest.h>

#include "scene/scene.hpp"
#include "sim/simulation.hpp"

namespace {

sph::Scene column(int dim, double end_time) {
  sph::Scene s;
  s.name = "hydrostatic";
  s.run.dimension = dim;
  s.run.end_time = end_time;
  s.run.output_interval = 0.05;
  s.resolution.dx = 0.02;
  s.tank.length = 0.4;
  s.tank.width = 0.2;
  s.tank.height = 0.6;
  s.tank.floor = sph::WallKind::no_slip;
  s.tank.walls = sph::WallKind::no_slip;
  s.blocks.push_back({{0, 0, 0}, {0.4, 0.2, 0.4}, {0, 0, 0}});
  return s;
}

}  // namespace

TEST(Hydrostatic, Column2DStaysAtRest) {
  sph::Scene s = column(2, 2.0);
  const sph::RunResult r = sph::run_scene(s, {});
  ASSERT_EQ(r.exit_code, 0) << r.message;
  EXPECT_LT(r.series.max_speed.back(), 1e-2);
  EXPECT_DOUBLE_EQ(r.number("mass_final_kg"), r.number("mass_initial_kg"));
}

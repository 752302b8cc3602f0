#pragma once
// Small validation scenes built in code, so each test states its setup in one place.
#include "scene/scene.hpp"

namespace sph::testing {

// A granular block resting in a closed tank.
inline Scene granular_column(int dim, double width, double height, double dx, double end_time) {
  Scene s;
  s.name = "column";
  s.run.dimension = dim;
  s.run.end_time = end_time;
  s.run.output_interval = 0.05;
  s.resolution.dx = dx;
  s.tank.length = width;
  s.tank.width = width;
  s.tank.height = 1.5 * height;
  s.tank.floor = WallKind::no_slip;
  s.tank.walls = WallKind::no_slip;
  s.blocks.push_back({{0, 0, 0}, {width, width, height}, {0, 0, 0}});
  return s;
}

// Koshizuka & Oka (1996) dam break: water column a wide and 2a high at the back wall of a
// tank 5a long (their tank is 4a, which the SPH front reaches just before T = 3.1).
inline Scene dam_break(double a, double dx, double end_time) {
  Scene s;
  s.name = "dam-break";
  s.run.dimension = 2;
  s.run.end_time = end_time;
  s.run.output_interval = 0.005;
  s.resolution.dx = dx;
  s.material.model = MaterialModel::newtonian;
  s.material.density = 1000.0;
  s.material.viscosity = 1e-3;
  s.numerics.sound_speed = 30.0;  // > 10 sqrt(2 g 2a) for a <= 0.23 m
  s.tank.length = 5.0 * a;
  s.tank.height = 3.0 * a;
  s.tank.floor = WallKind::no_slip;
  s.tank.walls = WallKind::no_slip;
  s.blocks.push_back({{0, 0, 0}, {a, 0, 2 * a}, {0, 0, 0}});
  return s;
}

}  // namespace sph::testing

namespace sph::testing {

// Granular column collapse (Lube 2005, Lajeunesse 2005): a column L0 long and a L0 high at
// the back wall, on a no-slip floor, released at t = 0.
inline Scene column_collapse(double aspect, double L0, double dx, double phi, double end_time) {
  Scene s;
  s.name = "collapse";
  s.run.dimension = 2;
  s.run.end_time = end_time;
  s.run.output_interval = 0.01;
  s.run.stop_at_rest = true;
  s.run.rest_fraction = 1e-3;
  s.run.rest_hold = 0.1;
  s.resolution.dx = dx;
  s.material.friction_angle = phi;
  const double H = aspect * L0;
  s.tank.length = L0 * (2.0 + 4.0 * aspect);
  s.tank.height = 1.5 * H;
  s.tank.floor = WallKind::no_slip;
  s.tank.walls = WallKind::no_slip;
  s.blocks.push_back({{0, 0, 0}, {L0, 0, H}, {0, 0, 0}});
  return s;
}

}  // namespace sph::testing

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
// tank 4a long.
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
  s.tank.length = 4.0 * a;
  s.tank.height = 3.0 * a;
  s.tank.floor = WallKind::no_slip;
  s.tank.walls = WallKind::no_slip;
  s.blocks.push_back({{0, 0, 0}, {a, 0, 2 * a}, {0, 0, 0}});
  return s;
}

}  // namespace sph::testing

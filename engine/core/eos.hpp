#pragma once
// Eq. 15: linear equation of state p = c^2 (rho - rho0). `sound_speed` is the c of Eq. 15,
// not the cohesion of Eqs. 17-20, which the paper also writes c.

namespace sph {

struct LinearEos {
  double sound_speed;
  double rho0;

  double pressure(double rho) const { return sound_speed * sound_speed * (rho - rho0); }
  double density(double p) const { return rho0 + p / (sound_speed * sound_speed); }
};

}  // namespace sph
